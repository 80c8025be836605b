"""Limits filter: every setpoint respects position, velocity and acceleration limits.

The report's planner (chapter 7) produces poses for a virtual character; a robot (or the MuJoCo
humanoid) must also never be commanded beyond its joint limits. :class:`LimitsFilter` sits between the
planner and the output stream and turns any sequence of *target* positions into a sequence of *sent*
points that satisfies, for every joint and every step ``k`` (period ``dt``)::

    lower <= q_k <= upper                     (position)
    |v_k| <= v_max,  v_k = (q_k - q_{k-1}) / dt      (velocity = backward difference)
    |v_k - v_{k-1}| <= a_max * dt             (acceleration)

Method (per joint, independently: time-optimal rate limiting, not path-preserving scaling):

1. the target is clamped into ``[lower, upper]`` (NaN/inf targets mean "hold the last target");
2. the desired velocity is feed-forward plus correction: ``v_ff + err / dt`` where ``v_ff`` is the
   target's own velocity and ``err = target_k - q_{k-1} - v_ff dt`` is the remaining error; the
   correction is capped by the *exact discrete braking speed* for ``|err|`` (see :func:`braking_speed`),
   so a far target is approached at the largest speed from which the joint can still stop on it
   without overshoot;
3. the result is clipped to the velocity limit, to the acceleration window ``v_{k-1} +- a_max dt``, and
   to the braking speeds towards both position limits, so the joint can always stop before a limit.
   When the windows do not intersect (only possible if the previous state was already faster than a
   braking bound, e.g. after the limits were tightened), the acceleration limit wins and the joint
   brakes as hard as allowed; the position is clamped as a last resort.

Because each joint is filtered on its own, a saturated joint lags while others follow: the pose can
differ briefly from the planned one, but no limit is ever exceeded. :meth:`LimitsFilter.stop_step`
decelerates every joint to rest within its acceleration limit (the stop ramp and the e-stop);
:meth:`LimitsFilter.hold_step` targets the current position (stop ramp, then hold).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

_kernels: ModuleType | None
try:  # the compiled filter recursion (_kernels.c, the same floats); absent where no C compiler built it
    from gesture_motion import _kernels
except ImportError:
    _kernels = None


class LimitsError(ValueError):
    """Joint limits are malformed (names the joint, field, expected and got)."""


@dataclass(frozen=True)
class JointLimitArrays:
    """Per-joint limits as arrays, in the order of ``names`` (radians, rad/s, rad/s^2)."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        for field_name in ("lower", "upper", "velocity", "acceleration"):
            value = np.asarray(getattr(self, field_name), dtype=float).reshape(-1)
            if value.shape != (n,):
                raise LimitsError(f"limits.{field_name}: expected {n} values (one per joint), got {value.shape}")
            object.__setattr__(self, field_name, value)
        for j, name in enumerate(self.names):
            lo, hi, vel, acc = self.lower[j], self.upper[j], self.velocity[j], self.acceleration[j]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise LimitsError(f"joint {name!r}: expected finite lower <= upper, got [{lo}, {hi}]")
            if not (math.isfinite(vel) and vel > 0):
                raise LimitsError(f"joint {name!r}: velocity limit must be a positive number, got {vel}")
            if not (math.isfinite(acc) and acc > 0):
                raise LimitsError(f"joint {name!r}: acceleration limit must be a positive number, got {acc}")

    @classmethod
    def from_joint_limits(cls, limits: Any, names: Sequence[str] | None = None) -> JointLimitArrays:
        """From a :class:`gesture_motion.joint_limits.JointLimits` (or any object with a mapping of joints).

        Accepted shapes: an object whose ``joints`` (or itself) maps joint name -> entry with ``lower``,
        ``upper``, ``velocity`` and ``acceleration`` attributes or keys; or an object that already has
        the four arrays and ``names``. ``names`` selects and orders the joints (default: all).
        """
        if all(hasattr(limits, a) for a in ("names", "lower", "upper", "velocity", "acceleration")):
            all_names = tuple(limits.names)
            arrays = {a: np.asarray(getattr(limits, a), dtype=float) for a in ("lower", "upper", "velocity",
                                                                              "acceleration")}
            unknown = [n for n in (names or all_names) if n not in all_names]
            if unknown:
                raise LimitsError(f"no limits for joints {unknown}; limits cover {list(all_names)}")
            order = [all_names.index(n) for n in (names or all_names)]
            return cls(tuple(names or all_names), *(arrays[a][order] for a in ("lower", "upper", "velocity",
                                                                                "acceleration")))
        table = getattr(limits, "joints", limits)
        if not hasattr(table, "keys"):
            raise LimitsError(f"cannot read joint limits from {type(limits).__name__}: expected a mapping of joints")
        chosen = tuple(names) if names is not None else tuple(table.keys())
        values: dict[str, list[float]] = {a: [] for a in ("lower", "upper", "velocity", "acceleration")}
        for name in chosen:
            if name not in table:
                raise LimitsError(f"no limits for joint {name!r}; limits cover {sorted(table.keys())}")
            entry = table[name]
            for attr in values:
                raw = entry.get(attr) if isinstance(entry, dict) else getattr(entry, attr, None)
                if raw is None:
                    raise LimitsError(f"joint {name!r}: limits entry lacks {attr!r}")
                values[attr].append(float(raw))
        return cls(chosen, *(np.array(values[a]) for a in ("lower", "upper", "velocity", "acceleration")))

    def subset(self, names: Sequence[str]) -> JointLimitArrays:
        order = []
        for name in names:
            if name not in self.names:
                raise LimitsError(f"no limits for joint {name!r}; limits cover {list(self.names)}")
            order.append(self.names.index(name))
        return JointLimitArrays(tuple(names), self.lower[order], self.upper[order], self.velocity[order],
                                self.acceleration[order])

    def scaled(self, velocity_scale: float = 1.0, acceleration_scale: float = 1.0) -> JointLimitArrays:
        """The same limits with velocity/acceleration multiplied by factors in (0, 1] (safety margins)."""
        for label, scale in (("velocity_scale", velocity_scale), ("acceleration_scale", acceleration_scale)):
            if not (0 < scale <= 1):
                raise LimitsError(f"{label} must be in (0, 1], got {scale}")
        return JointLimitArrays(self.names, self.lower, self.upper, self.velocity * velocity_scale,
                                self.acceleration * acceleration_scale)


def braking_speed(distance: np.ndarray, acceleration: np.ndarray, dt: float) -> np.ndarray:
    """Largest next-step speed from which a joint can stop within ``distance`` (>= 0), exactly in discrete time.

    Model: after choosing speed ``v = x a dt`` the joint moves ``v dt`` and each later step lowers the speed
    by ``a dt``; the distance until rest is ``h ((n+1) x - n(n+1)/2)`` with ``h = a dt^2`` and
    ``n = floor(x)``. Inverting this increasing piecewise-linear function gives the bound.
    """
    h = acceleration * dt * dt
    d = np.maximum(distance, 0.0) / h
    n = np.floor((np.sqrt(1.0 + 8.0 * d) - 1.0) / 2.0)
    x = (d + n * (n + 1.0) / 2.0) / (n + 1.0)
    return np.asarray(x * acceleration * dt)


class _BrakingSpeeds:
    """:func:`braking_speed` of ``rows`` distance vectors at a time, for a step loop: the same floats, the
    joint constants computed once and the temporaries reused (fill :attr:`distances`, then call)."""

    def __init__(self, acceleration: np.ndarray, dt: float, rows: int) -> None:
        self.acceleration, self.dt = acceleration, dt
        self.h = acceleration * dt * dt
        self.distances = np.empty((rows, acceleration.shape[0]))
        self._d, self._n, self._x = (np.empty_like(self.distances) for _ in range(3))

    def of_distances(self) -> np.ndarray:
        d, n, x = self._d, self._n, self._x
        np.maximum(self.distances, 0.0, out=d)
        d /= self.h
        # n = floor((sqrt(1 + 8 d) - 1) / 2)
        np.multiply(d, 8.0, out=n)
        np.add(1.0, n, out=n)
        np.sqrt(n, out=n)
        n -= 1.0
        n /= 2.0
        np.floor(n, out=n)
        # x = (d + n (n + 1) / 2) / (n + 1), returned as x a dt
        np.add(n, 1.0, out=x)
        np.multiply(n, x, out=n)
        n /= 2.0
        np.add(d, n, out=n)
        np.divide(n, x, out=x)
        x *= self.acceleration
        x *= self.dt
        return x


class LimitsFilter:
    """Stateful per-joint rate limiter: see the module docstring for the guarantees and the method.

    ``positions`` and ``velocities`` are the last *sent* state; :meth:`step` returns the next one.
    """

    def __init__(self, limits: JointLimitArrays, positions: np.ndarray, velocities: np.ndarray | None = None,
                 ) -> None:
        self.limits = limits
        n = len(limits.names)
        q = np.asarray(positions, dtype=float).reshape(-1)
        if q.shape != (n,):
            raise LimitsError(f"initial positions: expected {n} values for joints {list(limits.names)}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise LimitsError("initial positions must be finite")
        # a start outside the limits is clamped: the first step then starts from a legal state
        self.positions = np.clip(q, limits.lower, limits.upper)
        v = np.zeros(n) if velocities is None else np.asarray(velocities, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise LimitsError(f"initial velocities: expected {n} finite values, got {v}")
        self.velocities = np.clip(v, -limits.velocity, limits.velocity)
        self._last_target = self.positions.copy()
        # the limits as the compiled kernel reads them (contiguous float64; limit arrays may be views)
        self._kernel_limits = tuple(np.ascontiguousarray(a, dtype=float) for a in (
            limits.lower, limits.upper, limits.velocity, limits.acceleration))

    def reset(self, positions: np.ndarray, velocities: np.ndarray | None = None) -> None:
        self.__init__(self.limits, positions, velocities)  # type: ignore[misc]

    def _bounded_velocity(self, desired: np.ndarray, dt: float, max_speed: np.ndarray | float | None = None,
                          ) -> np.ndarray:
        lim = self.limits
        q, v = self.positions, self.velocities
        acc_step = lim.acceleration * dt
        speed = lim.velocity if max_speed is None else np.minimum(lim.velocity, max_speed)
        upper_bound = np.minimum(speed, braking_speed(lim.upper - q, lim.acceleration, dt))
        lower_bound = -np.minimum(speed, braking_speed(q - lim.lower, lim.acceleration, dt))
        upper_bound = np.minimum(upper_bound, v + acc_step)
        lower_bound = np.maximum(lower_bound, v - acc_step)
        chosen = np.clip(desired, lower_bound, upper_bound)
        # empty window (state faster than a braking bound): brake as hard as the acceleration limit allows
        empty = lower_bound > upper_bound
        if np.any(empty):
            braking = np.where(v > 0, np.maximum(v - acc_step, -lim.velocity), np.minimum(v + acc_step, lim.velocity))
            chosen = np.where(empty, braking, chosen)
        return np.asarray(chosen)

    def _advance(self, velocity: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        lim = self.limits
        q_new = np.clip(self.positions + velocity * dt, lim.lower, lim.upper)
        v_new = (q_new - self.positions) / dt
        self.positions, self.velocities = q_new, v_new
        return q_new.copy(), v_new.copy()

    def step(self, target: np.ndarray, dt: float, max_speed: np.ndarray | float | None = None,
             ) -> tuple[np.ndarray, np.ndarray]:
        """Next sent (positions, velocities) ``dt`` seconds after the last one, tracking ``target``.

        ``max_speed`` (scalar or per joint, rad/s) tightens the velocity limit for this step only (the
        planner's speed governor); if the joint is faster than that, it slows at the acceleration limit.
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise LimitsError(f"step period must be a positive number of seconds, got {dt}")
        lim = self.limits
        target = np.asarray(target, dtype=float).reshape(-1)
        if target.shape != self.positions.shape:
            raise LimitsError(f"target: expected {self.positions.shape[0]} values, got {target.shape}")
        target = np.where(np.isfinite(target), target, self._last_target)
        # np.minimum/np.maximum: np.clip's floats without its Python wrapper (every streamed point)
        target = np.minimum(np.maximum(target, lim.lower), lim.upper)
        feed_forward = np.minimum(np.maximum((target - self._last_target) / dt, -lim.velocity), lim.velocity)
        self._last_target = target
        if _kernels is not None:
            speed = lim.velocity if max_speed is None else np.minimum(lim.velocity, max_speed)
            positions, velocities = self._track(target[None, :], feed_forward[None, :],
                                                np.broadcast_to(speed, target.shape)[None, :], dt)
            return positions[0], velocities[0]
        error = target - self.positions - feed_forward * dt
        correction = np.sign(error) * np.minimum(np.abs(error) / dt, braking_speed(np.abs(error), lim.acceleration, dt))
        return self._advance(self._bounded_velocity(feed_forward + correction, dt, max_speed), dt)

    def step_block(self, targets: np.ndarray, dt: float, max_speeds: Sequence[float | None] | None = None,
                   ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` for each row of ``targets`` (n, J) in turn, ``max_speeds[i]`` (a number or None) for
        row ``i``: returns (positions, velocities), each (n, J), the same floats as ``n`` calls of
        :meth:`step` (a test compares them). What does not depend on the filter's state (the targets'
        clamp and feed-forward, the speed caps) is computed once for the block; the recursion does the
        rest, with the three braking speeds of a step in one call. Rows with a non-finite target take the
        point-by-point path."""
        if not (dt > 0 and math.isfinite(dt)):
            raise LimitsError(f"step period must be a positive number of seconds, got {dt}")
        lim = self.limits
        rows = np.asarray(targets, dtype=float)
        n, joints = rows.shape[0], self.positions.shape[0]
        if rows.ndim != 2 or rows.shape[1] != joints:
            raise LimitsError(f"targets: expected (n, {joints}) values, got {rows.shape}")
        caps = [None] * n if max_speeds is None else list(max_speeds)
        if len(caps) != n:
            raise LimitsError(f"max_speeds: expected {n} values (one per target), got {len(caps)}")
        positions, velocities = np.empty((n, joints)), np.empty((n, joints))
        if n == 0:
            return positions, velocities
        if not np.all(np.isfinite(rows)):
            for i in range(n):
                positions[i], velocities[i] = self.step(rows[i], dt, caps[i])
            return positions, velocities
        clamped = np.minimum(np.maximum(rows, lim.lower), lim.upper)
        feed_forward = np.minimum(np.maximum(
            (clamped - np.concatenate([self._last_target[None, :], clamped[:-1]])) / dt, -lim.velocity), lim.velocity)
        planned_step = feed_forward * dt
        speeds = np.array([lim.velocity if cap is None else np.minimum(lim.velocity, cap) for cap in caps])
        if _kernels is not None:
            positions, velocities = self._track(clamped, feed_forward, speeds, dt)
            self._last_target = clamped[-1].copy()
            return positions, velocities
        acc_step = lim.acceleration * dt
        braking = _BrakingSpeeds(lim.acceleration, dt, 3)
        maximum, minimum = np.maximum, np.minimum
        q, v = self.positions, self.velocities
        for i in range(n):
            error = clamped[i] - q - planned_step[i]
            distances = braking.distances
            magnitude = np.abs(error, out=distances[0])
            np.subtract(lim.upper, q, out=distances[1])
            np.subtract(q, lim.lower, out=distances[2])
            bounds = braking.of_distances()
            desired = feed_forward[i] + np.sign(error) * minimum(magnitude / dt, bounds[0])
            upper_bound = minimum(minimum(speeds[i], bounds[1]), v + acc_step)
            lower_bound = maximum(-minimum(speeds[i], bounds[2]), v - acc_step)
            chosen = np.clip(desired, lower_bound, upper_bound)
            empty = lower_bound > upper_bound
            if empty.any():
                hard = np.where(v > 0, np.maximum(v - acc_step, -lim.velocity), np.minimum(v + acc_step, lim.velocity))
                chosen = np.where(empty, hard, chosen)
            q_new = np.clip(q + chosen * dt, lim.lower, lim.upper)
            v = (q_new - q) / dt
            q = q_new
            positions[i], velocities[i] = q, v
        self.positions, self.velocities = q, v
        self._last_target = clamped[-1].copy()
        return positions, velocities

    def _track(self, clamped: np.ndarray, feed_forward: np.ndarray, speeds: np.ndarray, dt: float,
               ) -> tuple[np.ndarray, np.ndarray]:
        """The step recursion in the compiled kernel: rows of clamped targets (n, J), their feed-forward
        velocities and velocity bounds; returns (positions, velocities) (n, J) and keeps the last state."""
        assert _kernels is not None
        q, v = self.positions.copy(), self.velocities.copy()
        positions, velocities = np.empty_like(clamped), np.empty_like(clamped)
        _kernels.track(np.ascontiguousarray(clamped), np.ascontiguousarray(feed_forward),
                       np.ascontiguousarray(speeds, dtype=float), *self._kernel_limits, float(dt), q, v, positions,
                       velocities)
        self.positions, self.velocities = q, v
        return positions, velocities

    def stop_step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Decelerate every joint toward zero velocity at (at most) its acceleration limit."""
        if not (dt > 0 and math.isfinite(dt)):
            raise LimitsError(f"step period must be a positive number of seconds, got {dt}")
        if _kernels is not None:
            q, v = self.positions.copy(), self.velocities.copy()
            _kernels.brake(*self._kernel_limits, float(dt), q, v)
            self.positions, self.velocities, self._last_target = q, v, q.copy()
            return q.copy(), v.copy()
        v = self.velocities
        acc_step = self.limits.acceleration * dt
        desired = np.sign(v) * np.maximum(np.abs(v) - acc_step, 0.0)
        q, v_new = self._advance(self._bounded_velocity(desired, dt), dt)
        self._last_target = q.copy()
        return q, v_new

    def hold_step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Stop ramp, then hold: same as :meth:`stop_step` (kept apart for readability at call sites)."""
        return self.stop_step(dt)

    @property
    def at_rest(self) -> bool:
        return bool(np.all(self.velocities == 0.0))


def check_trajectory(limits: JointLimitArrays, positions: np.ndarray, dt: float,
                     initial_velocity: np.ndarray | None = None, tolerance: float = 1e-9) -> list[str]:
    """Violations of the limits by a sampled trajectory (rows = points ``dt`` apart); empty list when none.

    ``positions[0]`` is the state before the first streamed point; velocities are backward differences.
    Used by tests and by the node on every chunk, so the no-violation path is a few whole-array checks.
    """
    q = np.asarray(positions, dtype=float)
    scale = 1.0 + tolerance
    v = np.diff(q, axis=0) / dt
    v0 = np.zeros(q.shape[1]) if initial_velocity is None else np.asarray(initial_velocity, dtype=float)
    a = np.diff(np.concatenate([v0[None, :], v]), axis=0) / dt
    bad_q = (q < limits.lower - tolerance) | (q > limits.upper + tolerance)
    bad_v = np.abs(v) > limits.velocity * scale + tolerance
    bad_a = np.abs(a) > limits.acceleration * scale + tolerance / dt
    if not (bad_q.any() or bad_v.any() or bad_a.any()):
        return []
    problems: list[str] = []
    for j, name in enumerate(limits.names):
        rows = np.flatnonzero(bad_q[:, j])
        if rows.size:
            r = rows[0]
            problems.append(f"{name}: position {q[r, j]:.6g} outside [{limits.lower[j]:.6g}, "
                            f"{limits.upper[j]:.6g}] at point {r}")
    for j, name in enumerate(limits.names):
        rows = np.flatnonzero(bad_v[:, j])
        if rows.size:
            r = rows[0]
            problems.append(f"{name}: velocity {v[r, j]:.6g} beyond {limits.velocity[j]:.6g} at point {r + 1}")
        rows = np.flatnonzero(bad_a[:, j])
        if rows.size:
            r = rows[0]
            problems.append(f"{name}: acceleration {a[r, j]:.6g} beyond {limits.acceleration[j]:.6g} at point {r + 1}")
    return problems
