"""Quantile summaries of the five motion parameters (report section 3.3), stored with models and libraries.

A gesture model predicts y = (T, V, D, A, C) per time step; the planner's library offers segments with the
same five parameters. Both must be on one scale for the planner's parameter cost (section 7.2) to mean
anything, so each stores a summary of its distribution as plain JSON::

    {"levels": [0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95],
     "temporal_extent_s": [...], "log_velocity": [...], ...}      # one quantile per level

(:func:`parameter_quantiles`; names in :attr:`MotionParameters.ARRAY_ORDER`). A library stores it per
segment and weighted by segment duration (the per-time-step view a model's training data has); a model
file stores its training targets' and its online predictions' (``gesture_model.train_cli``).
:class:`ParameterDistribution` reads such a summary back and checks it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gesture_motion.motion_parameters import MotionParameters

PARAMETER_NAMES: tuple[str, ...] = MotionParameters.ARRAY_ORDER
QUANTILE_LEVELS: tuple[float, ...] = (0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95)


def weighted_quantiles(values: np.ndarray, levels: Sequence[float], weights: np.ndarray | None = None) -> np.ndarray:
    """(L, K) quantiles of (N, K) ``values`` at ``levels``, each row weighted by ``weights`` (N,) if given.

    Without weights this is numpy's default (linear) quantile; with weights the empirical distribution puts
    each value's weight at its position and interpolates linearly between the weight midpoints.
    """
    data = np.asarray(values, dtype=float)
    if weights is None:
        return np.asarray(np.quantile(data, list(levels), axis=0))
    w = np.asarray(weights, dtype=float)
    if w.shape != data.shape[:1] or np.any(w < 0) or not w.sum() > 0:
        raise ValueError(f"weights: expected {data.shape[0]} non-negative values with a positive sum, got {w.shape}")
    out = np.empty((len(levels), data.shape[1]))
    for k in range(data.shape[1]):
        order = np.argsort(data[:, k], kind="stable")
        cumulative = np.cumsum(w[order])
        positions = (cumulative - 0.5 * w[order]) / cumulative[-1]
        out[:, k] = np.interp(levels, positions, data[order, k])
    return out


def parameter_quantiles(parameters: np.ndarray, weights: np.ndarray | None = None,
                        levels: Sequence[float] = QUANTILE_LEVELS) -> dict[str, Any]:
    """``{"levels": [...], name: [quantile per level]}`` of (N, 5) parameters in T, V, D, A, C order."""
    values = np.asarray(parameters, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(PARAMETER_NAMES) or len(values) == 0:
        raise ValueError(f"parameter_quantiles: expected (N >= 1, {len(PARAMETER_NAMES)}) parameters, "
                         f"got {values.shape}")
    if not np.all(np.isfinite(values)):
        raise ValueError("parameter_quantiles: parameters contain nan or inf")
    table = weighted_quantiles(values, levels, weights)
    return {"levels": [float(q) for q in levels],
            **{name: [round(float(v), 6) for v in table[:, k]] for k, name in enumerate(PARAMETER_NAMES)}}


@dataclass(frozen=True)
class ParameterDistribution:
    """A quantile summary: ``levels`` (L,) increasing in (0, 1) and ``quantiles`` (L, 5), non-decreasing."""

    levels: np.ndarray
    quantiles: np.ndarray

    @classmethod
    def from_dict(cls, summary: Any, where: str = "parameter quantiles") -> ParameterDistribution:
        """Read :func:`parameter_quantiles`' JSON; ValueError naming ``where`` and the field on bad input."""
        if not isinstance(summary, Mapping):
            raise ValueError(f"{where}: expected a mapping with 'levels' and {list(PARAMETER_NAMES)}, "
                             f"got {type(summary).__name__}")
        missing = [key for key in ("levels", *PARAMETER_NAMES) if key not in summary]
        if missing:
            raise ValueError(f"{where}: missing {missing}")
        try:
            levels = np.array(summary["levels"], dtype=float)
            table = np.array([summary[name] for name in PARAMETER_NAMES], dtype=float).T
        except (TypeError, ValueError):
            raise ValueError(f"{where}: levels and quantiles must be lists of numbers") from None
        if levels.ndim != 1 or len(levels) < 2 or np.any(np.diff(levels) <= 0) or levels[0] <= 0 or levels[-1] >= 1:
            raise ValueError(f"{where}.levels: expected at least 2 increasing values in (0, 1), got {levels.tolist()}")
        if table.shape != (len(levels), len(PARAMETER_NAMES)) or not np.all(np.isfinite(table)):
            raise ValueError(f"{where}: expected {len(levels)} finite quantiles per parameter, got {table.shape}")
        bad = [PARAMETER_NAMES[k] for k in range(table.shape[1]) if np.any(np.diff(table[:, k]) < -1e-9)]
        if bad:
            raise ValueError(f"{where}: quantiles of {bad} decrease")
        return cls(levels, table)

    def at(self, level: float) -> np.ndarray:
        """(5,) quantiles at ``level`` (interpolated between stored levels, clamped to the outermost)."""
        return np.array([np.interp(level, self.levels, self.quantiles[:, k]) for k in range(self.quantiles.shape[1])])
