"""Linear-chain CRFs over output clusters (Levine 2009, section 5.3; Table 6.2), via python-crfsuite.

Labels are the k-means output clusters of the normalised motion parameters (32); a
synthesised step is the centroid (original units) of the predicted label. Decoding is
crfsuite's Viterbi over the whole sequence (offline).

* :class:`DiscreteCRF`: features ``f_ij = 1{y=i} 1{y'=j}`` (crfsuite's label transitions) and
  ``f_io = 1{y=i} 1{x=o}``, where the input symbol of every step of the context window is its
  own feature: ``"lag{k}=o"`` for ``k = 0..c_x-1``, with o the k-means cluster (64) of the
  normalised prosody x_{t-k} of one step. A bias attribute gives the label unigram.
* :class:`ContinuousCRF`: ``f_ij`` plus real-valued ``f_ip = 1{y=i} x_p`` and ``f_ipq = 1{y=i}
  x_p x_q`` (p <= q) over the normalised stacked context, i.e. a Gaussian observation model per
  label up to normalisation (the report's derivation in section 5.3). crfsuite takes these as
  attribute values, which multiply the learned weights.

crfsuite writes its model to a file; the bytes are kept in ``crf_model_`` (uint8) so the model
saves into the same npz as the other models, and are opened in memory for tagging.
"""

from __future__ import annotations

import tempfile
from abc import abstractmethod
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pycrfsuite
from numpy.typing import ArrayLike, NDArray

from gesture_model.context import check_context, stack_context
from gesture_model.features import N_INPUT, N_OUTPUT
from gesture_model.models.base import FloatArray, GestureModel
from gesture_model.models.clustering import cluster_moments, fit_kmeans, nearest_cluster

ItemFeatures = dict[str, float]


class _CRFBase(GestureModel):
    _fitted_array_names: ClassVar[tuple[str, ...]] = (
        *GestureModel._fitted_array_names,
        "output_centroids_",
        "output_cluster_variances_",
        "crf_model_",
    )
    _tagger: Any = None

    def __init__(
        self,
        n_output_clusters: int = 32,
        input_context: int = 3,
        l1_penalty: float = 0.0,
        l2_penalty: float = 1.0,
        max_iterations: int = 100,
        random_state: int | None = 0,
    ) -> None:
        self.n_output_clusters = n_output_clusters
        self.input_context = input_context
        self.l1_penalty = l1_penalty
        self.l2_penalty = l2_penalty
        self.max_iterations = max_iterations
        self.random_state = random_state

    def expected_array_shapes(self) -> dict[str, tuple[int, ...]]:
        k_out = int(self.n_output_clusters)
        return {
            **super().expected_array_shapes(),
            "output_centroids_": (k_out, N_OUTPUT),
            "output_cluster_variances_": (k_out, N_OUTPUT),
            "crf_model_": (-1,),
        }

    @abstractmethod
    def _sequence_features(self, x: FloatArray) -> list[ItemFeatures]:
        """crfsuite item features of each step of one prosody sequence."""

    def _fit_input_codebook(self, xs: list[FloatArray]) -> None:
        """Hook for input quantisation (discrete CRF)."""

    def fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> _CRFBase:
        """Train on lists of prosody (T_k, 3) and motion-parameter (T_k, 5) sequences."""
        xs, ys = self._start_fit(X, Y)
        outputs = np.concatenate([self.normalise_output(y) for y in ys])
        _, labels = fit_kmeans(outputs, self.n_output_clusters, self.random_state)
        self.output_centroids_, self.output_cluster_variances_ = cluster_moments(
            np.concatenate(ys), labels, self.n_output_clusters
        )
        self._fit_input_codebook(xs)
        trainer = pycrfsuite.Trainer(verbose=False)
        trainer.select("lbfgs", "crf1d")
        trainer.set_params(
            {
                "c1": float(self.l1_penalty),
                "c2": float(self.l2_penalty),
                "max_iterations": int(self.max_iterations),
                "feature.possible_transitions": True,
            }
        )
        start = 0
        for x in xs:
            n = x.shape[0]
            trainer.append(self._sequence_features(x), [str(k) for k in labels[start : start + n]])
            start += n
        with tempfile.TemporaryDirectory(prefix="gesture_crf_") as tmp:
            path = Path(tmp) / "model.crfsuite"
            trainer.train(str(path))
            self.crf_model_ = np.frombuffer(path.read_bytes(), dtype=np.uint8).copy()
        self._after_restore()
        return self

    def _after_restore(self) -> None:
        tagger = pycrfsuite.Tagger()
        # crfsuite reads the model from this buffer for the tagger's lifetime: keep it referenced
        self._model_bytes = self.crf_model_.tobytes()
        try:
            tagger.open_inmemory(self._model_bytes)
        except (ValueError, OSError) as error:
            raise ValueError(f"crf_model_ is not a valid crfsuite model ({error})") from error
        self._tagger = tagger

    def predict_labels(self, X: ArrayLike) -> NDArray[np.int64]:
        """Viterbi output-cluster labels (T,) for one prosody sequence (T, 3)."""
        x = self._check_predict_input(X)
        return np.array([int(label) for label in self._tagger.tag(self._sequence_features(x))], dtype=np.int64)

    def predict(self, X: ArrayLike, mode: str = "viterbi", output: str = "state_mean") -> FloatArray:
        """Motion parameters (T, 5): the centroid of each predicted output cluster.

        Same signature as the HMMs' ``predict``; a CRF decodes offline only (``mode="viterbi"``)
        and emits the predicted cluster's centroid (``output="state_mean"``).
        """
        if mode != "viterbi" or output != "state_mean":
            raise ValueError(
                f"{type(self).__name__} supports only mode='viterbi', output='state_mean' (offline decoding); "
                f"got mode={mode!r}, output={output!r}"
            )
        return np.asarray(self.output_centroids_[self.predict_labels(X)], dtype=float)


class DiscreteCRF(_CRFBase):
    """CRF with discrete features f_ij and f_io over per-step input clusters (section 5.3)."""

    _fitted_array_names = (*_CRFBase._fitted_array_names, "input_centroids_")

    def __init__(
        self,
        n_output_clusters: int = 32,
        n_input_clusters: int = 64,
        input_context: int = 3,
        l1_penalty: float = 0.0,
        l2_penalty: float = 1.0,
        max_iterations: int = 100,
        random_state: int | None = 0,
    ) -> None:
        self.n_input_clusters = n_input_clusters
        super().__init__(n_output_clusters, input_context, l1_penalty, l2_penalty, max_iterations, random_state)

    def expected_array_shapes(self) -> dict[str, tuple[int, ...]]:
        return {**super().expected_array_shapes(), "input_centroids_": (int(self.n_input_clusters), N_INPUT)}

    def _fit_input_codebook(self, xs: list[FloatArray]) -> None:
        inputs = np.concatenate([self.normalise_input(x) for x in xs])
        self.input_centroids_, _ = fit_kmeans(inputs, self.n_input_clusters, self.random_state)

    def _sequence_features(self, x: FloatArray) -> list[ItemFeatures]:
        symbols = nearest_cluster(self.input_centroids_, self.normalise_input(x)).astype(float)[:, None]
        window = stack_context(symbols, check_context(self.input_context)).astype(int)
        return [{"bias": 1.0, **{f"lag{k}={o}": 1.0 for k, o in enumerate(row)}} for row in window]


class ContinuousCRF(_CRFBase):
    """CRF with continuous features x_p and x_p x_q of the stacked context (section 5.3).

    Hyper-parameters: those of the shared base (no input codebook).
    """

    def _sequence_features(self, x: FloatArray) -> list[ItemFeatures]:
        contexts = self.input_contexts(x)
        d = contexts.shape[1]
        pairs = [(p, q) for p in range(d) for q in range(p, d)]
        items = []
        for z in contexts:
            features: ItemFeatures = {"bias": 1.0}
            features.update({f"x{p}": float(z[p]) for p in range(d)})
            features.update({f"x{p}*x{q}": float(z[p] * z[q]) for p, q in pairs})
            items.append(features)
        return items
