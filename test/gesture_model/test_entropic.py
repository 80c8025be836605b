"""Entropic-prior MAP estimates (Levine 2009, sections 5.4 / 6.3; Brand 1999)."""

from __future__ import annotations

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM
from scipy.optimize import minimize

from gesture_model.models.entropic import (
    entropic_map,
    entropic_map_rows,
    entropy,
    stationarity_residual,
)
from gesture_model.models.hmm_backends import EntropicGaussianHMM, FastGaussianHMM, full_gaussian_log_density

EVIDENCE_CASES = [
    [50.0, 30.0, 15.0, 4.0, 1.0],
    [1000.0, 1.0, 1.0, 1.0],
    [2.0, 1.5, 1.0],
    [0.3, 0.2, 0.05],  # little total evidence: the maximum moves to the W_0 branch
    [0.01, 0.01],
    [1e5, 2e5, 0.1],
]


def log_posterior(theta: np.ndarray, evidence: np.ndarray, weight: float = 1.0) -> float:
    t = np.clip(theta, 1e-300, 1.0)
    return float((evidence * np.log(t)).sum() + weight * (t * np.log(t)).sum())


def brute_force_map(evidence: np.ndarray, weight: float = 1.0, starts: int = 25) -> float:
    """Best log posterior found by Nelder-Mead over softmax parameters from many starts."""
    rng = np.random.default_rng(0)
    best = -np.inf
    for _ in range(starts):
        def objective(a: np.ndarray) -> float:
            p = np.exp(a - a.max())
            return -log_posterior(p / p.sum(), evidence, weight)

        result = minimize(objective, rng.normal(size=evidence.size) * 3, method="Nelder-Mead",
                          options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000})
        best = max(best, -float(result.fun))
    return best


@pytest.mark.parametrize("evidence", EVIDENCE_CASES)
def test_map_is_a_distribution_with_entropy_at_most_ml(evidence: list[float]) -> None:
    omega = np.array(evidence)
    theta = entropic_map(omega)
    ml = omega / omega.sum()
    assert theta.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(theta >= 0)
    assert entropy(theta) <= entropy(ml) + 1e-12


@pytest.mark.parametrize("evidence", EVIDENCE_CASES)
def test_map_satisfies_stationarity(evidence: list[float]) -> None:
    """omega_i/theta_i + log theta_i + 1 = -lambda is the same for every supported entry."""
    omega = np.array(evidence)
    residual = stationarity_residual(omega, entropic_map(omega))
    assert np.ptp(residual) < 1e-6 * max(1.0, np.abs(residual).max())


@pytest.mark.parametrize("evidence", [[0.3, 0.2, 0.05], [2.0, 1.5, 1.0], [0.01, 0.01], [0.9, 0.1, 0.4, 0.05]])
def test_map_is_the_global_maximum(evidence: list[float]) -> None:
    """Including the small-evidence cases where a symmetric stationary point is a minimum."""
    omega = np.array(evidence)
    assert log_posterior(entropic_map(omega), omega) == pytest.approx(brute_force_map(omega), abs=1e-7)


def test_strictly_lower_entropy_and_weight_strengthens_it() -> None:
    omega = np.array([6.0, 3.0, 1.0])
    ml = entropy(omega / omega.sum())
    h1 = entropy(entropic_map(omega, 1.0))
    h3 = entropy(entropic_map(omega, 3.0))
    assert h3 < h1 < ml


def test_tiny_counts_are_driven_towards_zero() -> None:
    omega = np.array([0.3, 0.2, 0.05])
    theta = entropic_map(omega)
    ml = omega / omega.sum()
    assert theta[2] < 0.2 * ml[2]
    assert theta[1] < 0.5 * ml[1]
    assert theta[0] > 0.9


def test_zero_evidence_stays_zero_and_degenerate_rows() -> None:
    theta = entropic_map([5.0, 0.0, 2.0])
    assert theta[1] == 0.0
    assert entropic_map([0.0, 4.0, 0.0]).tolist() == [0.0, 1.0, 0.0]
    assert entropic_map([0.0, 0.0]).tolist() == [0.5, 0.5]


def test_large_counts_do_not_underflow() -> None:
    omega = np.array([3e6, 1e6, 5.0])
    theta = entropic_map(omega)
    assert np.all(np.isfinite(theta))
    np.testing.assert_allclose(theta[:2], [0.75, 0.25], atol=1e-5)


def test_rows_agree_with_scalar_solution() -> None:
    rng = np.random.default_rng(3)
    counts = rng.gamma(0.4, 5.0, size=(20, 12)) * (rng.random((20, 12)) < 0.6)
    counts[0] = 0.0
    counts[1, :] = 0.0
    counts[1, 4] = 2.0
    counts[2] = [0.02, 0.01] + [0.0] * 10
    counts[3] *= 1e5
    rows = entropic_map_rows(counts)
    expected = np.vstack([entropic_map(row) for row in counts])
    np.testing.assert_allclose(rows, expected, atol=1e-9)


@pytest.mark.parametrize("bad", [[-1.0, 2.0], [np.nan, 1.0], []])
def test_rejects_invalid_evidence(bad: list[float]) -> None:
    with pytest.raises(ValueError, match="evidence"):
        entropic_map(bad)


def test_entropic_hmm_learns_sparser_transitions() -> None:
    rng = np.random.default_rng(0)
    states = np.repeat(rng.integers(0, 3, size=60), 5)
    data = np.array([[-3.0], [0.0], [3.0]])[states] + 0.6 * rng.normal(size=(states.size, 1))
    plain = GaussianHMM(n_components=6, n_iter=30, random_state=1, implementation="scaling").fit(data)
    entropic = EntropicGaussianHMM(n_components=6, n_iter=30, random_state=1, implementation="scaling").fit(data)
    row_entropy = lambda a: np.mean([entropy(r) for r in a])  # noqa: E731
    assert row_entropy(entropic.transmat_) < row_entropy(plain.transmat_)
    np.testing.assert_allclose(entropic.transmat_.sum(axis=1), 1.0)


def test_batched_full_density_matches_hmmlearn() -> None:
    rng = np.random.default_rng(5)
    data = rng.normal(size=(40, 4))
    reference = GaussianHMM(n_components=3, covariance_type="full", random_state=0, n_iter=3).fit(data)
    factors = rng.normal(size=(3, 4, 4))
    reference.covars_ = factors @ factors.transpose(0, 2, 1) + np.eye(4)
    ours = full_gaussian_log_density(data, reference.means_, reference.covars_)
    np.testing.assert_allclose(ours, reference._compute_log_likelihood(data), rtol=1e-10, atol=1e-10)
    fast = FastGaussianHMM(n_components=3, covariance_type="full", random_state=0, n_iter=3).fit(data)
    slow = GaussianHMM(n_components=3, covariance_type="full", random_state=0, n_iter=3).fit(data)
    np.testing.assert_allclose(fast.transmat_, slow.transmat_, atol=1e-8)
