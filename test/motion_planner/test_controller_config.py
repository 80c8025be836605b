"""The shipped ros2_control configuration fits the character and the planner's stream: the controller YAML's
joints are the URDF's revolute joints and exactly the ones the planner sends, its interfaces and limits match
the <ros2_control> block and the URDF, and the JTC parameters the conformance checker reads are JTC's
defaults (the stream is checked against those)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose
from gesture_motion.joint_limits import load_joint_limits
from motion_planner.joint_map import load_joint_map
from motion_planner.jtc_conformance import JTC_TYPE, JtcParameters

CONTROLLER = "gesture_trajectory_controller"


@pytest.fixture(scope="module")
def config(repo_root: Path) -> dict[str, Any]:
    return yaml.safe_load((repo_root / "config/controllers/gesture_arm_controllers.yaml").read_text())


@pytest.fixture(scope="module")
def jtc(config: dict[str, Any]) -> dict[str, Any]:
    return config[CONTROLLER]["ros__parameters"]


def test_the_controller_drives_every_joint_the_planner_sends_and_the_urdf_has(repo_root: Path, config: dict[str, Any],
                                                                              jtc: dict[str, Any]) -> None:
    manager = config["controller_manager"]["ros__parameters"]
    assert manager[CONTROLLER]["type"] == JTC_TYPE
    assert manager["joint_state_broadcaster"]["type"] == "joint_state_broadcaster/JointStateBroadcaster"
    urdf = load_joint_limits(default_urdf_path())
    planner = load_joint_map("character").joint_names
    assert len(set(jtc["joints"])) == len(jtc["joints"])
    assert set(jtc["joints"]) == set(urdf.names) == set(planner)
    planner_params = yaml.safe_load((repo_root / "config/motion_planner.yaml").read_text())["motion_planner"][
        "ros__parameters"]
    assert planner_params["joint_map"] == "character"
    assert manager["update_rate"] >= planner_params["stream_rate_hz"]  # not slower than the points come


def test_the_parameters_the_checker_reads_are_jtc_defaults(repo_root: Path, jtc: dict[str, Any]) -> None:
    shipped = JtcParameters.from_controller_yaml(repo_root / "config/controllers/gesture_arm_controllers.yaml")
    defaults = JtcParameters(joints=shipped.joints, command_interfaces=shipped.command_interfaces)
    assert shipped == defaults
    assert not shipped.has_effort_command_interface
    assert list(jtc["command_interfaces"]) == ["position", "velocity"]
    assert list(jtc["state_interfaces"]) == ["position", "velocity"]
    assert jtc["interpolate_from_desired_state"] is True
    assert "open_loop_control" not in jtc and "state_publish_rate" not in jtc  # removed on Kilted


def test_timeouts_and_braking_follow_the_limits(jtc: dict[str, Any]) -> None:
    constraints = jtc["constraints"]
    assert jtc["cmd_timeout"] > constraints["goal_time"] > 0  # JTC ignores a cmd_timeout <= goal_time
    assert constraints["decelerate_on_cancel"] is True
    limits = load_joint_limits(default_urdf_path(), default_limits_path())
    decelerations = np.array([constraints[name]["max_deceleration_on_cancel"] for name in limits.names])
    assert np.array_equal(decelerations, limits.acceleration)


def test_the_ros2_control_block_matches_the_urdf_and_rest_pose(repo_root: Path, jtc: dict[str, Any]) -> None:
    root = ET.parse(repo_root / "urdf/gesture_humanoid.ros2_control.xacro").getroot()
    system = root.find("ros2_control")
    assert system is not None and system.get("type") == "system"
    assert system.findtext("hardware/plugin") == "mock_components/GenericSystem"
    limits = load_joint_limits(default_urdf_path())
    rest = load_rest_pose()
    joints = system.findall("joint")
    assert [j.get("name") for j in joints] == list(limits.names) and set(limits.names) == set(jtc["joints"])
    for joint, lower, upper, velocity in zip(joints, limits.lower, limits.upper, limits.velocity, strict=True):
        name = joint.get("name", "")
        assert [c.get("name") for c in joint.findall("command_interface")] == jtc["command_interfaces"]
        assert [s.get("name") for s in joint.findall("state_interface")] == jtc["state_interfaces"]
        assert _params(joint, "command_interface", "position") == {"min": lower, "max": upper}, name
        assert _params(joint, "command_interface", "velocity") == {"min": -velocity, "max": velocity}, name
        assert _params(joint, "state_interface", "position") == {"initial_value": rest[name]}, name


def _params(joint: ET.Element, kind: str, interface: str) -> dict[str, float]:
    """The <param> values of one interface of a <ros2_control> joint."""
    element = joint.find(f"{kind}[@name='{interface}']")
    assert element is not None, f"{joint.get('name')}: no {kind} {interface}"
    return {p.get("name", ""): float(p.text or "nan") for p in element.findall("param")}
