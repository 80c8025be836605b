"""Safety figures of the executed motion: a recorded joint-state stream against the joint limits.

What a robot did is what its ``/joint_states`` say, not what was commanded. This module takes the
stream as numpy arrays -- ``stamps`` (n,) in seconds, strictly increasing (the messages' header
stamps), ``positions`` (n, j) in rad -- and returns numbers: peak speed and acceleration as multiples
of the limits, samples over a multiple of a limit, time to rest after an event, displacement in a
window, gaps in the stream.

Differences, over a stride of k samples (default 1, i.e. consecutive messages):

- velocity v_i = (q_{i+k} - q_i) / (t_{i+k} - t_i), the mean velocity over [t_i, t_{i+k}];
- acceleration a_i = (v_{i+k} - v_i) / ((t_{i+2k} - t_i) / 2), twice the second divided difference
  q[t_i, t_{i+k}, t_{i+2k}] (for equal spacing h the central difference (q_i - 2 q_{i+k} + q_{i+2k}) / h^2).

Noise: both are divided differences, and a divided difference equals the derivative at an instant
inside its interval (mean value theorem; for a motion whose acceleration jumps, a weighted mean of it
over the interval). On noise-free positions, such as the simulator's, they therefore never exceed the
true peak: no smoothing and no tolerance are applied, and a spike shorter than a sample interval is
under-reported, never invented. A dropped message widens one interval and the difference over it is
still such a mean (:meth:`ExecutedMotion.gaps` counts the drops separately). Positions measured with
noise of sigma rad carry about sigma * sqrt(2) / (k h) of velocity noise and sigma * sqrt(6) / (k h)^2
of acceleration noise (h the sample interval): for a real encoder choose the stride so those are small
against the limits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gesture_motion.joint_limits import JointLimits

#: default speed below which a joint counts as at rest (rad/s, every joint, finite-difference velocity)
REST_SPEED_RAD_S = 0.05
#: default time the arm must stay below the rest speed before it counts as at rest (s)
REST_SETTLE_S = 0.2


@dataclass(frozen=True)
class StreamGaps:
    """Intervals between successive stamps longer than ``factor`` x the nominal period."""

    count: int
    longest_s: float
    nominal_period_s: float


class ExecutedMotion:
    """A joint-state stream with its joints' velocity and acceleration limits.

    ``velocity_limits`` and ``acceleration_limits`` are (j,) arrays aligned with the position columns
    (rad/s, rad/s^2; ``inf`` for a joint without a limit). ``stride`` is the k of the differences (see
    the module docstring). Bad input raises ValueError naming the array, the sample and the value.
    """

    def __init__(self, stamps: np.ndarray, positions: np.ndarray, velocity_limits: np.ndarray,
                 acceleration_limits: np.ndarray, stride: int = 1) -> None:
        self.stamps = np.asarray(stamps, dtype=float)
        self.positions = np.asarray(positions, dtype=float)
        self.velocity_limits = np.asarray(velocity_limits, dtype=float)
        self.acceleration_limits = np.asarray(acceleration_limits, dtype=float)
        self.stride = stride
        self._check()

    @classmethod
    def for_joints(cls, stamps: np.ndarray, positions: np.ndarray, names: Sequence[str], limits: JointLimits,
                   stride: int = 1) -> ExecutedMotion:
        """The stream of the joints ``names`` (the position columns), with those joints' limits."""
        selected = limits.select(names)  # KeyError naming an unknown joint
        return cls(stamps, positions, selected.velocity, selected.acceleration, stride)

    def _check(self) -> None:
        stamps, positions = self.stamps, self.positions
        if stamps.ndim != 1:
            raise ValueError(f"stamps: expected a 1-D array of seconds, got shape {stamps.shape}")
        if positions.ndim != 2 or positions.shape[0] != stamps.size:
            raise ValueError(f"positions: expected shape ({stamps.size}, n_joints) to match the stamps, "
                             f"got {positions.shape}")
        n_joints = positions.shape[1]
        for name, limit in (("velocity_limits", self.velocity_limits),
                            ("acceleration_limits", self.acceleration_limits)):
            if limit.shape != (n_joints,):
                raise ValueError(f"{name}: expected {n_joints} values (one per joint), got shape {limit.shape}")
            bad = np.flatnonzero(~(limit > 0))
            if bad.size:
                raise ValueError(f"{name}[{bad[0]}] = {limit[bad[0]]}: limits must be positive (inf for none)")
        if not isinstance(self.stride, int) or isinstance(self.stride, bool) or self.stride < 1:
            raise ValueError(f"stride: expected a positive number of samples, got {self.stride!r}")
        bad = np.flatnonzero(~np.isfinite(stamps))
        if bad.size:
            raise ValueError(f"stamps[{bad[0]}] = {stamps[bad[0]]}: stamps must be finite")
        rows, cols = np.nonzero(~np.isfinite(positions))
        if rows.size:
            raise ValueError(f"positions[{rows[0]}, {cols[0]}] = {positions[rows[0], cols[0]]}: "
                             "positions must be finite")
        steps = np.diff(stamps)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"stamps must increase: stamps[{i + 1}] = {stamps[i + 1]!r} after "
                             f"stamps[{i}] = {stamps[i]!r}")

    def __len__(self) -> int:
        return int(self.stamps.size)

    # ---- differences -------------------------------------------------------------------------------
    def velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """(interval start times (m,), velocities (m, j)): mean velocity over each stride of samples."""
        k = self.stride
        dt = self.stamps[k:] - self.stamps[:-k]
        return self.stamps[:-k], (self.positions[k:] - self.positions[:-k]) / dt[:, None]

    def accelerations(self) -> tuple[np.ndarray, np.ndarray]:
        """(first sample times (m,), accelerations (m, j)): twice the second divided differences."""
        k = self.stride
        _, v = self.velocities()
        span = self.stamps[2 * k:] - self.stamps[:-2 * k]
        return self.stamps[:-2 * k], (v[k:] - v[:-k]) / (span[:, None] / 2)

    # ---- against the limits ------------------------------------------------------------------------
    def velocity_ratios(self) -> np.ndarray:
        """Per joint, max |velocity| / velocity limit (0 with fewer than stride + 1 samples)."""
        _, v = self.velocities()
        return _peak(np.abs(v) / self.velocity_limits, self.positions.shape[1])

    def acceleration_ratios(self) -> np.ndarray:
        """Per joint, max |acceleration| / acceleration limit (0 with fewer than 2 stride + 1 samples)."""
        _, a = self.accelerations()
        return _peak(np.abs(a) / self.acceleration_limits, self.positions.shape[1])

    def samples_over_velocity(self, ratio: float) -> int:
        """Velocity samples (intervals) in which some joint moved faster than ``ratio`` x its limit."""
        _, v = self.velocities()
        return int(np.count_nonzero(np.any(np.abs(v) > ratio * self.velocity_limits, axis=1)))

    def samples_over_acceleration(self, ratio: float) -> int:
        """Acceleration samples in which some joint exceeded ``ratio`` x its limit."""
        _, a = self.accelerations()
        return int(np.count_nonzero(np.any(np.abs(a) > ratio * self.acceleration_limits, axis=1)))

    # ---- events ------------------------------------------------------------------------------------
    def window(self, start: float = -math.inf, end: float = math.inf) -> ExecutedMotion:
        """The samples with start <= stamp <= end, same limits and stride."""
        keep = (self.stamps >= start) & (self.stamps <= end)
        return ExecutedMotion(self.stamps[keep], self.positions[keep], self.velocity_limits,
                              self.acceleration_limits, self.stride)

    def time_to_rest(self, after: float, speed_rad_s: float = REST_SPEED_RAD_S,
                     settle_s: float = REST_SETTLE_S) -> float:
        """Seconds from ``after`` until every joint is slower than ``speed_rad_s`` for good.

        From the first sample at or after ``after`` on: the start of the first velocity interval from which
        every later interval, to the end of the stream, has all joints below ``speed_rad_s``; the stream must
        go on at least ``settle_s`` beyond it. ``inf`` when the arm never comes to rest that way (it still
        moves at the end, or rests for less than ``settle_s``). ValueError without samples after ``after``.
        """
        times, v = self.window(start=after).velocities()
        if times.size == 0:
            raise ValueError(f"time_to_rest: fewer than {self.stride + 1} joint states at or after t = {after:.3f} s "
                             f"(the stream ends at {self.stamps[-1] if len(self) else math.nan:.3f} s)")
        moving = np.flatnonzero(np.any(np.abs(v) >= speed_rad_s, axis=1))
        first_still = 0 if moving.size == 0 else int(moving[-1]) + 1
        if first_still >= times.size:
            return math.inf
        rest_at = float(times[first_still])
        if self.stamps[-1] - rest_at < settle_s:
            return math.inf
        return max(rest_at - after, 0.0)

    def displacement(self, start: float, end: float = math.inf) -> np.ndarray:
        """Per joint, max |q(t) - q(start)| over start <= t <= end (rad); q(start) is the last sample at or
        before ``start`` (the first one after it when the stream begins later). ValueError if none is in range."""
        before = np.flatnonzero(self.stamps <= start)
        inside = (self.stamps >= start) & (self.stamps <= end)
        if not inside.any():
            raise ValueError(f"displacement: no joint states between t = {start:.3f} s and t = {end:.3f} s")
        reference = self.positions[before[-1]] if before.size else self.positions[np.flatnonzero(inside)[0]]
        return np.max(np.abs(self.positions[inside] - reference), axis=0)

    def gaps(self, factor: float = 1.5, nominal_period_s: float | None = None) -> StreamGaps:
        """Intervals longer than ``factor`` x the nominal period (default: the median interval)."""
        steps = np.diff(self.stamps)
        if steps.size == 0:
            return StreamGaps(0, 0.0, math.nan if nominal_period_s is None else nominal_period_s)
        period = float(np.median(steps)) if nominal_period_s is None else float(nominal_period_s)
        if not period > 0:
            raise ValueError(f"gaps: the nominal period must be positive, got {period!r}")
        long_steps = steps[steps > factor * period]
        return StreamGaps(int(long_steps.size), float(long_steps.max()) if long_steps.size else 0.0, period)


def _peak(ratios: np.ndarray, n_joints: int) -> np.ndarray:
    return ratios.max(axis=0) if ratios.shape[0] else np.zeros(n_joints)


class RunningFigures:
    """The figures of a long stream that arrives in blocks (a soak): bounded memory, same counts.

    :meth:`add` folds in the samples that arrived since the last call; the last two samples are kept so
    that differences run across blocks, and no interval or triple is counted twice: after any split into
    blocks the counts equal those of one :class:`ExecutedMotion` over the whole stream. :meth:`new_stream`
    starts an unrelated stream (a new run): no difference spans the two.
    Counts: ``over_velocity`` (velocity samples with some joint above ``velocity_ratio`` x its limit),
    ``over_acceleration[r]`` per ratio r of ``acceleration_ratios``; peaks; gaps longer than
    ``gap_factor`` x ``nominal_period_s``; ``duration_s`` and ``samples`` covered.
    """

    def __init__(self, velocity_limits: np.ndarray, acceleration_limits: np.ndarray, nominal_period_s: float,
                 velocity_ratio: float = 1.05, acceleration_ratios: Sequence[float] = (1.5, 2.0),
                 gap_factor: float = 1.5) -> None:
        self.velocity_limits = np.asarray(velocity_limits, dtype=float)
        self.acceleration_limits = np.asarray(acceleration_limits, dtype=float)
        if not nominal_period_s > 0:
            raise ValueError(f"nominal_period_s: expected a positive period, got {nominal_period_s!r}")
        self.nominal_period_s = float(nominal_period_s)
        self.velocity_ratio = float(velocity_ratio)
        self.gap_factor = float(gap_factor)
        self.samples = 0
        self.duration_s = 0.0
        self.over_velocity = 0
        self.over_acceleration = {float(r): 0 for r in acceleration_ratios}
        self.max_velocity_ratio = 0.0
        self.max_acceleration_ratio = 0.0
        self.gaps = 0
        self.longest_gap_s = 0.0
        self._tail_stamps = np.zeros(0)
        self._tail_positions = np.zeros((0, self.velocity_limits.size))

    def new_stream(self) -> None:
        self._tail_stamps = np.zeros(0)
        self._tail_positions = np.zeros((0, self.velocity_limits.size))

    def add(self, stamps: np.ndarray, positions: np.ndarray) -> None:
        """Fold in new samples (stamps after the previous block's); ValueError as :class:`ExecutedMotion`."""
        stamps = np.asarray(stamps, dtype=float)
        positions = np.asarray(positions, dtype=float).reshape(stamps.size, self.velocity_limits.size)
        if stamps.size == 0:
            return
        carried = self._tail_stamps.size
        motion = ExecutedMotion(np.concatenate([self._tail_stamps, stamps]),
                                np.concatenate([self._tail_positions, positions]),
                                self.velocity_limits, self.acceleration_limits)
        self.samples += stamps.size
        self._tail_stamps, self._tail_positions = motion.stamps[-2:], motion.positions[-2:]
        if len(motion) < 2:
            return
        first_interval = max(carried - 1, 0)  # intervals ending in a carried sample were counted before
        _, velocity = motion.velocities()
        _, acceleration = motion.accelerations()
        v_ratio = np.abs(velocity[first_interval:]) / self.velocity_limits
        a_ratio = np.abs(acceleration[max(carried - 2, 0):]) / self.acceleration_limits
        self.over_velocity += int(np.count_nonzero((v_ratio > self.velocity_ratio).any(axis=1)))
        for ratio in self.over_acceleration:
            self.over_acceleration[ratio] += int(np.count_nonzero((a_ratio > ratio).any(axis=1)))
        self.max_velocity_ratio = max(self.max_velocity_ratio, float(v_ratio.max(initial=0.0)))
        self.max_acceleration_ratio = max(self.max_acceleration_ratio, float(a_ratio.max(initial=0.0)))
        steps = np.diff(motion.stamps[first_interval:])
        long_steps = steps[steps > self.gap_factor * self.nominal_period_s]
        self.gaps += int(long_steps.size)
        self.longest_gap_s = max(self.longest_gap_s, float(long_steps.max(initial=0.0)))
        self.duration_s += float(steps.sum())
