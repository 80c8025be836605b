"""Entropic-prior MAP estimation of multinomials (Levine 2009, sections 5.4 and 6.3; Brand 1999).

Brand's entropic prior on a multinomial ``theta`` is ``P(theta) ∝ exp(-z H(theta))`` with
``H(theta) = -sum_i theta_i log theta_i``. Given expected counts (evidence) ``omega`` the MAP
estimate maximises

    sum_i omega_i log theta_i + z sum_i theta_i log theta_i   subject to sum_i theta_i = 1.

Setting the derivative of the Lagrangian to zero gives the stationarity condition

    omega_i / theta_i + z log theta_i + z + lambda = 0      for every i with omega_i > 0,

whose solution is ``theta_i = -(omega_i / z) / W(-(omega_i / z) exp(1 + lambda / z))`` with
``W`` the Lambert W function (branch -1). Brand solves for ``lambda`` and ``theta`` by a
fixed-point iteration; :func:`entropic_map` does the same and falls back to a bracketed
root search on ``lambda`` when the iteration does not settle (small total evidence, where
the largest entry moves to the W_0 branch). :func:`entropic_map_rows`, used in every EM
M-step, solves all rows at once by Newton's method on lambda (same solution, tested equal).

The prior favours low-entropy (sparse) estimates: entries with little evidence are driven
towards zero, which is how entropic training "trims" transitions between hidden states.

:class:`EntropicTransitionsMixin` makes an hmmlearn HMM re-estimate each transition row with
:func:`entropic_map_rows` in its M-step (the HMM classes are in
:mod:`gesture_model.models.hmm_backends`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import lambertw

# W is real for arguments >= -1/e; scipy returns NaN at the rounded -1/e itself, so stay just inside
_LOG_INV_E = -1.0 - 1e-12


def entropy(theta: ArrayLike) -> float:
    """Shannon entropy ``H(theta) = -sum theta log theta`` in nats (0 log 0 = 0)."""
    p = np.asarray(theta, dtype=float)
    nz = p[p > 0]
    return float(-(nz * np.log(nz)).sum())


def stationarity_residual(evidence: ArrayLike, theta: ArrayLike, weight: float = 1.0) -> NDArray[np.float64]:
    """``omega_i/theta_i + z log theta_i + z`` on the support; constant (= -lambda) at the MAP."""
    w = np.asarray(evidence, dtype=float)
    p = np.asarray(theta, dtype=float)
    s = w > 0
    return np.asarray(w[s] / p[s] + weight * np.log(p[s]) + weight, dtype=float)


def _minus_w_branch_m1(log_minus_arg: NDArray[np.float64]) -> NDArray[np.float64]:
    """``u = -W_-1(-exp(s))`` for ``s <= -1``, computed in log space so huge counts cannot underflow.

    ``u >= 1`` solves ``u - log u + s = 0``; for very negative ``s`` scipy's argument
    ``-exp(s)`` would round to 0, so Newton's method on the log form is used instead.
    """
    s = np.minimum(log_minus_arg, _LOG_INV_E)
    out = np.empty_like(s)
    near = s > -50.0
    out[near] = -lambertw(-np.exp(s[near]), k=-1).real
    far = ~near
    if np.any(far):
        u = -s[far] + np.log(-s[far])  # asymptotic start, error O(log(-s)/s)
        for _ in range(8):
            u = u - (u - np.log(u) + s[far]) / (1.0 - 1.0 / u)
        out[far] = u
    return out


def _theta_of_lambda(w: NDArray[np.float64], lam: float, w0_index: int | None) -> NDArray[np.float64]:
    """theta_i(lambda) for scaled evidence ``w = omega/z`` and scaled multiplier ``lam = lambda/z``."""
    log_minus_arg = np.log(w) + 1.0 + lam  # log of -(omega/z) exp(1 + lambda/z)
    theta = w / _minus_w_branch_m1(log_minus_arg)
    if w0_index is not None:
        # W_0 branch for the largest entry: theta grows beyond w/z as lambda decreases
        arg = -np.exp(min(float(log_minus_arg[w0_index]), _LOG_INV_E))
        theta[w0_index] = -w[w0_index] / float(lambertw(arg, k=0).real)
    return np.asarray(theta, dtype=float)


def _root_solve(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Solve sum_i theta_i(lambda) = 1 for lambda by bracketing (exact MAP, any evidence size)."""
    lam_max = -2.0 - float(np.log(w.max()))  # the largest argument reaches -1/e here
    top = int(np.argmax(w))

    def excess(lam: float, w0: int | None) -> float:
        return float(_theta_of_lambda(w, lam, w0).sum() - 1.0)

    w0: int | None = None if excess(lam_max, None) >= 0.0 else top
    # theta -> 0 (W_-1 branch everywhere) or theta_top -> infinity (W_0) as lambda -> -infinity
    lam_lo = lam_max - 1.0
    for _ in range(200):
        value = excess(lam_lo, w0)
        if (w0 is None and value < 0.0) or (w0 is not None and value > 0.0):
            break
        lam_lo = lam_max - 2.0 * (lam_max - lam_lo)
    lo_value, hi_value = excess(lam_lo, w0), excess(lam_max, w0)
    if np.sign(lo_value) == np.sign(hi_value):
        # evidence concentrated on one entry: the root sits at the branch point itself, where
        # W has a square-root singularity; the nearer end is the solution to rounding
        lam = lam_lo if abs(lo_value) < abs(hi_value) else lam_max
    else:
        lam = brentq(excess, lam_lo, lam_max, args=(w0,), xtol=1e-14, rtol=1e-14, maxiter=500)
    theta = _theta_of_lambda(w, lam, w0)
    return np.asarray(theta / theta.sum(), dtype=float)


def entropic_map(
    evidence: ArrayLike, weight: float = 1.0, *, tol: float = 1e-12, max_iter: int = 200
) -> NDArray[np.float64]:
    """MAP multinomial under the entropic prior ``exp(-weight * H(theta))`` (Brand 1999, eq. for theta*).

    ``evidence`` are non-negative expected counts ``omega`` (1-D). Entries with zero evidence
    get probability 0 (as in maximum likelihood). With no evidence at all the estimate is
    undefined and the uniform distribution is returned. ``weight`` is Brand's ``z`` (1 = the
    prior of Levine's section 5.4).
    """
    omega = np.asarray(evidence, dtype=float)
    if omega.ndim != 1 or omega.size == 0:
        raise ValueError(f"entropic_map: evidence must be a non-empty 1-D array, got shape {omega.shape}")
    if not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise ValueError("entropic_map: evidence must be finite and non-negative")
    if not weight > 0:
        raise ValueError(f"entropic_map: weight z must be > 0, got {weight}")
    theta = np.zeros_like(omega)
    support = omega > 0
    n_support = int(support.sum())
    if n_support == 0:
        return np.full_like(omega, 1.0 / omega.size)
    if n_support == 1:
        theta[support] = 1.0
        return theta
    w = omega[support] / weight
    estimate = w / w.sum()  # start from maximum likelihood
    lam_max = -2.0 - float(np.log(w.max()))
    converged = False
    for _ in range(max_iter):
        # Brand's fixed point: lambda from the current theta, then theta from lambda via W_-1
        lam = min(-float(np.mean(w / estimate + np.log(estimate) + 1.0)), lam_max)
        update = _theta_of_lambda(w, lam, None)
        update /= update.sum()
        if not np.all(np.isfinite(update)) or np.any(update <= 0):
            break
        step = float(np.max(np.abs(update - estimate)))
        estimate = update
        if step < tol:
            residual = w / estimate + np.log(estimate)
            stationary = float(residual.max() - residual.min()) < 1e-6 * max(1.0, float(np.abs(residual).max()))
            # a maximum has every entry on the W_-1 branch (theta_i <= omega_i/z, where the
            # log posterior is concave in theta_i); other stationary points are saddles or minima
            converged = stationary and bool(np.all(estimate <= w * (1.0 + 1e-9)))
            break
    if not converged:
        estimate = _root_solve(w)
    theta[support] = estimate
    return theta


def entropic_map_rows(
    evidence: ArrayLike, weight: float = 1.0, *, tol: float = 1e-13, max_iter: int = 60
) -> NDArray[np.float64]:
    """:func:`entropic_map` of every row of a 2-D count matrix (e.g. expected transition counts).

    Vectorised for the EM M-step: all rows solve ``sum_i theta_i(lambda) = 1`` at once by
    Newton's method on lambda, safeguarded by bisection (``d theta_i / d lambda =
    theta_i / (u_i - 1)`` with ``u_i = -W_-1``). Rows whose maximum is not on the W_-1 branch
    (little total evidence) and degenerate rows go through :func:`entropic_map`.
    """
    counts = np.asarray(evidence, dtype=float)
    if counts.ndim != 2:
        raise ValueError(f"entropic_map_rows: expected a 2-D array, got shape {counts.shape}")
    if not np.all(np.isfinite(counts)) or np.any(counts < 0):
        raise ValueError("entropic_map_rows: evidence must be finite and non-negative")
    if not weight > 0:
        raise ValueError(f"entropic_map_rows: weight z must be > 0, got {weight}")
    result = np.zeros_like(counts)
    support = counts > 0
    rows = np.flatnonzero(support.sum(axis=1) >= 2)
    w = counts[rows] / weight
    mask = w > 0
    log_w = np.log(np.where(mask, w, 1.0))

    def theta_and_slope(lam: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        u = np.ones_like(w)
        u[mask] = _minus_w_branch_m1((log_w + 1.0 + lam[:, None])[mask])
        theta = np.where(mask, w / u, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(mask, theta / (u - 1.0), 0.0)
        return theta, slope

    hi = -2.0 - np.log(w.max(axis=1))  # every argument >= -1/e up to here
    theta_hi, _ = theta_and_slope(hi)
    newton = theta_hi.sum(axis=1) >= 1.0  # else the maximum is on the W_0 branch
    lo = hi - 1.0
    for _ in range(80):  # widen downwards until sum(theta) < 1
        short = theta_and_slope(lo)[0].sum(axis=1) >= 1.0
        if not np.any(short & newton):
            break
        lo = np.where(short, hi - 2.0 * (hi - lo), lo)
    lam = 0.5 * (lo + hi)
    for _ in range(max_iter):
        theta, slope = theta_and_slope(lam)
        excess = theta.sum(axis=1) - 1.0
        if np.all(np.abs(excess[newton]) < tol):
            break
        lo = np.where(excess < 0, lam, lo)
        hi = np.where(excess >= 0, lam, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = lam - excess / slope.sum(axis=1)
        inside = np.isfinite(step) & (step > lo) & (step < hi)
        lam = np.where(inside, step, 0.5 * (lo + hi))
    theta, _ = theta_and_slope(lam)
    result[rows[newton]] = theta[newton] / theta[newton].sum(axis=1, keepdims=True)
    for r in [*rows[~newton], *np.flatnonzero(support.sum(axis=1) < 2)]:
        result[r] = entropic_map(counts[r], weight)
    return result


class EntropicTransitionsMixin:
    """Replaces the hmmlearn transition-matrix M-step by the entropic MAP of each row.

    ``entropic_weight`` (Brand's z) is read from the instance; it defaults to 1.
    """

    params: str
    transmat_: NDArray[np.float64]
    entropic_weight: float = 1.0

    def _do_mstep(self, stats: dict[str, Any]) -> None:
        super()._do_mstep(stats)  # type: ignore[misc]
        if "t" in self.params:
            trans = np.where(self.transmat_ == 0, 0.0, stats["trans"])  # keep forbidden transitions
            rows = entropic_map_rows(trans, self.entropic_weight)
            unvisited = trans.sum(axis=1) <= 0
            rows[unvisited] = self.transmat_[unvisited]  # no evidence: keep the previous row
            self.transmat_ = rows
