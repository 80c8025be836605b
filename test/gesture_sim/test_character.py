"""The character files: URDF content, MuJoCo and urdf_parser_py loading, rest pose, generator."""

from __future__ import annotations

import importlib.util
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose, urdf_dir
from gesture_motion.joint_limits import load_joint_limits

URDF = default_urdf_path()


def test_default_paths_are_the_installed_character_of_the_checkout(repo_root: Path) -> None:
    """Found through the ament index in share/gesture_motion/urdf, installed from the checkout's urdf/."""
    assert urdf_dir().parts[-3:] == ("share", "gesture_motion", "urdf")
    assert URDF.is_file() and default_limits_path().is_file()
    assert URDF.read_bytes() == (repo_root / "urdf" / URDF.name).read_bytes()


def test_default_path_fails_clearly_without_the_installed_character(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", "/nonexistent")
    with pytest.raises(FileNotFoundError, match=r"gesture_motion.*ament index"):
        urdf_dir()


def test_skeleton_of_the_report_is_covered() -> None:
    """Report section 2.1: pelvis, abdomen, neck, and shoulder, elbow, wrist of each arm."""
    names = set(load_joint_limits(URDF).names)
    for joint in ("abdomen", "neck", "left_shoulder", "right_shoulder", "left_wrist", "right_wrist"):
        assert {f"{joint}_x", f"{joint}_y", f"{joint}_z"} <= names
    assert {"left_elbow", "right_elbow"} <= names
    links = {link.get("name") for link in ET.parse(URDF).getroot().iter("link")}
    assert {"pelvis", "torso", "head", "left_thigh", "left_shank", "left_foot"} <= links


def test_every_revolute_joint_has_limits_and_damping_and_every_link_inertia() -> None:
    root = ET.parse(URDF).getroot()
    for joint in root.iter("joint"):
        if joint.get("type") != "revolute":
            continue
        limit, dynamics = joint.find("limit"), joint.find("dynamics")
        assert limit is not None and dynamics is not None, joint.get("name")
        assert {"lower", "upper", "velocity", "effort"} <= set(limit.attrib)
        assert float(dynamics.get("damping", "0")) > 0
    total_mass = 0.0
    for link in root.iter("link"):
        if link.get("name") == "world":
            continue
        inertial = link.find("inertial")
        assert inertial is not None, link.get("name")
        mass = float(inertial.find("mass").get("value"))  # type: ignore[union-attr]
        assert mass > 0
        total_mass += mass
        is_intermediate = link.get("name", "").endswith("_link")
        assert is_intermediate or (link.find("visual") is not None and link.find("collision") is not None)
    assert total_mass == pytest.approx(70.0, abs=0.5)  # a 70 kg adult


def test_mujoco_loads_the_same_file_with_visual_geoms() -> None:
    model = mujoco.MjModel.from_xml_path(str(URDF))
    assert model.njnt == 20
    visual = model.geom_group == 1
    assert visual.sum() > 20 and np.all(model.geom_contype[visual] == 0)
    # height of a ~1.7 m adult
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "head")
    assert 1.45 < data.xpos[head][2] < 1.55


def test_urdf_parser_py_parses_it() -> None:
    from urdf_parser_py.urdf import URDF as UrdfModel

    robot = UrdfModel.from_xml_file(str(URDF))
    revolute = [j for j in robot.joints if j.type == "revolute"]
    assert len(revolute) == 20
    assert all(j.limit is not None and j.limit.velocity > 0 for j in revolute)


def test_rest_pose_is_inside_the_limits_and_arms_hang_down() -> None:
    limits = load_joint_limits(URDF)
    pose = load_rest_pose()
    assert set(pose) == set(limits.names)
    vector = np.array([pose[n] for n in limits.names])
    assert np.all(limits.within(vector))
    model = mujoco.MjModel.from_xml_path(str(URDF))
    data = mujoco.MjData(model)
    for name, angle in pose.items():
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = angle
    mujoco.mj_forward(model, data)
    for side in ("left", "right"):
        hand = data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_hand")]
        shoulder = data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_upper_arm")]
        assert shoulder[2] - hand[2] > 0.5  # hands well below the shoulders


def test_committed_files_match_the_generator(repo_root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = importlib.util.spec_from_file_location("make_gesture_humanoid", repo_root / "urdf/make_gesture_humanoid.py")
    assert spec is not None and spec.loader is not None
    generator = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, generator)  # dataclasses look their module up
    spec.loader.exec_module(generator)
    for path, text in generator.outputs().items():
        assert path.read_text() == text, f"{path.name} is stale: run python urdf/make_gesture_humanoid.py"


def test_rest_pose_file_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "pose.yaml"
    bad.write_text("rest_pose:\n  left_elbow: bent\n")
    with pytest.raises(ValueError, match=r"pose.yaml.*left_elbow"):
        load_rest_pose(bad)


def test_bvh_zxy_angles_map_onto_the_hinge_chain_unchanged() -> None:
    """README claim: BVH (Y up, Z forward, X left) Zrotation/Xrotation/Yrotation -> <joint>_x/_y/_z."""
    from scipy.spatial.transform import Rotation

    # columns: where BVH x, y, z point in the URDF frame (x forward, y left, z up)
    bvh_to_urdf = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    model = mujoco.MjModel.from_xml_path(str(URDF))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(5):
        z_angle, x_angle, y_angle = rng.uniform(-0.5, 0.5, 3)
        bvh = Rotation.from_euler("ZXY", [z_angle, x_angle, y_angle]).as_matrix()  # intrinsic, BVH order
        expected = bvh_to_urdf @ bvh @ bvh_to_urdf.T
        data.qpos[:] = 0
        for axis, angle in zip("xyz", (z_angle, x_angle, y_angle), strict=True):
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"left_shoulder_{axis}")
            data.qpos[model.jnt_qposadr[joint]] = angle
        mujoco.mj_forward(model, data)
        upper_arm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "left_upper_arm")
        np.testing.assert_allclose(data.xmat[upper_arm].reshape(3, 3), expected, atol=1e-9)
