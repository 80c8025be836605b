"""The servo loop: a trajectory follower feeding the character's PD servos at a fixed control rate.

Every control period (default 10 ms, 100 Hz) the follower is sampled at the current simulation time
and the references are held (zero-order hold) over the physics steps of that period, as a joint
controller running at 100 Hz on a real robot would.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from gesture_sim.character import default_limits_path, default_urdf_path, load_rest_pose
from gesture_sim.follower import LimitPolicy, TrajectoryCommand, TrajectoryFollower, ValidTrajectory
from gesture_sim.joint_limits import load_joint_limits
from gesture_sim.model import HumanoidModel, ServoConfig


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
        """One control period: sample the references, then run the physics steps of the period."""
        positions, velocities = self.follower.sample(self.time)
        self.humanoid.command(positions, velocities)
        self.humanoid.step(self.substeps)

    def advance(self, duration_s: float) -> None:
        """Whole control periods until at least ``duration_s`` more sim time has passed."""
        n_periods = int(np.ceil(duration_s / self.control_period_s - 1e-9))
        for _ in range(max(n_periods, 0)):
            self.step_control()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured (positions, velocities, efforts) of the joints, ordered like ``joint_names``."""
        return self.humanoid.positions(), self.humanoid.velocities(), self.humanoid.efforts()
