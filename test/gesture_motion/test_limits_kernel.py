"""The compiled limits-filter recursion (gesture_motion/_kernels.c) gives the numpy path's floats bit for bit,
and the limits hold on what it streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesture_motion import limits as limits_module
from gesture_motion.limits import JointLimitArrays, LimitsFilter, check_trajectory


def _run(limits: JointLimitArrays, seed: int) -> list[np.ndarray]:
    """step_block, step and stop_step on saturating targets, per-step speed caps, non-finite targets."""
    rng = np.random.default_rng(seed)
    joints = len(limits.names)
    filt = LimitsFilter(limits, rng.uniform(-1, 1, joints), rng.uniform(-3, 3, joints))  # faster than some caps
    out: list[np.ndarray] = []
    dt = 0.01
    for _ in range(8):
        n = int(rng.integers(1, 60))
        targets = np.cumsum(rng.normal(0, 0.08, (n, joints)), axis=0) + rng.uniform(-3, 3, joints)
        caps = [None if rng.random() < 0.3 else float(rng.uniform(0.05, 3)) for _ in range(n)]
        out.extend(filt.step_block(targets, dt, caps))  # positions, velocities (n, J)
        target = targets[-1].copy()
        target[0] = math.nan  # "hold the last target"
        out.extend(np.atleast_2d(a) for a in filt.step(target, dt, caps[-1]))
        for _ in range(int(rng.integers(0, 30))):
            out.extend(np.atleast_2d(a) for a in filt.stop_step(dt))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_compiled_filter_gives_the_numpy_floats_bit_for_bit(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    if limits_module._kernels is None:
        pytest.skip("gesture_motion._kernels is not built (no C compiler at install time): only numpy exists")
    rng = np.random.default_rng(100 + seed)
    joints = 7
    table = np.stack([-rng.uniform(0.3, 2, joints), rng.uniform(0.3, 2, joints), rng.uniform(0.5, 4, joints),
                      rng.uniform(2, 30, joints)], axis=1)  # columns: the limits are strided views, as in the sim
    limits = JointLimitArrays(tuple(f"j{k}" for k in range(joints)), *table.T)
    assert not limits.lower.flags.c_contiguous
    compiled = _run(limits, seed)
    with monkeypatch.context() as patch:
        patch.setattr(limits_module, "_kernels", None)
        reference = _run(limits, seed)
    assert len(compiled) == len(reference) > 100
    for got, expected in zip(compiled, reference, strict=True):
        assert np.array_equal(got, expected)
    positions = np.vstack(compiled[0::2])
    assert np.ptp(positions, axis=0).min() > 0.1  # the joints moved


def test_compiled_filter_keeps_every_limit() -> None:
    rng = np.random.default_rng(7)
    joints = 5
    limits = JointLimitArrays(tuple(f"j{k}" for k in range(joints)), -rng.uniform(0.3, 1, joints),
                              rng.uniform(0.3, 1, joints), rng.uniform(0.5, 2, joints), rng.uniform(2, 10, joints))
    filt = LimitsFilter(limits, np.zeros(joints))
    targets = rng.choice([-5.0, 5.0], size=(400, joints)) * np.repeat(rng.random((8, joints)) > 0.5, 50, axis=0)
    positions, _ = filt.step_block(targets, 0.01, [None] * 400)
    stops = [filt.stop_step(0.01)[0] for _ in range(100)]
    assert check_trajectory(limits, np.vstack([np.zeros(joints), positions, stops]), 0.01) == []
    assert np.all(filt.velocities == 0.0)  # the stop ramp came to rest
    assert np.abs(positions).max(axis=0).min() > 0.25  # the limits were reached, not just approached from afar
