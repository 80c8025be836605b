"""Discrete remapped and jointly-trained HMMs (Levine 2009, section 5.2; Table 6.2).

Both quantise the normalised motion parameters y into ``n_output_clusters`` (32) and the
normalised stacked input context (x_t, ..., x_{t-c_x+1}) into ``n_input_clusters`` (64) by
k-means, and use ``n_states`` (32) hidden states.

* :class:`DiscreteRemappedHMM`: a categorical HMM (hmmlearn ``CategoricalHMM``) trained on the
  output symbols; then the input emissions ``P(o^x | q)`` are remapped from the state posteriors
  (posterior-weighted symbol counts plus ``input_pseudo_count`` per symbol).
* :class:`DiscreteJointHMM`: one HMM trained on both symbol streams. The joint emission is the
  *product* of two categorical distributions, ``P(o^y, o^x | q) = B_out[q, o^y] B_in[q, o^x]``
  (:class:`ProductCategoricalHMM`), rather than one categorical over the 32 x 64 = 2048
  combined symbols, which 12 minutes of data (2160 steps) could not populate.

Input clustering is over the whole context vector (not per lag), so the number of input
symbols stays 64 for every c_x. A state's output distribution is the mixture of its output
clusters (centroid and within-cluster variance); ``output_means_`` is its mean.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from hmmlearn.base import BaseHMM
from hmmlearn.utils import normalize
from numpy.typing import ArrayLike, NDArray
from sklearn.utils import check_random_state

from gesture_model.features import N_OUTPUT
from gesture_model.models.base import FloatArray, LatentStateModel
from gesture_model.models.clustering import cluster_moments, fit_kmeans, nearest_cluster
from gesture_model.models.entropic import EntropicTransitionsMixin
from gesture_model.models.hmm_backends import make_categorical_hmm


class ProductCategoricalHMM(BaseHMM):
    """hmmlearn HMM whose observation is a pair of symbols (T, 2) emitted independently given q.

    ``P(o^y_t, o^x_t | q_t = i) = output_emission_[i, o^y_t] * input_emission_[i, o^x_t]``; the
    M-step re-estimates each matrix from the posterior-weighted symbol counts.
    """

    def __init__(
        self,
        n_components: int = 1,
        n_output_symbols: int = 32,
        n_input_symbols: int = 64,
        *,
        emission_pseudo_count: float = 0.0,
        random_state: Any = None,
        n_iter: int = 10,
        tol: float = 1e-2,
        params: str = "ste",
        init_params: str = "ste",
        implementation: str = "scaling",
    ) -> None:
        BaseHMM.__init__(
            self,
            n_components,
            random_state=random_state,
            n_iter=n_iter,
            tol=tol,
            params=params,
            init_params=init_params,
            implementation=implementation,
        )
        self.n_output_symbols = n_output_symbols
        self.n_input_symbols = n_input_symbols
        self.emission_pseudo_count = emission_pseudo_count

    def _check_and_set_n_features(self, X: NDArray[Any]) -> None:
        if X.ndim != 2 or X.shape[1] != 2 or not np.issubdtype(X.dtype, np.integer):
            raise ValueError(f"ProductCategoricalHMM expects integer symbol pairs (T, 2), got {X.dtype} {X.shape}")
        for column, limit in ((0, self.n_output_symbols), (1, self.n_input_symbols)):
            if X[:, column].min() < 0 or X[:, column].max() >= limit:
                raise ValueError(f"symbol column {column} must lie in 0..{limit - 1}")
        self.n_features = 2

    def _get_n_fit_scalars_per_param(self) -> dict[str, int]:
        nc = self.n_components
        return {
            "s": nc - 1,
            "t": nc * (nc - 1),
            "e": nc * (self.n_output_symbols - 1 + self.n_input_symbols - 1),
        }

    def _init(self, X: NDArray[Any], lengths: Any = None) -> None:
        super()._init(X, lengths)
        random_state = check_random_state(self.random_state)
        if self._needs_init("e", "output_emission_"):
            self.output_emission_ = random_state.rand(self.n_components, self.n_output_symbols)
            normalize(self.output_emission_, axis=1)
        if self._needs_init("e", "input_emission_"):
            self.input_emission_ = random_state.rand(self.n_components, self.n_input_symbols)
            normalize(self.input_emission_, axis=1)

    def _check(self) -> None:
        super()._check()
        for name, width in (("output_emission_", self.n_output_symbols), ("input_emission_", self.n_input_symbols)):
            matrix = np.asarray(getattr(self, name))
            if matrix.shape != (self.n_components, width):
                raise ValueError(f"{name} must have shape ({self.n_components}, {width}), got {matrix.shape}")
            self._check_sum_1(name)

    def _compute_likelihood(self, X: NDArray[Any]) -> NDArray[np.float64]:
        return np.asarray((self.output_emission_[:, X[:, 0]] * self.input_emission_[:, X[:, 1]]).T)

    def _compute_log_likelihood(self, X: NDArray[Any]) -> NDArray[np.float64]:
        with np.errstate(divide="ignore"):
            return np.log(self._compute_likelihood(X))

    def _initialize_sufficient_statistics(self) -> dict[str, Any]:
        stats: dict[str, Any] = super()._initialize_sufficient_statistics()
        stats["obs_output"] = np.zeros((self.n_components, self.n_output_symbols))
        stats["obs_input"] = np.zeros((self.n_components, self.n_input_symbols))
        return stats

    def _accumulate_sufficient_statistics(
        self,
        stats: dict[str, Any],
        X: NDArray[Any],
        lattice: NDArray[np.float64],
        posteriors: NDArray[np.float64],
        fwdlattice: NDArray[np.float64],
        bwdlattice: NDArray[np.float64],
    ) -> None:
        super()._accumulate_sufficient_statistics(
            stats=stats, X=X, lattice=lattice, posteriors=posteriors, fwdlattice=fwdlattice, bwdlattice=bwdlattice
        )
        if "e" in self.params:
            np.add.at(stats["obs_output"].T, X[:, 0], posteriors)
            np.add.at(stats["obs_input"].T, X[:, 1], posteriors)

    def _do_mstep(self, stats: dict[str, Any]) -> None:
        super()._do_mstep(stats)
        if "e" in self.params:
            self.output_emission_ = stats["obs_output"] + self.emission_pseudo_count
            self.input_emission_ = stats["obs_input"] + self.emission_pseudo_count
            normalize(self.output_emission_, axis=1)
            normalize(self.input_emission_, axis=1)

    def _generate_sample_from_state(self, state: int, random_state: Any = None) -> list[int]:
        random_state = check_random_state(random_state)
        return [
            int(random_state.choice(self.n_output_symbols, p=self.output_emission_[state])),
            int(random_state.choice(self.n_input_symbols, p=self.input_emission_[state])),
        ]


class EntropicProductCategoricalHMM(EntropicTransitionsMixin, ProductCategoricalHMM):
    """:class:`ProductCategoricalHMM` with the entropic transition M-step (section 6.3)."""


class _DiscreteHMMBase(LatentStateModel):
    """Shared hyper-parameters, fitting stages and the discrete input observation model."""

    _fitted_array_names = (
        *LatentStateModel._fitted_array_names,
        "output_centroids_",
        "output_cluster_variances_",
        "input_centroids_",
        "output_emission_",
        "input_emission_",
    )
    def __init__(
        self,
        n_states: int = 32,
        n_output_clusters: int = 32,
        n_input_clusters: int = 64,
        input_context: int = 3,
        n_iter: int = 60,
        tol: float = 1e-2,
        input_pseudo_count: float = 0.1,
        entropic_prior: bool = False,
        entropic_weight: float = 1.0,
        random_state: int | None = 0,
    ) -> None:
        self.n_states = n_states
        self.n_output_clusters = n_output_clusters
        self.n_input_clusters = n_input_clusters
        self.input_context = input_context
        self.n_iter = n_iter
        self.tol = tol
        self.input_pseudo_count = input_pseudo_count
        self.entropic_prior = entropic_prior
        self.entropic_weight = entropic_weight
        self.random_state = random_state

    def expected_array_shapes(self) -> dict[str, tuple[int, ...]]:
        n, k_out, k_in = int(self.n_states), int(self.n_output_clusters), int(self.n_input_clusters)
        return {
            **super().expected_array_shapes(),
            "output_centroids_": (k_out, N_OUTPUT),
            "output_cluster_variances_": (k_out, N_OUTPUT),
            "input_centroids_": (k_in, self.context_dim),
            "output_emission_": (n, k_out),
            "input_emission_": (n, k_in),
        }

    def _quantise(
        self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], list[int]]:
        """Fit normalisation and both codebooks; return output and input symbols and lengths."""
        xs, ys = self._start_fit(X, Y)
        outputs = np.concatenate([self.normalise_output(y) for y in ys])
        contexts = np.concatenate([self.input_contexts(x) for x in xs])
        self._check_enough_steps(outputs.shape[0])
        _, output_symbols = fit_kmeans(outputs, self.n_output_clusters, self.random_state)
        self.input_centroids_, input_symbols = fit_kmeans(contexts, self.n_input_clusters, self.random_state)
        self.output_centroids_, self.output_cluster_variances_ = cluster_moments(
            np.concatenate(ys), output_symbols, self.n_output_clusters
        )
        return output_symbols, input_symbols, [y.shape[0] for y in ys]

    def _finish(self, output_emission: FloatArray, posteriors: FloatArray, input_symbols: NDArray[np.int64]) -> None:
        """Remapped (smoothed) input emissions and output moments (after :meth:`_fit_state_hmm`)."""
        self.output_emission_ = np.array(output_emission)
        counts = np.zeros((self.n_states, self.n_input_clusters))
        np.add.at(counts.T, input_symbols, posteriors)
        counts += self.input_pseudo_count
        self.input_emission_ = counts / counts.sum(axis=1, keepdims=True)
        self._derive_output_moments()
        self._after_restore()

    def _derive_output_moments(self) -> None:
        """Mixture moments of each state's output clusters (original units)."""
        self.output_means_ = self.output_emission_ @ self.output_centroids_
        second = self.output_emission_ @ (self.output_cluster_variances_ + self.output_centroids_**2)
        self.output_variances_ = np.maximum(second - self.output_means_**2, 0.0)

    def _after_restore(self) -> None:
        with np.errstate(divide="ignore"):
            self._log_input_emission_by_symbol = np.ascontiguousarray(np.log(self.input_emission_).T)
        self._centroid_norms = (self.input_centroids_**2).sum(axis=1)

    def input_log_likelihood(self, contexts: FloatArray) -> FloatArray:
        self._check_fitted()
        return np.asarray(self._log_input_emission_by_symbol[nearest_cluster(self.input_centroids_, contexts)])

    def input_step_scorer(self) -> Callable[[FloatArray], FloatArray]:
        self._check_fitted()
        by_symbol, centroids, norms = self._log_input_emission_by_symbol, self.input_centroids_, self._centroid_norms

        def score(context: FloatArray) -> FloatArray:
            return np.asarray(by_symbol[int(np.argmin(norms - 2.0 * (centroids @ context)))])

        return score


class DiscreteRemappedHMM(_DiscreteHMMBase):
    """Discrete remapped HMM: categorical HMM on output clusters, input emissions remapped (5.2)."""

    def fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> DiscreteRemappedHMM:
        """Train on lists of prosody (T_k, 3) and motion-parameter (T_k, 5) sequences."""
        output_symbols, input_symbols, lengths = self._quantise(X, Y)
        hmm = make_categorical_hmm(
            self.n_states,
            self.n_output_clusters,
            entropic_prior=self.entropic_prior,
            entropic_weight=self.entropic_weight,
            n_iter=self.n_iter,
            tol=self.tol,
            random_state=self.random_state,
        )
        posteriors = self._fit_state_hmm(hmm, output_symbols[:, None], lengths)
        self._finish(hmm.emissionprob_, posteriors, input_symbols)
        return self


class DiscreteJointHMM(_DiscreteHMMBase):
    """Discrete jointly-trained HMM with the product emission ``B_out[q, o^y] B_in[q, o^x]`` (5.2)."""

    def fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> DiscreteJointHMM:
        """Train on lists of prosody (T_k, 3) and motion-parameter (T_k, 5) sequences."""
        output_symbols, input_symbols, lengths = self._quantise(X, Y)
        cls = EntropicProductCategoricalHMM if self.entropic_prior else ProductCategoricalHMM
        hmm = cls(
            self.n_states,
            self.n_output_clusters,
            self.n_input_clusters,
            emission_pseudo_count=self.input_pseudo_count,
            random_state=self.random_state,
            n_iter=self.n_iter,
            tol=self.tol,
        )
        hmm.entropic_weight = self.entropic_weight
        symbols = np.column_stack([output_symbols, input_symbols])
        posteriors = self._fit_state_hmm(hmm, symbols, lengths)
        self._finish(hmm.output_emission_, posteriors, input_symbols)
        return self
