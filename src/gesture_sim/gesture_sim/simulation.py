"""The servo loop: a trajectory follower feeding the character's PD servos at a fixed control rate.

Every control period (default 10 ms, 100 Hz) the follower is sampled at the current simulation time,
the sample passes a joint-limits stage, and the servo reference moves linearly from the last setpoint
to the new one over the physics steps of that period, as a servo drive interpolates between the updates
of a joint controller running at 100 Hz on a real robot, with the setpoint's inertia torque as feed-forward
(:meth:`gesture_sim.model.HumanoidModel.step_interpolated`).

The joint-limits stage is a :class:`gesture_motion.limits.LimitsFilter` at the control period (the role
of ros2_control's ``joint_limits`` saturation in front of the hardware): whatever a publisher sends --
a 2 rad jump, a late trajectory whose plan has moved on, a stamp on another clock -- the setpoint never
moves faster than the URDF velocity limit nor changes speed faster than the acceleration limit, and it
brakes before the position limits. A feasible trajectory passes unchanged; every control period in
which the stage held the setpoint away from the trajectory is counted (:attr:`Simulation.limited_steps`,
:attr:`Simulation.last_limited`) so the node can warn.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose
from gesture_motion.joint_limits import JointLimits, load_joint_limits
from gesture_motion.limits import JointLimitArrays, LimitsFilter
from gesture_sim.follower import LimitPolicy, TrajectoryCommand, TrajectoryFollower, ValidTrajectory
from gesture_sim.model import HumanoidModel, ServoConfig

# setpoint further than this from the trajectory's sample: the limits stage is holding it back
LIMITED_TOLERANCE_RAD = 1e-4


def setpoint_limits(limits: JointLimits, control_period_s: float) -> JointLimitArrays:
    """The limits the setpoint stage enforces; a joint without an acceleration limit may reach its full
    speed within one control period (only its velocity and position limits then bind)."""
    acceleration = np.where(np.isfinite(limits.acceleration), limits.acceleration,
                            limits.velocity / control_period_s)
    return JointLimitArrays(limits.names, limits.lower, limits.upper, limits.velocity, acceleration)


class Simulation:
    """MuJoCo character + trajectory follower, advanced in whole control periods of sim time."""

    def __init__(
        self,
        urdf_path: str | Path | None = None,
        limits_yaml: str | Path | None = None,
        initial_pose: Mapping[str, float] | None = None,
        control_rate_hz: float = 100.0,
        servo: ServoConfig | None = None,
        policy: LimitPolicy = "clamp",
    ) -> None:
        """Defaults: the repository's character, its acceleration limits and its rest pose."""
        urdf_path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
        if limits_yaml is None and urdf_path == default_urdf_path():
            limits_yaml = default_limits_path()
        if initial_pose is None:
            initial_pose = load_rest_pose() if urdf_path == default_urdf_path() else {}
        servo = servo if servo is not None else ServoConfig()
        if control_rate_hz <= 0:
            raise ValueError(f"control_rate_hz must be positive, got {control_rate_hz}")
        substeps = round(1.0 / (control_rate_hz * servo.timestep_s))
        if substeps < 1 or abs(substeps * servo.timestep_s * control_rate_hz - 1.0) > 1e-6:
            raise ValueError(
                f"control period 1/{control_rate_hz} s must be a whole number of {servo.timestep_s} s physics steps"
            )
        self.limits = load_joint_limits(urdf_path, limits_yaml)
        self.humanoid = HumanoidModel(urdf_path, self.limits, servo, initial_pose)
        self.follower = TrajectoryFollower(self.limits, self.humanoid.positions(), policy)
        self.control_period_s = 1.0 / control_rate_hz
        self.substeps = substeps
        self.limiter = LimitsFilter(setpoint_limits(self.limits, self.control_period_s), self.humanoid.positions())
        self._setpoint = self.limiter.positions.copy()
        self._setpoint_velocity = np.zeros_like(self._setpoint)
        #: control periods in which the limits stage held the setpoint away from the trajectory
        self.limited_steps = 0
        #: what the last of them was (joint, distance), for the node's warning
        self.last_limited = ""

    @property
    def time(self) -> float:
        return self.humanoid.time

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.limits.names

    def submit(self, command: TrajectoryCommand) -> ValidTrajectory:
        """Merges a trajectory at the current sim time (TrajectoryError if it is rejected)."""
        return self.follower.set_trajectory(command, self.time)

    def step_control(self) -> None:
        """One control period: sample the trajectory, limit the setpoint, run the physics steps of the period."""
        wanted_q, _ = self.follower.sample(self.time)
        positions, velocities = self.limiter.step(wanted_q, self.control_period_s)
        gap = np.abs(positions - wanted_q)
        limited = gap > LIMITED_TOLERANCE_RAD
        if limited.any():
            self.limited_steps += 1
            j = int(np.argmax(gap))
            self.last_limited = (f"joint {self.joint_names[j]!r} held {gap[j]:.3g} rad from its trajectory at sim time "
                                 f"{self.time:.3f} s (the trajectory asks for more than the velocity or acceleration "
                                 "limit)")
        # the setpoint's acceleration, within the limit by the filter's construction: the inertia feed-forward
        accelerations = (velocities - self._setpoint_velocity) / self.control_period_s
        previous_velocity, self._setpoint_velocity = self._setpoint_velocity, velocities
        # the velocity reference is the setpoint's own (a backward difference within the limits): a sample's
        # velocity can disagree with its positions (a jump's slope, a stamp far off), and a velocity reference
        # the positions do not follow drove the executed acceleration to 11x its limit in the fault matrix
        # first-order hold: the position reference moves linearly over the period's physics steps, as a servo
        # drive interpolates between controller updates (a stair-step reference makes the servo's executed
        # acceleration overshoot the setpoint's by 30-50 %; interpolated, 12-18 %)
        # the velocity reference ramps from the last setpoint's speed to this one's over the period, as the
        # feed-forward accelerates it (model.step_interpolated)
        self.humanoid.step_interpolated(self._setpoint, positions, velocities, self.substeps, accelerations,
                                        start_velocities=previous_velocity)
        self._setpoint = positions

    def advance(self, duration_s: float) -> None:
        """Whole control periods until at least ``duration_s`` more sim time has passed."""
        n_periods = int(np.ceil(duration_s / self.control_period_s - 1e-9))
        for _ in range(max(n_periods, 0)):
            self.step_control()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured (positions, velocities, efforts) of the joints, ordered like ``joint_names``."""
        return self.humanoid.positions(), self.humanoid.velocities(), self.humanoid.efforts()
