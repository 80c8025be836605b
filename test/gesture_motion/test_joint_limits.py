"""load_joint_limits: URDF <limit> tags plus the acceleration YAML, and its bad-input errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_motion.joint_limits import JointLimits, load_joint_limits

ROBOT = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <limit lower="-1" upper="2" velocity="3" effort="4"/></joint>
  <joint name="fixed" type="fixed"><parent link="b"/><child link="c"/></joint>
  {extra}
</robot>"""


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_character_limits_match_the_urdf_and_yaml() -> None:
    limits = load_joint_limits(default_urdf_path(), default_limits_path())
    elbow = limits.index("left_elbow")
    assert (limits.lower[elbow], limits.upper[elbow]) == (0.0, 2.5)
    assert limits.velocity[elbow] == 8.0 and limits.effort[elbow] == 60.0
    assert limits.acceleration[elbow] == 60.0
    assert np.all(np.isfinite(limits.acceleration))  # every hinge has one
    # the right arm mirrors the left: x and z ranges flip sign
    left, right = limits.index("left_shoulder_z"), limits.index("right_shoulder_z")
    assert limits.lower[right] == -limits.upper[left] and limits.upper[right] == -limits.lower[left]


def test_without_yaml_accelerations_are_unlimited() -> None:
    assert np.all(np.isinf(load_joint_limits(default_urdf_path()).acceleration))


def test_small_urdf_only_revolute_joints(tmp_path: Path) -> None:
    limits = load_joint_limits(write(tmp_path, ROBOT.format(extra="")))
    assert limits.names == ("j1",)
    np.testing.assert_array_equal(
        [limits.lower[0], limits.upper[0], limits.velocity[0], limits.effort[0]], [-1, 2, 3, 4]
    )


def test_select_clip_and_unknown_joint() -> None:
    limits = load_joint_limits(default_urdf_path())
    sub = limits.select(["left_elbow", "neck_z"])
    assert sub.names == ("left_elbow", "neck_z")
    np.testing.assert_array_equal(sub.clip_positions(np.array([3.0, -5.0])), [2.5, -1.2])
    with pytest.raises(KeyError, match="no_such_joint"):
        limits.index("no_such_joint")


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('<joint name="j2" type="revolute"><parent link="a"/><child link="c"/></joint>', "'j2'.*without <limit>"),
        ('<joint name="j3" type="revolute"><parent link="a"/><child link="c"/>'
         '<limit lower="0" upper="1" effort="1"/></joint>', "'j3'.*'velocity'"),
        ('<joint name="j4" type="revolute"><parent link="a"/><child link="c"/>'
         '<limit lower="0" upper="x" velocity="1" effort="1"/></joint>', "'j4'.*upper='x'"),
        ('<joint name="j5" type="continuous"><parent link="a"/><child link="c"/></joint>', "'j5'.*continuous"),
        ('<joint name="j6" type="revolute"><parent link="a"/><child link="c"/>'
         '<limit lower="1" upper="0" velocity="1" effort="1"/></joint>', "'j6'.*lower limit 1.0 above upper 0.0"),
    ],
)
def test_bad_urdf_limits_name_the_joint(tmp_path: Path, extra: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load_joint_limits(write(tmp_path, ROBOT.format(extra=extra)))


def test_not_xml(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not valid XML"):
        load_joint_limits(write(tmp_path, "<robot>"))


@pytest.mark.parametrize(
    ("yaml_text", "message"),
    [
        ("limits: {}\n", "top-level 'joint_limits:'"),
        ("joint_limits:\n  ghost: {has_acceleration_limits: true, max_acceleration: 1.0}\n", "'ghost'"),
        ("joint_limits:\n  j1: {has_acceleration_limits: true, max_acceleration: -2}\n", "j1.max_acceleration"),
        ("joint_limits:\n  j1: 5\n", "joint_limits.j1 must be a mapping"),
    ],
)
def test_bad_acceleration_yaml(tmp_path: Path, yaml_text: str, message: str) -> None:
    urdf = write(tmp_path, ROBOT.format(extra=""))
    with pytest.raises(ValueError, match=message):
        load_joint_limits(urdf, write(tmp_path, yaml_text, "limits.yaml"))


def test_acceleration_flag_false_means_unlimited(tmp_path: Path) -> None:
    urdf = write(tmp_path, ROBOT.format(extra=""))
    text = "joint_limits:\n  j1: {has_acceleration_limits: false, max_acceleration: 9}\n"
    yaml_path = write(tmp_path, text, "l.yaml")
    assert np.isinf(load_joint_limits(urdf, yaml_path).acceleration[0])


def test_dataclass_checks_array_lengths() -> None:
    with pytest.raises(ValueError, match=r"JointLimits\.upper"):
        JointLimits(("a",), np.zeros(1), np.zeros(2), np.ones(1), np.ones(1), np.ones(1))
