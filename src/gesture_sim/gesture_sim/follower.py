"""Joint trajectory following with ``joint_trajectory_controller`` semantics, ROS-free.

A trajectory (joint names, points with ``time_from_start``, positions and optional velocities, a
start time; ``None`` start = now) *replaces the future* of the joints it names from its start time
on: what was planned before the start time is kept, everything after it is dropped. The first segment
starts from the reference (position and velocity) the old plan had at the start time, so a stream of
short trajectories joins without jumps. A joint not named in a trajectory keeps its own plan (the
character's arms, head and torso can be driven by separate sources). After the last point the joint
holds the last position with zero velocity.

Interpolation on time, per segment:
- positions only: linear; the reference velocity is the segment's slope;
- velocities given at both ends: cubic Hermite (position and velocity continuous).
Accelerations in a trajectory are checked (length, finite) but not used.

Bad input raises :class:`TrajectoryError` with one line naming the point, the joint and the value:
no joints, no points, duplicate or unknown joints, mismatched lengths, NaN or infinite values,
negative or non-increasing ``time_from_start``, velocities given for some points only, a start time
so far in the past that the whole trajectory has ended before now (a trajectory that started in the
past but has not ended is followed from now on, as joint_trajectory_controller does). Positions
outside the limits are clamped into them (policy ``"clamp"``, default, a warning names each joint) or
rejected (``"reject"``); the same for velocities beyond the velocity limit. Samples are always
clamped into the position and velocity limits, so a Hermite overshoot never leaves them either.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gesture_motion.joint_limits import JointLimits

LimitPolicy = Literal["clamp", "reject"]


class TrajectoryError(ValueError):
    """A trajectory that was rejected; the message names the problem, joint and value."""


@dataclass(frozen=True)
class TrajectoryCommand:
    """A joint trajectory as received (ragged lists allowed, checked by :func:`validate_trajectory`).

    ``start_time`` is in the follower's clock (seconds); ``None`` means "now" (ROS stamp zero).
    """

    joint_names: Sequence[str]
    times_from_start: Sequence[float]
    positions: Sequence[Sequence[float]]
    velocities: Sequence[Sequence[float]] = ()
    accelerations: Sequence[Sequence[float]] = ()
    start_time: float | None = None


@dataclass(frozen=True)
class ValidTrajectory:
    """A checked trajectory: ``positions`` (n_points, n_joints), ``velocities`` the same or None."""

    joint_names: tuple[str, ...]
    times_from_start: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    start_time: float | None
    warnings: tuple[str, ...] = ()


def _per_point(values: Sequence[Sequence[float]], kind: str, n_points: int, n_joints: int) -> np.ndarray | None:
    """(n_points, n_joints) array, None when no point has this field; TrajectoryError on bad lengths."""
    lengths = [len(v) for v in values]
    if not values or all(n == 0 for n in lengths):
        return None
    if len(values) != n_points:
        raise TrajectoryError(f"{kind} given for {len(values)} of {n_points} points")
    for k, n in enumerate(lengths):
        if n == 0:
            raise TrajectoryError(f"point {k} has no {kind} while other points have them")
        if n != n_joints:
            raise TrajectoryError(f"point {k} has {n} {kind} for {n_joints} joints")
    return np.array(values, dtype=float)


def _check_finite(array: np.ndarray, kind: str, names: Sequence[str]) -> None:
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        k, j = (int(i) for i in bad[0])
        raise TrajectoryError(f"point {k} joint {names[j]!r}: {kind} is {array[k, j]} (must be finite)")


def _apply_limit(
    values: np.ndarray, low: np.ndarray, high: np.ndarray, kind: str, names: Sequence[str], policy: LimitPolicy
) -> tuple[np.ndarray, list[str]]:
    outside = (values < low) | (values > high)
    warnings = []
    for j in (int(i) for i in np.flatnonzero(outside.any(axis=0))):
        k = int(np.flatnonzero(outside[:, j])[0])
        value = values[k, j]
        text = f"joint {names[j]!r}: {kind} {value:.6g} at point {k} outside [{low[j]:.6g}, {high[j]:.6g}]"
        if policy == "reject":
            raise TrajectoryError(text)
        n_bad = int(outside[:, j].sum())
        warnings.append(f"{text}; clamped ({n_bad} point{'s' if n_bad > 1 else ''})")
    return np.clip(values, low, high), warnings


def validate_trajectory(
    command: TrajectoryCommand, limits: JointLimits, policy: LimitPolicy = "clamp", tolerance: float = 1e-6
) -> ValidTrajectory:
    """Checks a trajectory against the joint limits (see the module docstring for every rule).

    Positions within ``tolerance`` (rad) outside a limit are clamped silently under either policy.
    """
    if policy not in ("clamp", "reject"):
        raise ValueError(f"limit policy must be 'clamp' or 'reject', got {policy!r}")
    names = tuple(command.joint_names)
    if not names:
        raise TrajectoryError("trajectory names no joints")
    n_points = len(command.times_from_start)
    if n_points == 0 or len(command.positions) == 0:
        raise TrajectoryError("trajectory has no points")
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise TrajectoryError(f"joint {name!r} is named twice")
        seen.add(name)
        if name not in limits.names:
            raise TrajectoryError(f"unknown joint {name!r}; known joints: {', '.join(limits.names)}")
    if command.start_time is not None and not math.isfinite(command.start_time):
        raise TrajectoryError(f"start time is {command.start_time} (must be finite)")
    positions = _per_point(command.positions, "positions", n_points, len(names))
    if positions is None:
        raise TrajectoryError("trajectory points have no positions")
    velocities = _per_point(command.velocities, "velocities", n_points, len(names))
    accelerations = _per_point(command.accelerations, "accelerations", n_points, len(names))
    times = np.array(command.times_from_start, dtype=float)
    for k, t in enumerate(times):
        if not math.isfinite(t) or t < 0:
            raise TrajectoryError(f"point {k}: time_from_start {t} s must be finite and >= 0")
        if k > 0 and t <= times[k - 1]:
            raise TrajectoryError(
                f"point {k}: time_from_start {t:.6g} s is not after point {k - 1} ({times[k - 1]:.6g} s)"
            )
    _check_finite(positions, "position", names)
    if velocities is not None:
        _check_finite(velocities, "velocity", names)
    if accelerations is not None:
        _check_finite(accelerations, "acceleration", names)
    sub = limits.select(names)
    # rounding noise just outside a limit is clamped without a word
    positions = np.where(sub.within(positions, tolerance), sub.clip_positions(positions), positions)
    positions, warnings = _apply_limit(positions, sub.lower, sub.upper, "position", names, policy)
    if velocities is not None:
        velocities, velocity_warnings = _apply_limit(
            velocities, -sub.velocity, sub.velocity, "velocity", names, policy
        )
        warnings += velocity_warnings
    return ValidTrajectory(names, times, positions, velocities, command.start_time, tuple(warnings))


@dataclass(frozen=True)
class _JointPlan:
    """Knots of one joint: times (s), positions, velocities, and whether the segment from each knot
    to the next is cubic Hermite (else linear, velocities unused). Holds before the first and after
    the last knot."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    hermite: np.ndarray

    @staticmethod
    def holding(position: float, time: float) -> _JointPlan:
        return _JointPlan(np.array([time]), np.array([position]), np.array([0.0]), np.array([False]))

    def tail(self, first: int) -> _JointPlan:
        return _JointPlan(self.times[first:], self.positions[first:], self.velocities[first:], self.hermite[first:])


def _sample_plan(plan: _JointPlan, t: float) -> tuple[float, float]:
    times = plan.times
    if t < times[0]:
        return float(plan.positions[0]), 0.0
    if t >= times[-1]:
        return float(plan.positions[-1]), 0.0
    k = int(np.searchsorted(times, t, side="right")) - 1
    t0, t1 = times[k], times[k + 1]
    p0, p1 = plan.positions[k], plan.positions[k + 1]
    h = t1 - t0
    if not plan.hermite[k]:
        slope = (p1 - p0) / h
        return float(p0 + slope * (t - t0)), float(slope)
    v0, v1 = plan.velocities[k], plan.velocities[k + 1]
    s = (t - t0) / h  # cubic Hermite basis on s in [0, 1]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    position = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    velocity = (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1
    return float(position), float(velocity)


class TrajectoryFollower:
    """Reference positions and velocities of every joint (ordered like ``limits.names``) over time.

    ``set_trajectory(command, now)`` merges a trajectory; ``sample(t)`` gives the servo references.
    Times are seconds on one clock chosen by the caller (the simulator's sim time).
    """

    def __init__(
        self,
        limits: JointLimits,
        initial_positions: np.ndarray,
        policy: LimitPolicy = "clamp",
        tolerance: float = 1e-6,
    ) -> None:
        initial = np.asarray(initial_positions, dtype=float)
        if initial.shape != (len(limits),):
            raise ValueError(f"initial_positions: expected {len(limits)} values, got shape {initial.shape}")
        if policy not in ("clamp", "reject"):
            raise ValueError(f"limit policy must be 'clamp' or 'reject', got {policy!r}")
        self.limits = limits
        self.policy: LimitPolicy = policy
        self.tolerance = tolerance
        start = limits.clip_positions(initial)
        self._plans = [_JointPlan.holding(float(p), 0.0) for p in start]

    def set_trajectory(self, command: TrajectoryCommand, now: float) -> ValidTrajectory:
        """Validates and merges ``command``; returns it checked (with clamp warnings). Raises TrajectoryError."""
        trajectory = validate_trajectory(command, self.limits, self.policy, self.tolerance)
        start = now if trajectory.start_time is None else trajectory.start_time
        end = start + float(trajectory.times_from_start[-1])
        if end < now:  # as joint_trajectory_controller (validate_trajectory_msg): nothing of it is left to follow
            raise TrajectoryError(
                f"trajectory ends at {end:.6g} s, {now - end:.6g} s before now ({now:.6g} s): it arrived after "
                "its last point (delivered late, or stamped on another clock; a zero stamp means now)"
            )
        for i, name in enumerate(trajectory.joint_names):
            j = self.limits.index(name)
            velocities = (
                trajectory.velocities[:, i] if trajectory.velocities is not None
                else np.zeros(len(trajectory.times_from_start))
            )
            self._replace_future(
                j, start, trajectory.times_from_start, trajectory.positions[:, i], velocities,
                hermite=trajectory.velocities is not None,
            )
        self.prune(now)
        return trajectory

    def _replace_future(
        self, j: int, start: float, offsets: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
        hermite: bool,
    ) -> None:
        plan = self._plans[j]
        p_start, v_start = _sample_plan(plan, start)
        keep = plan.times < start
        kept_hermite = plan.hermite[keep].copy()
        if start >= plan.times[-1] and kept_hermite.size:
            kept_hermite[-1] = False  # the old plan was holding its last point up to the start
        # splitting the old segment at the start keeps its shape: a line stays a line, and a cubic split
        # at its own position and velocity is the same cubic
        times = [plan.times[keep], np.array([start]) if offsets[0] > 0 else np.zeros(0), start + offsets]
        knots_p = [plan.positions[keep], np.array([p_start]) if offsets[0] > 0 else np.zeros(0), positions]
        knots_v = [plan.velocities[keep], np.array([v_start]) if offsets[0] > 0 else np.zeros(0), velocities]
        modes = [kept_hermite, np.array([hermite]) if offsets[0] > 0 else np.zeros(0, bool),
                 np.full(len(offsets), hermite)]
        self._plans[j] = _JointPlan(
            np.concatenate(times), np.concatenate(knots_p), np.concatenate(knots_v), np.concatenate(modes)
        )

    def prune(self, now: float) -> None:
        """Forgets knots that can no longer matter (all but the last one at or before ``now``)."""
        for j, plan in enumerate(self._plans):
            first = max(int(np.searchsorted(plan.times, now, side="right")) - 1, 0)
            if first > 0:
                self._plans[j] = plan.tail(first)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference (positions, velocities) at time ``t``, inside the position and velocity limits."""
        samples = np.array([_sample_plan(plan, t) for plan in self._plans])
        positions = self.limits.clip_positions(samples[:, 0])
        velocities = self.limits.clip_velocities(samples[:, 1])
        # at a limit, a velocity pushing outward would fight the position servo
        velocities[(positions <= self.limits.lower) & (velocities < 0)] = 0.0
        velocities[(positions >= self.limits.upper) & (velocities > 0)] = 0.0
        return positions, velocities

    def end_time(self) -> float:
        """Time of the last knot over all joints (after it every joint holds)."""
        return max(float(plan.times[-1]) for plan in self._plans)

    def hold(self, positions: np.ndarray, now: float) -> None:
        """Drops every plan and holds ``positions`` (clamped) from ``now`` on."""
        held = self.limits.clip_positions(np.asarray(positions, dtype=float))
        self._plans = [_JointPlan.holding(float(p), now) for p in held]
