"""Offline and online inference for the HMM-family gesture models (Levine 2009, section 5.5).

* :func:`viterbi` — the most probable state path given the whole input (offline).
* :class:`OnlineDecoder` — live synthesis, one input step at a time, selecting the state by
  the argmax of

  - ``"alpha"``: forward probabilities ``alpha_t(i) = P(q_t = i | x_1..x_t)
    ∝ sum_j alpha_{t-1}(j) A_ji P(x_t | q_t = i)``;
  - ``"gamma"``: direct probabilities ``gamma_t(i) = P(q_t = i | q_{t-1} = selected, x_t)
    ∝ A_{selected, i} P(x_t | q_t = i)``;
  - ``"alpha_gamma"``: the hybrid ``eta alpha_t × gamma_t`` (pointwise product, normalised).

  Output ``y_t`` is the mean of the selected state's output distribution (``"state_mean"``, the
  report's choice) or the mean under the selection distribution (``"posterior_mean"``: the
  α-weighted expectation over states, a smoother estimate).
* :meth:`OnlineDecoder.predict_horizon` — the next n steps from the transition model: the
  state distribution is propagated by ``A^k``; with ``"posterior_mean"`` each step's output mean and
  per-parameter variance are the moments of the resulting mixture of state outputs, with
  ``"state_mean"`` those of the most probable state at that step.

:data:`DEFAULT_ONLINE_OUTPUT` is ``"posterior_mean"``: on a validation split of the synthetic corpus it
predicted V, D, A and C better than the selected state's mean, for both continuous HMMs
(docs/evaluation.md, "Online output"); the report's choice stays available everywhere.

Numerics: emission log-likelihoods are shifted by their maximum before exponentiation and the
state distributions are renormalised every step (scaled forward algorithm), so long streams
neither underflow nor overflow. If an input is impossible under every reachable state the
filter restarts from the state prior (or from the input likelihood alone) rather than
producing NaN.

The model interface needed here (duck-typed, see ``gesture_model.models.base.LatentStateModel``):
``startprob_``, ``transmat_``, ``output_means_``, ``output_variances_``, ``input_context``,
``normalise_input``, ``input_contexts``, ``input_log_likelihood`` and ``input_step_scorer``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gesture_model.context import ContextBuffer
from gesture_model.features import N_INPUT

FloatArray = NDArray[np.float64]
MODES = ("viterbi", "alpha", "gamma", "alpha_gamma")
ONLINE_MODES = ("alpha", "gamma", "alpha_gamma")
OUTPUTS = ("state_mean", "posterior_mean")
#: how online predictions are read by default (module docstring; a model file may state its own)
DEFAULT_ONLINE_OUTPUT = "posterior_mean"


class StateSpaceModel(Protocol):
    """What inference needs from a fitted HMM-family model."""

    startprob_: FloatArray
    transmat_: FloatArray
    output_means_: FloatArray
    output_variances_: FloatArray
    input_context: int

    def normalise_input(self, x: FloatArray) -> FloatArray: ...
    def input_contexts(self, x: FloatArray) -> FloatArray: ...
    def input_log_likelihood(self, contexts: FloatArray) -> FloatArray: ...
    def input_step_scorer(self) -> Callable[[FloatArray], FloatArray]: ...


def _check_mode(mode: str, allowed: tuple[str, ...]) -> str:
    if mode not in allowed:
        raise ValueError(f"inference mode must be one of {allowed}, got {mode!r}")
    return mode


def _check_output(output: str) -> str:
    if output not in OUTPUTS:
        raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")
    return output


def viterbi(
    startprob: FloatArray, transmat: FloatArray, log_likelihood: FloatArray
) -> tuple[NDArray[np.int64], float]:
    """Most probable state path (T,) and its joint log probability (Rabiner 1989; section 5.5)."""
    with np.errstate(divide="ignore"):
        log_start = np.log(startprob)
        log_trans = np.log(transmat)
    n_steps, n_states = log_likelihood.shape
    backpointer = np.empty((n_steps, n_states), dtype=np.int64)
    delta = log_start + log_likelihood[0]
    for t in range(1, n_steps):
        scores = delta[:, None] + log_trans  # (from, to)
        backpointer[t] = np.argmax(scores, axis=0)
        delta = scores[backpointer[t], np.arange(n_states)] + log_likelihood[t]
    path = np.empty(n_steps, dtype=np.int64)
    path[-1] = int(np.argmax(delta))
    for t in range(n_steps - 1, 0, -1):
        path[t - 1] = backpointer[t, path[t]]
    return path, float(delta[path[-1]])


def _likelihood_from_log(log_likelihood: FloatArray) -> FloatArray:
    return np.exp(log_likelihood - log_likelihood.max())


@dataclass(frozen=True)
class DecoderStep:
    """Result of one online step: the selection distribution, the selected state and y_t."""

    state_probs: FloatArray
    state: int
    output: FloatArray
    forward_probs: FloatArray


@dataclass(frozen=True)
class Horizon:
    """Predicted next n steps: per-step output means and variances (n, 5), state distributions (n, N)."""

    means: FloatArray
    variances: FloatArray
    state_probs: FloatArray


def horizon_moments(
    state_probs: FloatArray, transmat: FloatArray, output_means: FloatArray, output_variances: FloatArray, n: int,
    output: str = "posterior_mean",
) -> Horizon:
    """Propagate a state distribution by A^k, k = 1..n, and take each step's output moments.

    ``"posterior_mean"``: the mixture's, ``mean_k = sum_i p_k(i) mu_i``,
    ``var_k = sum_i p_k(i) (sigma_i^2 + mu_i^2) - mean_k^2``; ``"state_mean"``: those of the most probable
    state ``argmax_i p_k(i)`` (the report's reading of a prediction as one state's output).
    """
    _check_output(output)
    if n < 0:
        raise ValueError(f"horizon length must be >= 0, got {n}")
    probs = np.empty((n, transmat.shape[0]))
    p = state_probs
    for k in range(n):
        p = p @ transmat
        probs[k] = p
    if output == "state_mean":
        states = np.argmax(probs, axis=1) if n else np.zeros(0, dtype=np.int64)
        return Horizon(means=output_means[states], variances=output_variances[states], state_probs=probs)
    means = probs @ output_means
    second = probs @ (output_variances + output_means**2)
    variances = np.maximum(second - means**2, 0.0)
    return Horizon(means=means, variances=variances, state_probs=probs)


class OnlineDecoder:
    """Online state selection and synthesis for one stream (section 5.5).

    ``step(x_t)`` takes the raw prosody of one step (3,) and returns a :class:`DecoderStep`.
    Everything per step is precomputed at construction (emission precisions, transition
    matrix, output means), so a step is a few small matrix-vector products.
    """

    def __init__(self, model: StateSpaceModel, mode: str = "alpha", output: str = "state_mean") -> None:
        self.mode = _check_mode(mode, ONLINE_MODES)
        self.output = _check_output(output)
        self.model = model
        self._startprob = np.asarray(model.startprob_, dtype=float)
        self._transmat = np.ascontiguousarray(model.transmat_, dtype=float)
        self._output_means = np.asarray(model.output_means_, dtype=float)
        self._output_variances = np.asarray(model.output_variances_, dtype=float)
        self._score = model.input_step_scorer()
        self._context = ContextBuffer(N_INPUT, int(model.input_context))
        self.reset()

    @property
    def n_states(self) -> int:
        return int(self._startprob.shape[0])

    def copy(self) -> OnlineDecoder:
        """An independent decoder in the same state, for a look-ahead that must not change this one: the
        model, its precomputed arrays and the scorer are shared (nothing changes them), the input window
        is copied (``step`` changes it in place; the state arrays it only replaces)."""
        twin = copy.copy(self)
        twin._context = self._context.copy()
        return twin

    def reset(self) -> None:
        """Forget the stream (start of a new utterance)."""
        self._context.reset()
        self.forward_probs: FloatArray | None = None
        self.state_probs: FloatArray | None = None
        self.state: int | None = None
        self.steps = 0

    def step(self, x_t: ArrayLike) -> DecoderStep:
        """Consume the raw prosody (F0, dF0/dt, I) of one step."""
        x = np.asarray(x_t, dtype=float).reshape(-1)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ValueError(f"OnlineDecoder.step: expected 3 finite prosody values (F0, dF0/dt, I), got {x_t!r}")
        context = self._context.push(self.model.normalise_input(x[None, :])[0])
        log_b = self._score(context)
        return self._update(np.exp(log_b - log_b.max()))

    def step_without_input(self) -> DecoderStep:
        """Advance one step with no observation (a missing step): transition model only.

        ``alpha_t = alpha_{t-1} A`` and ``gamma_t = A[selected]``; the input context window is
        left as it was. Before the first step this selects from the state prior.
        """
        return self._update(np.ones(self.n_states))

    def _update(self, b: FloatArray) -> DecoderStep:
        """Filter update with emission likelihoods ``b`` (any positive scale)."""
        # forward probabilities alpha_t (kept normalised: the scaled forward algorithm)
        if self.forward_probs is None:
            alpha = self._startprob * b
        else:
            alpha = (self.forward_probs @ self._transmat) * b
        total = alpha.sum()
        if not total > 0:
            # impossible under every reachable state: restart from the prior, or from the
            # input alone if even the prior excludes every state that explains it
            alpha = self._startprob * b
            total = alpha.sum()
            if not total > 0:
                alpha, total = b, b.sum()
        alpha = alpha / total
        if self.mode == "alpha":
            select = alpha
        else:
            if self.state is None:
                gamma = self._startprob * b
            else:
                gamma = self._transmat[self.state] * b
            g_total = gamma.sum()
            gamma = gamma / g_total if g_total > 0 else alpha
            if self.mode == "gamma":
                select = gamma
            else:
                hybrid = alpha * gamma
                h_total = hybrid.sum()
                select = hybrid / h_total if h_total > 0 else gamma
        state = int(np.argmax(select))
        self.forward_probs = alpha
        self.state_probs = select
        self.state = state
        self.steps += 1
        if self.output == "state_mean":
            y = self._output_means[state]
        else:
            y = select @ self._output_means
        return DecoderStep(state_probs=select, state=state, output=y, forward_probs=alpha)

    def predict_horizon(self, n: int, output: str | None = None) -> Horizon:
        """Means and variances of y for the next n steps (t+1..t+n) from the transition model.

        Starts from the current selection distribution (alpha_t, gamma_t or the hybrid); before
        the first step it starts from the state prior. ``output`` (default: :data:`DEFAULT_ONLINE_OUTPUT`)
        reads each step as the mixture of state outputs or as its most probable state's output.
        """
        start = self._startprob if self.state_probs is None else self.state_probs
        return horizon_moments(start, self._transmat, self._output_means, self._output_variances, int(n),
                               DEFAULT_ONLINE_OUTPUT if output is None else output)


def decode_states(
    model: StateSpaceModel, X: FloatArray, mode: str = "viterbi"
) -> tuple[NDArray[np.int64], FloatArray]:
    """Selected states (T,) and selection distributions (T, N) for one raw prosody sequence.

    Viterbi returns one-hot distributions of its path. The online modes run
    :class:`OnlineDecoder` so offline evaluation of an online mode matches live use exactly.
    """
    _check_mode(mode, MODES)
    if mode == "viterbi":
        log_likelihood = model.input_log_likelihood(model.input_contexts(X))
        path, _ = viterbi(model.startprob_, model.transmat_, log_likelihood)
        one_hot = np.zeros_like(log_likelihood)
        one_hot[np.arange(path.size), path] = 1.0
        return path, one_hot
    decoder = OnlineDecoder(model, mode=mode)
    states = np.empty(X.shape[0], dtype=np.int64)
    probs = np.empty((X.shape[0], decoder.n_states))
    for t, x_t in enumerate(X):
        result = decoder.step(x_t)
        states[t] = result.state
        probs[t] = result.state_probs
    return states, probs


def synthesize(
    model: StateSpaceModel, X: FloatArray, mode: str = "viterbi", output: str = "state_mean"
) -> FloatArray:
    """Motion parameters (T, 5) synthesised from one raw prosody sequence (T, 3)."""
    _check_output(output)
    states, probs = decode_states(model, X, mode)
    if output == "state_mean":
        return np.asarray(model.output_means_[states], dtype=float)
    return np.asarray(probs @ model.output_means_, dtype=float)
