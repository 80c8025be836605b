"""The JTC conformance checker: one fabricated bad message per joint_trajectory_controller rule is rejected
naming the rule, point and joint; good messages (and JTC's edge cases: zero stamp, end exactly now, a
velocity within FLT_EPSILON) are accepted; goals' tolerance errors fall back instead of rejecting."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_bag.bag_io import BagWriter, MessageTypes, make_qos
from gesture_interfaces.action import FollowJointTrajectory
from gesture_interfaces.msg import JointTolerance
from motion_planner.jtc_bag_check import check_bag, main
from motion_planner.jtc_conformance import (
    FLT_EPSILON,
    JtcParameters,
    Point,
    Tolerance,
    Trajectory,
    check,
    check_goal,
    check_goal_message,
    trajectory_from_message,
)

NS = 1_000_000_000
JOINTS = ("shoulder", "elbow", "wrist")
DEFAULTS = JtcParameters(joints=JOINTS)
NOW = 1_000 * NS


def good(stamp_ns: int = NOW, points: int = 3) -> Trajectory:
    """Three joints, ``points`` points 10 ms apart from t=0, the last at rest."""
    return Trajectory(JOINTS, [Point(k * 10_000_000, [0.1 * k] * 3, [0.5] * 3 if k < points - 1 else [0.0] * 3)
                               for k in range(points)], stamp_ns)


def with_point(trajectory: Trajectory, index: int, **changes: object) -> Trajectory:
    points = list(trajectory.points)
    points[index] = dataclasses.replace(points[index], **changes)
    return dataclasses.replace(trajectory, points=points)


def rules(problems: list[str]) -> list[str]:
    return [p.split(":", 1)[0] for p in problems]


def test_jtc_accepts_a_complete_trajectory_ending_at_rest() -> None:
    assert check(good(), NOW, DEFAULTS) == []
    assert check(good(stamp_ns=0), NOW + 100 * NS, DEFAULTS) == []  # zero stamp: starts now, never in the past
    assert check(dataclasses.replace(good(), joint_names=JOINTS[::-1]), NOW, DEFAULTS) == []  # any order


@pytest.mark.parametrize(("trajectory", "parameters", "rule", "names"), [
    (dataclasses.replace(good(), joint_names=JOINTS[:2]), DEFAULTS, "partial_joints", "2 joint names"),
    (Trajectory((), [Point(0)], NOW), dataclasses.replace(DEFAULTS, allow_partial_joints_goal=True),
     "empty_joint_names", "Empty joint names"),
    (Trajectory(JOINTS, [], NOW), DEFAULTS, "empty_trajectory", "Empty trajectory"),
    (dataclasses.replace(good(), joint_names=("shoulder", "elbow", "knee")), DEFAULTS, "unknown_joint", "knee"),
    (with_point(good(), 2, velocities=[0.0, 2e-7, 0.0]), DEFAULTS, "nonzero_end_velocity", "joint elbow"),
    (good(stamp_ns=NOW - 21_000_000), DEFAULTS, "ends_in_past", "ends in the past"),
    (with_point(good(), 2, time_from_start_ns=10_000_000), DEFAULTS, "time_not_increasing", "points 1 and 2"),
    (with_point(good(), 1, positions=[0.0, 0.0]), DEFAULTS, "size_mismatch", "positions (2) at point #1"),
    (with_point(good(), 0, positions=[]), DEFAULTS, "size_mismatch", "positions (0) at point #0"),
    (with_point(good(), 1, velocities=[0.0]), DEFAULTS, "size_mismatch", "velocities (1) at point #1"),
    (with_point(good(), 0, accelerations=[0.0] * 4), DEFAULTS, "size_mismatch", "accelerations (4) at point #0"),
    (with_point(good(), 1, positions=[], velocities=[]),
     dataclasses.replace(DEFAULTS, allow_integration_in_goal_trajectories=True), "no_point_data", "point #1"),
    (with_point(good(), 1, effort=[1.0] * 3), DEFAULTS, "effort_without_interface", "point #1"),
])
def test_each_jtc_rule_rejects_its_bad_message(trajectory: Trajectory, parameters: JtcParameters, rule: str,
                                               names: str) -> None:
    problems = check(trajectory, NOW, parameters)
    assert rule in rules(problems), problems
    assert names in next(p for p in problems if p.startswith(rule + ":"))


def test_end_velocity_zero_means_within_float_epsilon_and_only_at_the_last_point() -> None:
    assert check(with_point(good(), 2, velocities=[FLT_EPSILON, -FLT_EPSILON, 0.0]), NOW, DEFAULTS) == []
    assert rules(check(with_point(good(), 2, velocities=[0.0, 0.0, -1e-6]), NOW, DEFAULTS)) == ["nonzero_end_velocity"]
    assert check(with_point(good(), 2, velocities=[]), NOW, DEFAULTS) == []  # no velocities: nothing to check
    allowed = dataclasses.replace(DEFAULTS, allow_nonzero_velocity_at_trajectory_end=True)
    assert check(with_point(good(), 2, velocities=[1.0] * 3), NOW, allowed) == []


def test_stamp_semantics_end_exactly_now_is_accepted_one_ns_later_rejected() -> None:
    trajectory = good(stamp_ns=NOW - 20_000_000)  # last point at +20 ms: ends exactly now
    assert check(trajectory, NOW, DEFAULTS) == []
    assert rules(check(trajectory, NOW + 1, DEFAULTS)) == ["ends_in_past"]
    assert check(good(stamp_ns=NOW + 5 * NS), NOW, DEFAULTS) == []  # a start in the future is fine


def test_options_relax_their_rules_and_effort_needs_the_effort_interface() -> None:
    partial = dataclasses.replace(DEFAULTS, allow_partial_joints_goal=True)
    subset = Trajectory(JOINTS[:1], [Point(0, [0.0]), Point(NS, [0.1], [0.0])], NOW)
    assert check(subset, NOW, partial) == []
    integration = dataclasses.replace(DEFAULTS, allow_integration_in_goal_trajectories=True)
    assert check(with_point(good(), 1, positions=[]), NOW, integration) == []
    effort = dataclasses.replace(DEFAULTS, command_interfaces=("effort",))
    assert check(with_point(good(), 1, effort=[1.0] * 3), NOW, effort) == []


def test_every_broken_rule_is_listed_in_jtc_order() -> None:
    bad = Trajectory(("knee",), [Point(0, [0.0]), Point(0, [0.0], [1.0])], NOW - NS)
    assert rules(check(bad, NOW, DEFAULTS)) == ["partial_joints", "unknown_joint", "nonzero_end_velocity",
                                               "ends_in_past", "time_not_increasing"]


def test_parameters_are_validated_like_jtc_parameters() -> None:
    with pytest.raises(ValueError, match="joints: must not be empty"):
        JtcParameters(joints=())
    with pytest.raises(ValueError, match="unique"):
        JtcParameters(joints=("a", "a"))
    with pytest.raises(ValueError, match="torque"):
        JtcParameters(joints=("a",), command_interfaces=("torque",))
    with pytest.raises(ValueError, match="'velocity' command interface can be used either alone"):
        JtcParameters(joints=("a",), command_interfaces=("velocity", "acceleration"))
    with pytest.raises(ValueError, match="'effort' command interface has to be used alone"):
        JtcParameters(joints=("a",), command_interfaces=("position", "velocity", "effort"))
    JtcParameters(joints=("a",), command_interfaces=("position", "velocity", "acceleration"))  # a legal combination


def test_controller_yaml_read_with_defaults_and_errors_naming_file_and_key(tmp_path: Path) -> None:
    path = tmp_path / "controllers.yaml"
    path.write_text("controller_manager:\n  ros__parameters:\n    arm: {type: joint_trajectory_controller/"
                    "JointTrajectoryController}\narm:\n  ros__parameters:\n    joints: [a, b]\n"
                    "    command_interfaces: [position]\n    allow_partial_joints_goal: true\n")
    assert JtcParameters.from_controller_yaml(path) == JtcParameters(joints=("a", "b"), allow_partial_joints_goal=True)
    path.write_text("arm:\n  ros__parameters:\n    joints: [a]\n")
    with pytest.raises(ValueError, match=r"controllers.yaml: arm.ros__parameters.command_interfaces is required"):
        JtcParameters.from_controller_yaml(path, "arm")
    with pytest.raises(ValueError, match="declares 0 controllers"):
        JtcParameters.from_controller_yaml(path)


def test_goal_rejected_by_trajectory_rules_and_when_inactive_tolerance_errors_fall_back() -> None:
    assert check_goal(good(), NOW, DEFAULTS).accepted
    assert not check_goal(good(), NOW, DEFAULTS, controller_active=False).accepted
    rejected = check_goal(with_point(good(), 2, velocities=[1.0] * 3), NOW, DEFAULTS)
    assert set(rules(rejected.rejections)) == {"nonzero_end_velocity"} and len(rejected.rejections) == 3  # per joint
    erased = check_goal(good(), NOW, DEFAULTS, path_tolerance=[Tolerance("elbow", 0.1, -1.0, 0.0)])  # -1: erase
    assert erased.accepted and erased.tolerance_errors == []
    unknown = check_goal(good(), NOW, DEFAULTS, goal_tolerance=[Tolerance("knee", 0.1)])
    assert unknown.accepted
    assert "joint 'knee' specified in goal.goal_tolerance does not exist" in unknown.tolerance_errors[0]
    negative = check_goal(good(), NOW, DEFAULTS, path_tolerance=[Tolerance("elbow", velocity=-0.5)])
    assert negative.accepted and "invalid velocity tolerance" in negative.tolerance_errors[0]
    late = check_goal(good(), NOW, DEFAULTS, goal_time_tolerance_ns=-NS // 2)
    assert late.accepted and "illegal goal_time_tolerance: -0.500000" in late.tolerance_errors[0]


def ros_message(stamp_ns: int, end_velocity: float) -> JointTrajectory:
    message = JointTrajectory(joint_names=list(JOINTS))
    message.header.stamp = Time(sec=stamp_ns // NS, nanosec=stamp_ns % NS)
    for k, v in enumerate((0.5, end_velocity)):
        message.points.append(JointTrajectoryPoint(positions=[0.1 * k] * 3, velocities=[v] * 3,
                                                   time_from_start=Duration(nanosec=k * 10_000_000)))
    return message


def test_ros_messages_and_goals_read_through_the_adapter() -> None:
    assert trajectory_from_message(ros_message(NOW, 0.0)) == Trajectory(
        list(JOINTS), [Point(0, [0.0] * 3, [0.5] * 3, [], []), Point(10_000_000, [0.1] * 3, [0.0] * 3, [], [])], NOW)
    goal = FollowJointTrajectory.Goal(trajectory=ros_message(NOW, 0.0),
                                      goal_tolerance=[JointTolerance(name="elbow", position=-2.0)])
    checked = check_goal_message(goal, NOW, DEFAULTS)
    assert checked.accepted and "invalid position tolerance" in checked.tolerance_errors[0]


def write_trajectory_bag(path: Path, messages: list[tuple[int, JointTrajectory]]) -> Path:
    """A bag of the messages at their receive times, in CDR as the recorder stores what DDS delivered.

    Serialized with the rosbags typestore the bag is read with: rclpy's ``serialize_message`` (Fast-CDR in
    the Kilted wheels) pads before EMPTY float64 sequences (accelerations, effort here), which rosbags does
    not read back; bags recorded from DDS do decode (checked on the demo's bags).
    """
    types = MessageTypes()
    types.ensure("trajectory_msgs/msg/JointTrajectory")
    store = types.typestore.types
    time_msg, duration_msg = store["builtin_interfaces/msg/Time"], store["builtin_interfaces/msg/Duration"]
    with BagWriter(path, types=types) as bag:
        bag.add_topic("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", [make_qos()])
        for receive_ns, m in messages:
            points = [store["trajectory_msgs/msg/JointTrajectoryPoint"](
                positions=np.array(p.positions), velocities=np.array(p.velocities), accelerations=np.zeros(0),
                effort=np.zeros(0), time_from_start=duration_msg(sec=p.time_from_start.sec,
                                                                nanosec=p.time_from_start.nanosec))
                for p in m.points]
            header = store["std_msgs/msg/Header"](stamp=time_msg(sec=m.header.stamp.sec,
                                                                 nanosec=m.header.stamp.nanosec), frame_id="")
            copy = store["trajectory_msgs/msg/JointTrajectory"](header=header, joint_names=list(m.joint_names),
                                                                 points=points)
            bag.write("/joint_trajectory", receive_ns,
                      bytes(types.typestore.serialize_cdr(copy, "trajectory_msgs/msg/JointTrajectory")))
    return path


def test_bag_check_counts_rejected_messages_with_the_receive_time_as_now(tmp_path: Path,
                                                                         capsys: pytest.CaptureFixture[str]) -> None:
    messages = [(NOW + k * 10_000_000, ros_message(NOW + k * 10_000_000, 0.0)) for k in range(5)]
    messages.append((NOW + 60_000_000, ros_message(NOW + 60_000_000, 0.3)))  # ends at speed
    messages.append((NOW + 2 * NS, ros_message(NOW + 70_000_000, 0.0)))  # arrived 1.9 s after its end
    bag = write_trajectory_bag(tmp_path / "bag", messages)
    result = check_bag(bag, DEFAULTS)
    assert (result.checked, result.rejected) == (7, 2)
    assert "message 5 at 0.060 s: nonzero_end_velocity" in result.first_reasons[0]
    assert "message 6 at 2.000 s: ends_in_past" in result.first_reasons[1]
    assert result.by_rule == {"nonzero_end_velocity": 1, "ends_in_past": 1}
    assert result.summary().startswith("/joint_trajectory: checked 7 messages, rejected 2 (ends_in_past 1, "
                                       "nonzero_end_velocity 1)")
    assert main([str(bag), "--joint-map", "character"]) == 1  # the bag's joints are not the character's
    assert "rejected 7" in capsys.readouterr().out
    clean = write_trajectory_bag(tmp_path / "clean", messages[:5])
    controllers = tmp_path / "controllers.yaml"
    controllers.write_text(
        "controller_manager:\n  ros__parameters:\n    arm:\n      type: joint_trajectory_controller/"
        "JointTrajectoryController\narm:\n  ros__parameters:\n    joints: [shoulder, elbow, wrist]\n"
        "    command_interfaces: [position]\n    state_interfaces: [position]\n")
    assert main([str(clean), "--controllers", str(controllers)]) == 0
    assert "checked 5 messages, rejected 0" in capsys.readouterr().out


def test_bag_check_names_a_missing_bag_or_topic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "nothing")]) == 2
    assert "no such file" in capsys.readouterr().err
    empty = tmp_path / "other"
    with BagWriter(empty) as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", [make_qos()])
    assert main([str(empty)]) == 2
    assert "no topic /joint_trajectory" in capsys.readouterr().err


# control_msgs 6.8.0 (Kilted's 6.x line), action/FollowJointTrajectory.action and its two tolerance messages,
# field by field (control_msgs' package name replaced by gesture_interfaces)
CONTROL_MSGS_6 = {
    "Goal": {"trajectory": "trajectory_msgs/JointTrajectory",
             "multi_dof_trajectory": "trajectory_msgs/MultiDOFJointTrajectory",
             "path_tolerance": "sequence<gesture_interfaces/JointTolerance>",
             "component_path_tolerance": "sequence<gesture_interfaces/JointComponentTolerance>",
             "goal_tolerance": "sequence<gesture_interfaces/JointTolerance>",
             "component_goal_tolerance": "sequence<gesture_interfaces/JointComponentTolerance>",
             "goal_time_tolerance": "builtin_interfaces/Duration"},
    "Result": {"error_code": "int32", "error_string": "string"},
    "Feedback": {"header": "std_msgs/Header", "joint_names": "sequence<string>",
                 "desired": "trajectory_msgs/JointTrajectoryPoint", "actual": "trajectory_msgs/JointTrajectoryPoint",
                 "error": "trajectory_msgs/JointTrajectoryPoint", "index": "int32",
                 "multi_dof_joint_names": "sequence<string>",
                 "multi_dof_desired": "trajectory_msgs/MultiDOFJointTrajectoryPoint",
                 "multi_dof_actual": "trajectory_msgs/MultiDOFJointTrajectoryPoint",
                 "multi_dof_error": "trajectory_msgs/MultiDOFJointTrajectoryPoint", "multi_dof_index": "int32"},
}


def test_the_action_is_control_msgs_6_field_for_field() -> None:
    from gesture_interfaces.msg import JointComponentTolerance

    for part, fields in CONTROL_MSGS_6.items():
        assert getattr(FollowJointTrajectory, part).get_fields_and_field_types() == fields, part
    result = FollowJointTrajectory.Result
    assert (result.SUCCESSFUL, result.INVALID_GOAL, result.INVALID_JOINTS, result.OLD_HEADER_TIMESTAMP,
            result.PATH_TOLERANCE_VIOLATED, result.GOAL_TOLERANCE_VIOLATED) == (0, -1, -2, -3, -4, -5)
    assert JointTolerance.get_fields_and_field_types() == {"name": "string", "position": "double",
                                                           "velocity": "double", "acceleration": "double"}
    assert JointComponentTolerance.get_fields_and_field_types() == {
        "joint_name": "string", "component": "uint16", "position": "double", "velocity": "double",
        "acceleration": "double"}
    c = JointComponentTolerance
    assert (c.X_AXIS, c.Y_AXIS, c.Z_AXIS, c.TRANSLATION, c.ROTATION) == (1, 2, 3, 4, 5)
