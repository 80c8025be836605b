"""Would a stock ros2_control ``joint_trajectory_controller`` (JTC) accept this trajectory? ROS-free.

ros2_control cannot be installed here, so this module re-implements the checks JTC runs on every
``trajectory_msgs/JointTrajectory`` it receives, on its ``~/joint_trajectory`` topic and as the
``trajectory`` of a ``control_msgs/action/FollowJointTrajectory`` goal. Taken from
ros-controls/ros2_controllers, ``joint_trajectory_controller/src/joint_trajectory_controller.cpp``,
functions ``JointTrajectoryController::validate_trajectory_msg`` and
``JointTrajectoryController::validate_trajectory_point_field`` (called from ``topic_callback`` and
``goal_received_callback``), branch ``kilted`` at commit 0f8eb14e1a7301dd351c0b9cca51a30c86e079ee; both
functions are identical on branch ``jazzy`` at commit ed360c97d6e9e74cb884e3e39a949d987cd15c11. The
goal tolerances follow ``get_segment_tolerances`` and ``resolve_tolerance_source`` in
``joint_trajectory_controller/include/joint_trajectory_controller/tolerances.hpp`` (same commits);
parameter defaults are those of ``joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml``.

The rules, in JTC's order (JTC logs the first one that fails and drops the message or rejects the goal;
:func:`check` lists every one that fails, each prefixed with its rule name):

1. ``partial_joints``: unless ``allow_partial_joints_goal``, exactly as many joint names as the
   controller has joints (a count: JTC does not look for duplicates here, nor anywhere else);
2. ``empty_joint_names``; 3. ``empty_trajectory`` (no points);
4. ``unknown_joint``: every joint name is one of the controller's;
5. ``nonzero_end_velocity``: unless ``allow_nonzero_velocity_at_trajectory_end``, every velocity of
   the LAST point has ``|v| <= FLT_EPSILON`` (1.19e-7; a NaN passes, as the C++ comparison does);
6. ``ends_in_past``: a non-zero ``header.stamp`` is the trajectory's start; the message is rejected
   when stamp + the last point's ``time_from_start`` < now (a zero stamp means "start now");
7. per point: ``time_not_increasing`` (``time_from_start`` strictly increasing from point 1 on);
   ``size_mismatch`` (positions sized to the joint names; velocities and accelerations empty or
   sized; with ``allow_integration_in_goal_trajectories`` each field may be empty, but not all three:
   ``no_point_data``); ``effort_without_interface`` (no effort values unless the controller has an
   ``effort`` command interface).

Action goals (:func:`check_goal`) are rejected by the same rules, and when the controller is
inactive (``controller_inactive``). Their tolerance fields never reject a goal: an unknown joint in
``path_tolerance`` / ``goal_tolerance``, a negative value other than -1 (the "erase" value), or a
negative ``goal_time_tolerance`` make JTC log an error and run the goal with its default tolerances
(:attr:`GoalCheck.tolerance_errors`). The multi-DOF fields are not read by JTC.

Times are integer nanoseconds, as in the messages (``builtin_interfaces`` sec + nanosec). Input is
plain data (:class:`Trajectory`); :func:`trajectory_from_message` reads a ``trajectory_msgs``
JointTrajectory or anything with the same attribute names (a rosbags-decoded bag message).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: std::numeric_limits<float>::epsilon(), JTC's "zero" for the end velocity and the -1 erase value
FLT_EPSILON = 1.1920928955078125e-07
NS_PER_S = 1_000_000_000
#: the interfaces JTC's parameter validation allows (``subset_of`` in the parameters YAML)
COMMAND_INTERFACES = ("position", "velocity", "acceleration", "effort")
STATE_INTERFACES = ("position", "velocity", "acceleration")
#: JointTolerance's "erase" value (control_msgs/msg/JointTolerance.msg)
ERASE_TOLERANCE = -1.0
#: the controller type name in a controller_manager YAML
JTC_TYPE = "joint_trajectory_controller/JointTrajectoryController"


@dataclass(frozen=True)
class JtcParameters:
    """The JTC parameters its validation reads, with JTC's defaults; invalid values raise ValueError as JTC's
    parameter validation refuses them (``validate_jtc_parameters.hpp``).

    ``joints`` and ``command_interfaces`` have no usable default in JTC (empty lists fail its parameter
    validation); ``command_interfaces`` defaults here to JTC's most common configuration, position
    only. Only whether it contains ``effort`` matters to the message checks.
    """

    joints: tuple[str, ...]
    command_interfaces: tuple[str, ...] = ("position",)
    allow_partial_joints_goal: bool = False
    allow_nonzero_velocity_at_trajectory_end: bool = False
    allow_integration_in_goal_trajectories: bool = False

    def __post_init__(self) -> None:
        # JTC's parameter validation (unique, size_gt 0, subset_of): a controller that fails it never loads
        for name, values, allowed in (("joints", self.joints, None),
                                      ("command_interfaces", self.command_interfaces, COMMAND_INTERFACES)):
            if not values:
                raise ValueError(f"JtcParameters.{name}: must not be empty")
            if len(set(values)) != len(values):
                raise ValueError(f"JtcParameters.{name}: entries must be unique, got {list(values)}")
            if allowed is not None and not set(values) <= set(allowed):
                raise ValueError(f"JtcParameters.{name}: {sorted(set(values) - set(allowed))} not in {list(allowed)}")
        # validate_jtc_parameters.hpp, command_interface_type_combinations
        interfaces = set(self.command_interfaces)
        if "velocity" in interfaces and len(interfaces) > 1 and "position" not in interfaces:
            raise ValueError("JtcParameters.command_interfaces: 'velocity' command interface can be used either alone "
                             "or 'position' command interface has to be present")
        if "acceleration" in interfaces and not interfaces & {"position", "velocity"}:
            raise ValueError("JtcParameters.command_interfaces: 'acceleration' command interface can only be used if "
                             "'velocity' and 'position' command interfaces are present")
        if "effort" in interfaces and not (len(interfaces) == 1 or interfaces == {"position", "effort"}):
            raise ValueError("JtcParameters.command_interfaces: 'effort' command interface has to be used alone or "
                             "with a 'position' interface")

    @property
    def has_effort_command_interface(self) -> bool:
        return "effort" in self.command_interfaces

    @classmethod
    def from_controller_yaml(cls, path: str | Path, controller: str | None = None) -> JtcParameters:
        """The parameters of a JTC in a controller_manager YAML (``<controller>: ros__parameters: ...``).

        ``controller`` names it; None: the one controller whose type is
        ``joint_trajectory_controller/JointTrajectoryController``. ValueError naming the file and key.
        """
        import yaml

        path = Path(path)
        data = yaml.safe_load(path.read_text())
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping of node names, got {type(data).__name__}")
        if controller is None:
            manager = data.get("controller_manager", {}).get("ros__parameters", {})
            found = [name for name, spec in manager.items()
                     if isinstance(spec, dict) and spec.get("type") == JTC_TYPE]
            if len(found) != 1:
                raise ValueError(f"{path}: controller_manager.ros__parameters declares {len(found)} controllers of "
                                 f"type {JTC_TYPE} ({found}); name one")
            controller = found[0]
        params = data.get(controller, {}).get("ros__parameters") if isinstance(data.get(controller), dict) else None
        if not isinstance(params, dict):
            raise ValueError(f"{path}: no {controller}.ros__parameters")
        flags = {f.name: bool(params.get(f.name, f.default)) for f in dataclasses.fields(cls)
                 if f.name.startswith("allow_")}
        try:
            return cls(joints=tuple(params["joints"]), command_interfaces=tuple(params["command_interfaces"]), **flags)
        except KeyError as error:
            raise ValueError(f"{path}: {controller}.ros__parameters.{error.args[0]} is required") from error
        except ValueError as error:
            raise ValueError(f"{path}: {controller}: {error}") from error


@dataclass(frozen=True)
class Point:
    """One JointTrajectoryPoint: ``time_from_start`` in ns, the four value lists (empty = not given)."""

    time_from_start_ns: int
    positions: Sequence[float] = ()
    velocities: Sequence[float] = ()
    accelerations: Sequence[float] = ()
    effort: Sequence[float] = ()


@dataclass(frozen=True)
class Trajectory:
    """One JointTrajectory: joint names, points, and ``header.stamp`` in ns (0 = start now)."""

    joint_names: Sequence[str]
    points: Sequence[Point]
    stamp_ns: int = 0


@dataclass(frozen=True)
class Tolerance:
    """One control_msgs JointTolerance (0 = the controller's default, -1 = no tolerance)."""

    name: str
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


@dataclass
class GoalCheck:
    """What JTC does with a FollowJointTrajectory goal: rejects it (``rejections`` non-empty) or accepts
    it, falling back to its default tolerances when ``tolerance_errors`` is non-empty."""

    rejections: list[str] = field(default_factory=list)
    tolerance_errors: list[str] = field(default_factory=list)

    @property
    def accepted(self) -> bool:
        return not self.rejections


def _seconds(ns: int) -> float:
    return ns / NS_PER_S


def _field_size(rule_fields: list[str], joint_count: int, values: Sequence[float], name: str, i: int,
                allow_empty: bool) -> None:
    """validate_trajectory_point_field: ``values`` is empty (if allowed) or sized to the joint names."""
    if allow_empty and len(values) == 0:
        return
    if len(values) != joint_count:
        rule_fields.append(f"size_mismatch: Mismatch between joint_names size ({joint_count}) and {name} "
                           f"({len(values)}) at point #{i}.")


def check(trajectory: Trajectory, now_ns: int, parameters: JtcParameters) -> list[str]:
    """The rules ``trajectory`` breaks for a JTC with ``parameters`` at ROS time ``now_ns`` (empty: JTC
    accepts it). Each entry is ``"<rule>: <JTC's log message>"``, in the order JTC checks them."""
    problems: list[str] = []
    names = list(trajectory.joint_names)
    points = list(trajectory.points)
    dof = len(parameters.joints)
    if not parameters.allow_partial_joints_goal and len(names) != dof:
        problems.append(f"partial_joints: Joints on incoming trajectory don't match the controller joints. "
                        f"({len(names)} joint names, the controller has {dof} joints)")
    if not names:
        problems.append("empty_joint_names: Empty joint names on incoming trajectory.")
    if not points:
        problems.append("empty_trajectory: Empty trajectory received.")
    known = set(parameters.joints)
    for name in names:
        if name not in known:
            problems.append(f"unknown_joint: Incoming joint {name} doesn't match the controller's joints.")
    if not points:
        return problems  # the remaining rules read points
    last = points[-1]
    if not parameters.allow_nonzero_velocity_at_trajectory_end:
        for i, velocity in enumerate(last.velocities):
            if abs(velocity) > FLT_EPSILON:  # False for NaN, as in C++
                joint = names[i] if i < len(names) else f"#{i} (beyond the joint names: JTC throws out_of_range)"
                problems.append(f"nonzero_end_velocity: Velocity of last trajectory point of joint {joint} is not "
                                f"zero: {velocity:.15f} (point #{len(points) - 1})")
    if trajectory.stamp_ns != 0:
        if trajectory.stamp_ns < 0:
            problems.append(f"ends_in_past: header.stamp {trajectory.stamp_ns} ns is negative (rclcpp::Time throws)")
        else:
            end_ns = trajectory.stamp_ns + last.time_from_start_ns
            if end_ns < now_ns:
                problems.append(f"ends_in_past: Received trajectory with non-zero start time "
                                f"({_seconds(trajectory.stamp_ns):f}) that ends in the past ({_seconds(end_ns):f}) "
                                f"(now {_seconds(now_ns):f}, {_seconds(now_ns - end_ns):.6f} s late)")
    joint_count = len(names)
    previous_ns = 0
    for i, point in enumerate(points):
        if i > 0 and point.time_from_start_ns <= previous_ns:
            problems.append(f"time_not_increasing: Time between points {i - 1} and {i} is not strictly increasing, "
                            f"it is {_seconds(previous_ns):f} and {_seconds(point.time_from_start_ns):f} respectively")
        previous_ns = point.time_from_start_ns
        if parameters.allow_integration_in_goal_trajectories:
            if not point.positions and not point.velocities and not point.accelerations:
                problems.append(f"no_point_data: The given trajectory has no position, velocity, or acceleration "
                                f"points. (point #{i})")
            for values, name in ((point.positions, "positions"), (point.velocities, "velocities"),
                                 (point.accelerations, "accelerations")):
                if len(values):
                    _field_size(problems, joint_count, values, name, i, allow_empty=False)
        else:
            _field_size(problems, joint_count, point.positions, "positions", i, allow_empty=False)
            _field_size(problems, joint_count, point.velocities, "velocities", i, allow_empty=True)
            _field_size(problems, joint_count, point.accelerations, "accelerations", i, allow_empty=True)
        if not parameters.has_effort_command_interface and len(point.effort):
            problems.append(f"effort_without_interface: Trajectories with effort fields are only supported for "
                            f"controllers using the 'effort' command interface. (point #{i})")
    return problems


def _resolve_tolerance(value: float) -> bool:
    """resolve_tolerance_source's legality test: > 0, the erase value -1 (within FLT_EPSILON), or 0."""
    return value >= 0.0 or abs(value - ERASE_TOLERANCE) < FLT_EPSILON


def _tolerance_errors(kind: str, tolerances: Iterable[Tolerance], joints: Sequence[str]) -> list[str]:
    for tolerance in tolerances:
        if tolerance.name not in joints:
            return [f"{kind}: joint '{tolerance.name}' specified in goal.{kind} does not exist. "
                    f"Using default tolerances."]
        for quantity in ("position", "velocity", "acceleration"):
            if not _resolve_tolerance(getattr(tolerance, quantity)):
                return [f"{kind}: joint '{tolerance.name}' specified in goal.{kind} has a invalid {quantity} "
                        f"tolerance. Using default tolerances."]
    return []


def check_goal(trajectory: Trajectory, now_ns: int, parameters: JtcParameters,
               path_tolerance: Sequence[Tolerance] = (), goal_tolerance: Sequence[Tolerance] = (),
               goal_time_tolerance_ns: int = 0, controller_active: bool = True) -> GoalCheck:
    """A FollowJointTrajectory goal as JTC's ``goal_received_callback`` (reject or accept) and
    ``get_segment_tolerances`` (which tolerances it runs with) treat it."""
    result = GoalCheck()
    if not controller_active:
        result.rejections.append("controller_inactive: Can't accept new action goals. Controller is not running.")
        return result
    result.rejections = check(trajectory, now_ns, parameters)
    if result.rejections:
        return result
    # get_segment_tolerances returns the defaults at its first error: it reports at most one
    goal_time = _seconds(goal_time_tolerance_ns)
    if not _resolve_tolerance(goal_time):
        result.tolerance_errors.append(f"goal_time_tolerance: Specified illegal goal_time_tolerance: {goal_time:f}. "
                                       f"Using default tolerances")
        return result
    result.tolerance_errors = (_tolerance_errors("path_tolerance", path_tolerance, parameters.joints)
                               or _tolerance_errors("goal_tolerance", goal_tolerance, parameters.joints))
    return result


# ---- adapters from messages (duck-typed: rclpy messages and rosbags-decoded ones alike) -------------
def _ns(stamp: Any) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _floats(values: Any) -> list[float]:
    return [float(v) for v in values]


def trajectory_from_message(message: Any) -> Trajectory:
    """A ``trajectory_msgs/JointTrajectory`` (or an object with its attribute names) as :class:`Trajectory`."""
    return Trajectory(
        joint_names=[str(n) for n in message.joint_names],
        points=[Point(_ns(p.time_from_start), _floats(p.positions), _floats(p.velocities), _floats(p.accelerations),
                      _floats(p.effort)) for p in message.points],
        stamp_ns=_ns(message.header.stamp),
    )


def tolerances_from_message(tolerances: Iterable[Any]) -> list[Tolerance]:
    """control_msgs JointTolerance messages (``name``, ``position``, ``velocity``, ``acceleration``)."""
    return [Tolerance(str(t.name), float(t.position), float(t.velocity), float(t.acceleration)) for t in tolerances]


def check_goal_message(goal: Any, now_ns: int, parameters: JtcParameters, controller_active: bool = True,
                       ) -> GoalCheck:
    """:func:`check_goal` on a ``FollowJointTrajectory.Goal`` (or an object with its attribute names)."""
    return check_goal(trajectory_from_message(goal.trajectory), now_ns, parameters,
                      tolerances_from_message(goal.path_tolerance), tolerances_from_message(goal.goal_tolerance),
                      _ns(goal.goal_time_tolerance), controller_active)


__all__ = [
    "FLT_EPSILON",
    "JTC_TYPE",
    "GoalCheck",
    "JtcParameters",
    "Point",
    "Tolerance",
    "Trajectory",
    "check",
    "check_goal",
    "check_goal_message",
    "tolerances_from_message",
    "trajectory_from_message",
]
