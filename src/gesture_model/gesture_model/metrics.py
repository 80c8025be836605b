"""Time-series metrics of Levine (2009), section 6.1: Err, CrossCorr and DTW-aligned versions.

All metrics are computed per motion parameter (columns T, V, D, A, C separately), as in
Tables 6.1-6.3. For one parameter with ground truth g and synthesis s:

* ``Err_t = (g_t - s_t)^2 / (g_t + s_t)^2`` — the report's normalised squared error restricted
  to one parameter; the score is its mean over the steps. A step with ``g_t + s_t = 0`` and
  ``g_t = s_t`` (both 0) scores 0; with ``g_t = -s_t != 0`` the ratio is unbounded, so the
  denominator is floored at ``eps`` (a property of the report's formula, not a bug: it is
  scale dependent and large where the parameter crosses zero).
* ``CrossCorr = 1/T sum_t (g_t - mu_g)(s_t - mu_s) / (sigma_g sigma_s)`` — the mean of the
  per-step normalised products, i.e. Pearson's correlation with population deviations. A
  constant series (sigma = 0, e.g. the constant-mean control) has no co-variation: 0.
* DTW: the table ``D(i, j) = C(i, j) + min(D(i-1, j-1), D(i-1, j), D(i, j-1))`` with cost
  ``C(i, j) = Err(g_i, s_j)``, boundary ``D(0, 0) = C(0, 0)``, ``D(0, j) = C(0, j) + D(0, j-1)``,
  ``D(i, 0) = C(i, 0) + D(i-1, 0)``, and ``D(i, j) = inf`` for ``|i - j| > band`` (band 3 steps
  = 1 s). Backtracking from ``D(T-1, T-1)`` gives the alignment; the synthesised series is
  warped onto the ground-truth time axis (each ground-truth step takes the mean of the
  synthesised steps aligned to it) and both metrics are recomputed.

Several utterances: DTW runs within each utterance, then the metrics are taken over all steps
of the concatenated test signal (the report's 1/T sum over its 7-minute test set).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
DEFAULT_BAND = 3
DEFAULT_EPS = 1e-12


def _pair(ground_truth: ArrayLike, synthesized: ArrayLike) -> tuple[FloatArray, FloatArray]:
    g = np.asarray(ground_truth, dtype=float)
    s = np.asarray(synthesized, dtype=float)
    if g.ndim == 1:
        g = g[:, None]
    if s.ndim == 1:
        s = s[:, None]
    if g.shape != s.shape or g.ndim != 2 or g.shape[0] == 0:
        raise ValueError(
            f"ground truth and synthesis must be equal, non-empty (T, P) arrays; got {g.shape} and {s.shape}"
        )
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(s))):
        raise ValueError("ground truth and synthesis must be finite (no NaN or inf)")
    return g, s


def squared_error(ground_truth: ArrayLike, synthesized: ArrayLike, eps: float = DEFAULT_EPS) -> FloatArray:
    """Per-step, per-parameter Err (T, P) of section 6.1."""
    g, s = _pair(ground_truth, synthesized)
    return _err(g, s, eps)


def _err(g: FloatArray, s: FloatArray, eps: float) -> FloatArray:
    return np.asarray((g - s) ** 2 / np.maximum((g + s) ** 2, eps), dtype=float)


def mean_squared_error(ground_truth: ArrayLike, synthesized: ArrayLike, eps: float = DEFAULT_EPS) -> FloatArray:
    """Mean Err over the steps, per parameter (P,)."""
    return np.asarray(squared_error(ground_truth, synthesized, eps).mean(axis=0))


def cross_correlation(ground_truth: ArrayLike, synthesized: ArrayLike) -> FloatArray:
    """CrossCorr per parameter (P,): mean of per-step normalised products (Pearson's r)."""
    g, s = _pair(ground_truth, synthesized)
    g_dev = g - g.mean(axis=0)
    s_dev = s - s.mean(axis=0)
    scale = g.std(axis=0) * s.std(axis=0)
    products = (g_dev * s_dev).mean(axis=0)
    return np.where(scale > 0, products / np.where(scale > 0, scale, 1.0), 0.0)


def dtw_path(
    ground_truth: ArrayLike, synthesized: ArrayLike, band: int = DEFAULT_BAND, eps: float = DEFAULT_EPS
) -> NDArray[np.int64]:
    """Banded DTW alignment (L, 2) of index pairs (i, j) for one parameter's series (T,)."""
    g = np.asarray(ground_truth, dtype=float).reshape(-1)
    s = np.asarray(synthesized, dtype=float).reshape(-1)
    if g.shape != s.shape or g.size == 0:
        raise ValueError(f"dtw_path: series must be equal-length and non-empty, got {g.shape} and {s.shape}")
    if band < 0:
        raise ValueError(f"dtw_path: band must be >= 0, got {band}")
    n = g.size
    width = 2 * band + 1
    # banded storage: column b of row i holds j = i - band + b
    offsets = np.arange(-band, band + 1)
    cols = np.arange(n)[:, None] + offsets[None, :]
    valid = (cols >= 0) & (cols < n)
    cost = np.full((n, width), np.inf)
    rows_idx = np.nonzero(valid)
    cost[rows_idx] = _err(g[rows_idx[0]], s[cols[rows_idx]], eps)
    table = np.full((n, width), np.inf)
    for i in range(n):
        for b in range(width):
            if not valid[i, b]:
                continue
            j = i - band + b
            c = cost[i, b]
            if i == 0 and j == 0:
                table[i, b] = c
            elif i == 0:
                table[i, b] = c + table[i, b - 1]  # D(0, j) = C(0, j) + D(0, j-1)
            elif j == 0:
                table[i, b] = c + table[i - 1, b + 1]  # D(i, 0) = C(i, 0) + D(i-1, 0)
            else:
                diagonal = table[i - 1, b]  # (i-1, j-1)
                up = table[i - 1, b + 1] if b + 1 < width else np.inf  # (i-1, j)
                left = table[i, b - 1] if b > 0 else np.inf  # (i, j-1)
                table[i, b] = c + min(diagonal, up, left)
    # backtrack from (T-1, T-1) along the lowest-cost predecessors
    i, j = n - 1, n - 1
    path = [(i, j)]
    while i > 0 or j > 0:
        b = j - i + band
        candidates = []
        if i > 0 and j > 0:
            candidates.append((table[i - 1, b], i - 1, j - 1))
        if i > 0 and b + 1 < width:
            candidates.append((table[i - 1, b + 1], i - 1, j))
        if j > 0 and b > 0:
            candidates.append((table[i, b - 1], i, j - 1))
        _, i, j = min(candidates, key=lambda item: item[0])
        path.append((i, j))
    return np.array(path[::-1], dtype=np.int64)


def warp_to_reference(synthesized: ArrayLike, path: NDArray[np.int64], n_steps: int) -> FloatArray:
    """Synthesised series on the ground-truth time axis: mean of the values aligned to each i."""
    s = np.asarray(synthesized, dtype=float).reshape(-1)
    sums = np.zeros(n_steps)
    counts = np.zeros(n_steps)
    np.add.at(sums, path[:, 0], s[path[:, 1]])
    np.add.at(counts, path[:, 0], 1.0)
    return sums / counts


def dtw_warp(
    ground_truth: ArrayLike, synthesized: ArrayLike, band: int = DEFAULT_BAND, eps: float = DEFAULT_EPS
) -> FloatArray:
    """Synthesis (T, P) warped per parameter onto the ground truth with banded DTW."""
    g, s = _pair(ground_truth, synthesized)
    warped = np.empty_like(s)
    for p in range(g.shape[1]):
        path = dtw_path(g[:, p], s[:, p], band, eps)
        warped[:, p] = warp_to_reference(s[:, p], path, g.shape[0])
    return warped


@dataclass(frozen=True)
class SeriesScores:
    """The four per-parameter scores of Tables 6.1-6.3 (each (P,))."""

    cross_corr: FloatArray
    cross_corr_dtw: FloatArray
    err: FloatArray
    err_dtw: FloatArray


def evaluate_sequences(
    ground_truth: Sequence[ArrayLike],
    synthesized: Sequence[ArrayLike],
    band: int = DEFAULT_BAND,
    eps: float = DEFAULT_EPS,
) -> SeriesScores:
    """Scores over several utterances: DTW within each, metrics over all steps together."""
    if len(ground_truth) != len(synthesized) or len(ground_truth) == 0:
        raise ValueError(
            f"need the same, non-zero number of ground-truth and synthesised sequences; "
            f"got {len(ground_truth)} and {len(synthesized)}"
        )
    pairs = [_pair(g, s) for g, s in zip(ground_truth, synthesized, strict=True)]
    g_all = np.concatenate([g for g, _ in pairs])
    s_all = np.concatenate([s for _, s in pairs])
    warped_all = np.concatenate([dtw_warp(g, s, band, eps) for g, s in pairs])
    return SeriesScores(
        cross_corr=cross_correlation(g_all, s_all),
        cross_corr_dtw=cross_correlation(g_all, warped_all),
        err=mean_squared_error(g_all, s_all, eps),
        err_dtw=mean_squared_error(g_all, warped_all, eps),
    )


def evaluate_series(
    ground_truth: ArrayLike, synthesized: ArrayLike, band: int = DEFAULT_BAND, eps: float = DEFAULT_EPS
) -> SeriesScores:
    """Scores of one utterance (T, P)."""
    return evaluate_sequences([ground_truth], [synthesized], band, eps)
