"""Shared pieces of the gesture-speech models of Levine (2009), chapter 5.

* Input/output validation: sequences are lists of aligned arrays on the common 3 steps/s grid,
  ``x`` prosody (T, 3) = (F0, dF0/dt, I) of section 5.1 and ``y`` motion parameters (T, 5) =
  (T, V, D, A, C) of section 3.3. NaN or infinite values are rejected with the sequence, step
  and feature named: the corpus must fill unvoiced steps before training or prediction.
* Feature normalisation: every model standardises x and y with the training mean and standard
  deviation and stores them (``input_mean_``, ``input_scale_``, ``output_mean_``, ``output_scale_``).
* :class:`GestureModel`: the scikit-learn-style base (hyper-parameters in ``__init__``,
  ``fit(X_list, Y_list)`` returning self, learned attributes with a trailing underscore,
  ``predict(X)``) plus the hooks :mod:`gesture_model.model_io` uses to save and load.
* :class:`LatentStateModel`: the HMM family. Every HMM exposes the same synthesis interface —
  a state prior, a transition matrix, per-state output moments and an input observation model
  ``P(x_t | q_t)`` — which :mod:`gesture_model.inference` uses for Viterbi and online decoding.
* :class:`GaussianInputModel`: the Gaussian ``P(x_t | q_t)`` of the continuous HMMs.
"""

from __future__ import annotations

from abc import ABCMeta, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator

from gesture_model.context import check_context, stack_context
from gesture_model.features import INPUT_FEATURES, N_INPUT, N_OUTPUT, OUTPUT_FEATURES
from gesture_model.inference import decode_states, synthesize
from gesture_model.models.entropic import entropic_map
from gesture_model.models.hmm_backends import fit_in_log_space_if_needed, make_gaussian_hmm

# a feature whose training spread is below this is left unscaled (constant columns)
_MIN_SCALE = 1e-8

FloatArray = NDArray[np.float64]


class NotFittedError(RuntimeError):
    """A model was used before ``fit`` (or loading)."""


def check_sequence(
    values: ArrayLike, name: str, feature_names: Sequence[str], *, min_steps: int = 1
) -> FloatArray:
    """One (T, d) float array of finite values; errors name the sequence, step and feature."""
    array = np.asarray(values, dtype=float)
    d = len(feature_names)
    if array.ndim != 2 or array.shape[1] != d:
        raise ValueError(f"{name}: expected shape (T, {d}) with columns {tuple(feature_names)}, got {array.shape}")
    if array.shape[0] < min_steps:
        raise ValueError(f"{name}: expected at least {min_steps} steps, got {array.shape[0]}")
    bad = ~np.isfinite(array)
    if bad.any():
        step, column = (int(i) for i in np.argwhere(bad)[0])
        kind = "NaN" if np.isnan(array[step, column]) else "an infinite value"
        raise ValueError(
            f"{name}: contains {kind} at step {step} (feature {feature_names[column]}); "
            f"{int(bad.sum())} non-finite values in total. Fill unvoiced or missing steps before use."
        )
    return array


def check_sequence_list(
    sequences: Sequence[ArrayLike], name: str, feature_names: Sequence[str]
) -> list[FloatArray]:
    """A non-empty list of (T_k, d) sequences (hmmlearn's X + lengths, kept as a list)."""
    if isinstance(sequences, np.ndarray):
        raise TypeError(f"{name}: expected a list of (T, {len(feature_names)}) arrays, got one ndarray")
    checked = [check_sequence(s, f"{name}[{k}]", feature_names) for k, s in enumerate(sequences)]
    if not checked:
        raise ValueError(f"{name}: no sequences given")
    return checked


def check_training_pairs(
    X: Sequence[ArrayLike], Y: Sequence[ArrayLike]
) -> tuple[list[FloatArray], list[FloatArray]]:
    """Validated prosody and motion sequences with matching counts and lengths."""
    xs = check_sequence_list(X, "X", INPUT_FEATURES)
    ys = check_sequence_list(Y, "Y", OUTPUT_FEATURES)
    if len(xs) != len(ys):
        raise ValueError(f"X has {len(xs)} sequences but Y has {len(ys)}")
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        if x.shape[0] != y.shape[0]:
            raise ValueError(f"sequence {k}: X has {x.shape[0]} steps but Y has {y.shape[0]}")
    return xs, ys


def standardisation(sequences: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Mean and standard deviation over all steps of all sequences (constant columns keep scale 1)."""
    stacked = np.concatenate(sequences, axis=0)
    mean = stacked.mean(axis=0)
    scale = stacked.std(axis=0)
    scale = np.where(scale < _MIN_SCALE, 1.0, scale)
    return mean, scale


def shape_of(arrays: dict[str, FloatArray]) -> dict[str, tuple[int, ...]]:
    return {name: tuple(value.shape) for name, value in arrays.items()}


class GestureModel(BaseEstimator, metaclass=ABCMeta):
    """Base of every speech-to-motion-parameter model.

    Subclasses list their fitted arrays in ``_fitted_array_names`` and give their expected
    shapes (from the hyper-parameters) in :meth:`expected_array_shapes`, so model files can be
    validated before use (-1 in a shape means "any size").
    """

    input_context: int
    _fitted_array_names: ClassVar[tuple[str, ...]] = (
        "input_mean_",
        "input_scale_",
        "output_mean_",
        "output_scale_",
    )

    # -- fitting helpers -------------------------------------------------------------------
    def _fit_normalisation(self, xs: list[FloatArray], ys: list[FloatArray]) -> None:
        self.input_mean_, self.input_scale_ = standardisation(xs)
        self.output_mean_, self.output_scale_ = standardisation(ys)

    def _start_fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> tuple[list[FloatArray], list[FloatArray]]:
        """First step of every ``fit``: check the context and the training pairs, fit the normalisation."""
        check_context(self.input_context)
        xs, ys = check_training_pairs(X, Y)
        self._fit_normalisation(xs, ys)
        return xs, ys

    def _check_fitted(self) -> None:
        if not hasattr(self, "output_scale_"):
            raise NotFittedError(f"{type(self).__name__} is not fitted: call fit() or load a model file")

    def normalise_input(self, x: FloatArray) -> FloatArray:
        return np.asarray((x - self.input_mean_) / self.input_scale_, dtype=float)

    def normalise_output(self, y: FloatArray) -> FloatArray:
        return np.asarray((y - self.output_mean_) / self.output_scale_, dtype=float)

    def denormalise_output(self, y: FloatArray) -> FloatArray:
        return np.asarray(y * self.output_scale_ + self.output_mean_, dtype=float)

    def input_contexts(self, x: FloatArray) -> FloatArray:
        """Normalised stacked input context vectors (T, 3 c_x) of one raw prosody sequence."""
        return stack_context(self.normalise_input(x), check_context(self.input_context))

    @property
    def context_dim(self) -> int:
        return N_INPUT * check_context(self.input_context)

    def _check_predict_input(self, X: ArrayLike) -> FloatArray:
        self._check_fitted()
        return check_sequence(X, "X", INPUT_FEATURES)

    # -- persistence hooks (used by gesture_model.model_io) ---------------------------------
    def fitted_arrays(self) -> dict[str, FloatArray]:
        self._check_fitted()
        return {name: np.asarray(getattr(self, name)) for name in self._fitted_array_names}

    def expected_array_shapes(self) -> dict[str, tuple[int, ...]]:
        return {
            "input_mean_": (N_INPUT,),
            "input_scale_": (N_INPUT,),
            "output_mean_": (N_OUTPUT,),
            "output_scale_": (N_OUTPUT,),
        }

    def restore_arrays(self, arrays: dict[str, NDArray[Any]]) -> None:
        """Set fitted attributes from validated arrays (shapes already checked by model_io)."""
        for name in self._fitted_array_names:
            setattr(self, name, np.array(arrays[name]))
        self._after_restore()

    def _after_restore(self) -> None:
        """Rebuild caches derived from the fitted arrays."""

    # same keywords as the concrete models, so callers can pass mode= to any of them
    @abstractmethod
    def predict(self, X: ArrayLike, mode: str = "viterbi", output: str = "state_mean") -> FloatArray:
        """Synthesised motion parameters (T, 5) for one prosody sequence (T, 3)."""


class LatentStateModel(GestureModel):
    """HMM family: state prior, transitions, per-state output moments and an input model.

    Fitted attributes shared by every HMM:

    * ``startprob_`` (N,): the state prior P(Q_i) estimated over all steps (section 5.4), i.e.
      the average state posterior of the training data, not P(q_0). It initialises alpha_0.
    * ``transmat_`` (N, N): P(q_t = j | q_{t-1} = i).
    * ``output_means_`` / ``output_variances_`` (N, 5): mean and per-parameter variance of each
      state's output distribution in the original units of y.
    """

    _fitted_array_names = (
        *GestureModel._fitted_array_names,
        "startprob_",
        "transmat_",
        "output_means_",
        "output_variances_",
    )

    n_states: int
    n_iter: int
    tol: float
    random_state: int | None
    entropic_prior: bool
    entropic_weight: float

    def expected_array_shapes(self) -> dict[str, tuple[int, ...]]:
        n = int(self.n_states)
        return {
            **super().expected_array_shapes(),
            "startprob_": (n,),
            "transmat_": (n, n),
            "output_means_": (n, N_OUTPUT),
            "output_variances_": (n, N_OUTPUT),
        }

    @abstractmethod
    def input_log_likelihood(self, contexts: FloatArray) -> FloatArray:
        """log P(x_t | q_t) for normalised context vectors (T, 3 c_x) -> (T, N)."""

    @abstractmethod
    def input_step_scorer(self) -> Callable[[FloatArray], FloatArray]:
        """A fast callable: one normalised context vector (3 c_x,) -> log P(x_t | q_t) (N,)."""

    def _set_transitions(self, transmat: FloatArray) -> None:
        """transmat_ from EM; a state EM never visited (all-zero row) gets a uniform row."""
        transmat = np.array(transmat, dtype=float)
        empty = ~(transmat.sum(axis=1) > 0)
        transmat[empty] = 1.0 / transmat.shape[1]
        self.transmat_ = transmat / transmat.sum(axis=1, keepdims=True)

    def _check_enough_steps(self, n_steps: int) -> None:
        if n_steps < self.n_states:
            raise ValueError(f"{n_steps} training steps are fewer than n_states={self.n_states}")

    def _fit_state_hmm(self, hmm: Any, observations: NDArray[Any], lengths: Sequence[int]) -> FloatArray:
        """EM on ``observations`` with an hmmlearn model; sets ``transmat_``, ``startprob_``, ``n_iter_``.

        Returns the state posteriors gamma_t(i) of the training steps (T, N), from which the
        remapped models estimate their input observation model (section 5.2).
        """
        self.em_implementation_ = fit_in_log_space_if_needed(hmm, observations, lengths)
        posteriors: FloatArray = hmm.predict_proba(observations, lengths)
        self._set_transitions(hmm.transmat_)
        self._set_state_prior(posteriors, self.entropic_weight if self.entropic_prior else None)
        self.n_iter_ = int(hmm.monitor_.iter)
        return posteriors

    def _set_state_prior(self, posteriors: FloatArray, entropic_weight: float | None = None) -> None:
        """startprob_ = P(Q_i) over all training steps (section 5.4), not P(q_0).

        The expected occupancy counts sum_t gamma_t(i) are normalised (maximum likelihood), or
        with ``entropic_weight`` given, re-estimated under the entropic prior (section 6.3).
        """
        occupancy = posteriors.sum(axis=0)
        if entropic_weight is None:
            self.startprob_ = occupancy / occupancy.sum()
        else:
            self.startprob_ = entropic_map(occupancy, entropic_weight)

    def predict(self, X: ArrayLike, mode: str = "viterbi", output: str = "state_mean") -> FloatArray:
        """Synthesise motion parameters (T, 5) for one prosody sequence (T, 3).

        ``mode``: "viterbi" (offline, section 5.5), or the online selections "alpha", "gamma",
        "alpha_gamma" run step by step. ``output``: "state_mean" (mean of the selected state's
        output distribution) or "posterior_mean" (mean under the state distribution the mode
        selects with).
        """
        return synthesize(self, self._check_predict_input(X), mode=mode, output=output)

    def predict_states(self, X: ArrayLike, mode: str = "viterbi") -> NDArray[np.int64]:
        """The selected hidden-state sequence (T,) for one prosody sequence."""
        states, _ = decode_states(self, self._check_predict_input(X), mode=mode)
        return states


class GaussianLogDensity:
    """Precomputed log N(x | mu_i, Sigma_i) for N states (full covariances).

    Expanded as ``c_i + b_i . x - 1/2 vec(P_i) . vec(x x^T)`` with P_i the precision, so one
    step costs two small matrix-vector products (the 200 us online budget, section 5.5).
    """

    def __init__(self, means: FloatArray, covariances: FloatArray) -> None:
        n, d = means.shape
        chol = np.linalg.cholesky(covariances)
        eye = np.broadcast_to(np.eye(d), (n, d, d))
        chol_inv = np.linalg.solve(chol, eye)
        precision = np.einsum("nki,nkj->nij", chol_inv, chol_inv)
        log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        self.linear = np.einsum("nij,nj->ni", precision, means)
        self.quadratic = -0.5 * precision.reshape(n, d * d)
        self.constant = -0.5 * (d * np.log(2.0 * np.pi) + log_det + np.einsum("ni,ni->n", self.linear, means))
        self.dim = d

    def __call__(self, x: FloatArray) -> FloatArray:
        """One vector (d,) -> (N,) log densities."""
        return np.asarray(self.constant + self.linear @ x + self.quadratic @ np.outer(x, x).ravel())

    def batch(self, xs: FloatArray) -> FloatArray:
        """(T, d) -> (T, N) log densities."""
        outer = np.einsum("ti,tj->tij", xs, xs).reshape(xs.shape[0], -1)
        return np.asarray(self.constant + xs @ self.linear.T + outer @ self.quadratic.T)


def weighted_gaussians(
    data: FloatArray, weights: FloatArray, pseudo_count: float, min_variance: float
) -> tuple[FloatArray, FloatArray]:
    """Posterior-weighted Gaussians per state, regularised towards the pooled covariance.

    ``mu_i = sum_t w_ti x_t / n_i``; ``Sigma_i = (S_i + tau Sigma_pool) / (n_i + tau) + eps I``
    with ``S_i`` the weighted scatter, ``tau = pseudo_count`` and ``eps = min_variance``: states
    with few effective observations fall back towards the pooled covariance instead of collapsing.
    """
    n_eff = weights.sum(axis=0)  # (N,)
    pooled_mean = data.mean(axis=0)
    pooled_cov = np.atleast_2d(np.cov(data, rowvar=False, bias=True))
    safe = np.maximum(n_eff, 1e-12)
    means = (weights.T @ data) / safe[:, None]
    # states that (almost) never occur get the pooled mean
    means = np.where(n_eff[:, None] > 1e-9, means, pooled_mean)
    d = data.shape[1]
    covs = np.empty((weights.shape[1], d, d))
    for i in range(weights.shape[1]):
        diff = data - means[i]
        scatter = (weights[:, i, None] * diff).T @ diff
        covs[i] = (scatter + pseudo_count * pooled_cov) / (n_eff[i] + pseudo_count)
    covs += min_variance * np.eye(d)
    return means, covs


class GaussianInputModel(LatentStateModel):
    """Continuous HMMs: P(x_t | q_t) = N(x_t; input_means_[q], input_covars_[q]) on normalised contexts.

    The hyper-parameters of the Gaussian HMM every continuous model trains by EM are set here
    (the jointly-trained HMM uses them as they are; the remapped HMM adds its input model's).
    """

    _fitted_array_names = (*LatentStateModel._fitted_array_names, "input_means_", "input_covars_")
    _input_density: GaussianLogDensity | None = None

    def __init__(
        self,
        n_states: int = 48,
        input_context: int = 3,
        covariance_type: str = "full",
        n_iter: int = 40,
        tol: float = 1e-2,
        min_covar: float = 1e-3,
        covariance_pseudo_count: float = 1.0,
        entropic_prior: bool = False,
        entropic_weight: float = 1.0,
        random_state: int | None = 0,
    ) -> None:
        self.n_states = n_states
        self.input_context = input_context
        self.covariance_type = covariance_type
        self.n_iter = n_iter
        self.tol = tol
        self.min_covar = min_covar
        self.covariance_pseudo_count = covariance_pseudo_count
        self.entropic_prior = entropic_prior
        self.entropic_weight = entropic_weight
        self.random_state = random_state

    def _fit_gaussian_hmm(self, observations: FloatArray, lengths: Sequence[int]) -> tuple[Any, FloatArray]:
        """A Gaussian HMM with this model's hyper-parameters, trained by EM on ``observations`` (T, D).

        Returns the fitted hmmlearn model and the state posteriors (T, N) (see :meth:`_fit_state_hmm`).
        """
        self._check_enough_steps(observations.shape[0])
        hmm = make_gaussian_hmm(
            self.n_states,
            self.covariance_type,
            entropic_prior=self.entropic_prior,
            entropic_weight=self.entropic_weight,
            n_iter=self.n_iter,
            tol=self.tol,
            min_covar=self.min_covar,
            random_state=self.random_state,
            n_features=observations.shape[1],
            covariance_pseudo_count=self.covariance_pseudo_count,
        )
        return hmm, self._fit_state_hmm(hmm, observations, lengths)

    def expected_array_shapes(self) -> dict[str, tuple[int, ...]]:
        n, d = int(self.n_states), self.context_dim
        return {**super().expected_array_shapes(), "input_means_": (n, d), "input_covars_": (n, d, d)}

    def _after_restore(self) -> None:
        self._input_density = None
        try:
            self._density()
        except np.linalg.LinAlgError as error:
            raise ValueError("input_covars_ are not positive definite") from error

    def _density(self) -> GaussianLogDensity:
        if self._input_density is None:
            self._input_density = GaussianLogDensity(self.input_means_, self.input_covars_)
        return self._input_density

    def input_log_likelihood(self, contexts: FloatArray) -> FloatArray:
        self._check_fitted()
        return self._density().batch(contexts)

    def input_step_scorer(self) -> Callable[[FloatArray], FloatArray]:
        self._check_fitted()
        return self._density()
