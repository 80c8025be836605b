"""The hmmlearn HMMs the chapter-5 models train with, and their entropic variants.

* :class:`FastGaussianHMM`: hmmlearn's ``GaussianHMM`` with a batched full-covariance
  log-density (one batched Cholesky per call instead of one scipy triangular solve per state;
  the same values, about 10x faster for 48 states), so the jointly-trained HMM meets the
  training budget.
* :class:`EntropicGaussianHMM`, :class:`EntropicCategoricalHMM`: the M-step of the transition
  rows under Brand's entropic prior (:mod:`gesture_model.models.entropic`, section 6.3).
* :func:`make_gaussian_hmm`, :func:`make_categorical_hmm`: the configured instances.
* :func:`quiet_convergence_warnings`: drops hmmlearn's likelihood-dip warning during MAP EM.
* :func:`fit_in_log_space_if_needed`: EM with hmmlearn's fast scaled forward-backward, redone in log space
  (``implementation='log'``) when the scaled pass underflows (a step far from every state's Gaussian).
* :func:`em_progress`: a callback told each EM iteration and its log-likelihood (progress bars).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from hmmlearn.base import ConvergenceMonitor
from hmmlearn.hmm import CategoricalHMM, GaussianHMM
from numpy.typing import NDArray

from gesture_model.models.entropic import EntropicTransitionsMixin

_LOG_2PI = float(np.log(2.0 * np.pi))


class _DropNonConvergence(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Model is not converging")


@contextmanager
def quiet_convergence_warnings() -> Iterator[None]:
    """Silence hmmlearn's "Model is not converging" while our EM runs.

    hmmlearn monitors the data likelihood, but with the covariance prior and the entropic prior
    EM maximises the posterior, whose likelihood part may dip; the warning would be noise.
    """
    log = logging.getLogger("hmmlearn.base")
    flt = _DropNonConvergence()
    log.addFilter(flt)
    try:
        yield
    finally:
        log.removeFilter(flt)


#: callbacks (iteration, log-likelihood) of :func:`em_progress`, innermost last
_EM_CALLBACKS: list[Callable[[int, float], None]] = []


@contextmanager
def em_progress(callback: Callable[[int, float], None]) -> Iterator[None]:
    """Within the block, every EM iteration of :func:`fit_in_log_space_if_needed` calls ``callback(iteration,
    log_likelihood)`` (hmmlearn's monitor value: the data log-likelihood, or the log posterior under a prior)."""
    _EM_CALLBACKS.append(callback)
    try:
        yield
    finally:
        _EM_CALLBACKS.remove(callback)


class _ReportingMonitor(ConvergenceMonitor):
    def report(self, log_prob: float) -> None:
        super().report(log_prob)
        for callback in _EM_CALLBACKS:
            callback(int(self.iter), float(log_prob))


def _is_underflow(error: ValueError) -> bool:
    return "underflow" in str(error)


def fit_in_log_space_if_needed(hmm: Any, observations: NDArray[Any], lengths: Sequence[int]) -> str:
    """``hmm.fit`` with the scaled forward-backward; refitted from the start in log space when that underflows.

    Scaling is several times faster and gives the same result wherever it works; it fails when one step is
    so unlikely under every state that the scaled forward variables reach zero (an outlier step, e.g. a
    parameter floored to a sentinel value). Returns the implementation that succeeded.
    """
    hmm.monitor_ = _ReportingMonitor(hmm.monitor_.tol, hmm.monitor_.n_iter, hmm.monitor_.verbose)
    try:
        with quiet_convergence_warnings():
            hmm.fit(observations, lengths)
        return str(hmm.implementation)
    except ValueError as error:
        if not _is_underflow(error) or hmm.implementation == "log":
            raise
    hmm.implementation = "log"
    with quiet_convergence_warnings():
        hmm.fit(observations, lengths)  # init_params makes this a fresh start from the same random_state
    return "log"


def full_gaussian_log_density(
    X: NDArray[np.float64], means: NDArray[np.float64], covars: NDArray[np.float64]
) -> NDArray[np.float64]:
    """log N(x_t | mu_i, Sigma_i) for X (T, d), means (N, d), covars (N, d, d) -> (T, N)."""
    chol = np.linalg.cholesky(covars)
    chol_inv = np.linalg.inv(chol)  # (N, d, d), lower triangular
    whitened = np.matmul(X[None, :, :], chol_inv.transpose(0, 2, 1))  # (N, T, d)
    whitened -= np.einsum("nij,nj->ni", chol_inv, means)[:, None, :]
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    mahalanobis = np.einsum("ntd,ntd->nt", whitened, whitened)
    return np.asarray((-0.5 * (X.shape[1] * _LOG_2PI + log_det[:, None] + mahalanobis)).T)


class FastGaussianHMM(GaussianHMM):
    """``GaussianHMM`` with a batched log-density for ``covariance_type="full"``."""

    def _compute_log_likelihood(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.covariance_type == "full":
            return full_gaussian_log_density(X, self.means_, self._covars_)
        return np.asarray(super()._compute_log_likelihood(X))


class EntropicGaussianHMM(EntropicTransitionsMixin, FastGaussianHMM):
    """Gaussian HMM trained with the entropic prior on the transition rows (section 6.3)."""


class EntropicCategoricalHMM(EntropicTransitionsMixin, CategoricalHMM):
    """hmmlearn ``CategoricalHMM`` trained with the entropic prior on the transition rows (section 6.3)."""


def make_gaussian_hmm(
    n_states: int,
    covariance_type: str,
    *,
    entropic_prior: bool,
    entropic_weight: float,
    n_iter: int,
    tol: float,
    min_covar: float,
    random_state: int | None,
    n_features: int,
    covariance_pseudo_count: float,
) -> GaussianHMM:
    """A Gaussian HMM, with the entropic transition M-step when ``entropic_prior``.

    Covariances get a conjugate prior worth ``covariance_pseudo_count`` observations of unit
    variance (the data are standardised): ``Sigma_i = (tau I + S_i) / (tau + n_i)``, which keeps
    states that own few (or duplicated, start-padded) observations positive definite.
    """
    cls = EntropicGaussianHMM if entropic_prior else FastGaussianHMM
    tau = float(covariance_pseudo_count)
    if covariance_type == "full":
        covars_prior: float | NDArray[np.float64] = tau * np.broadcast_to(
            np.eye(n_features), (n_states, n_features, n_features)
        ).copy()
        covars_weight = n_features + tau
    elif covariance_type == "diag":
        covars_prior = np.full((n_states, n_features), tau)
        covars_weight = 1.0 + tau
    else:
        raise ValueError(f"covariance_type must be 'diag' or 'full', got {covariance_type!r}")
    hmm = cls(
        n_components=n_states,
        covariance_type=covariance_type,
        covars_prior=covars_prior,
        covars_weight=covars_weight,
        min_covar=min_covar,
        n_iter=n_iter,
        tol=tol,
        random_state=random_state,
        implementation="scaling",  # same result as "log", several times faster
    )
    hmm.entropic_weight = entropic_weight
    return hmm


def make_categorical_hmm(
    n_states: int,
    n_symbols: int,
    *,
    entropic_prior: bool,
    entropic_weight: float,
    n_iter: int,
    tol: float,
    random_state: int | None,
) -> CategoricalHMM:
    """A hmmlearn CategoricalHMM, with the entropic transition M-step when ``entropic_prior``."""
    cls = EntropicCategoricalHMM if entropic_prior else CategoricalHMM
    hmm = cls(
        n_components=n_states,
        n_features=n_symbols,
        n_iter=n_iter,
        tol=tol,
        random_state=random_state,
        implementation="scaling",
    )
    hmm.entropic_weight = entropic_weight
    return hmm
