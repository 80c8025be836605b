"""Continuous remapped HMM (Levine 2009, section 5.2; Brand 1999, "voice puppetry").

Training has two stages:

1. a Gaussian-output HMM (hmmlearn ``GaussianHMM``) is trained by EM on the normalised motion
   parameters y alone, so the hidden states capture the structure of the gesture signal;
2. the states are *remapped* onto the input: with the state posteriors gamma_t(i) of the
   training data, the input observation model P(x_t | q_t = i) is the posterior-weighted
   Gaussian of the stacked input context ``(x_t, x_{t-1}, ..., x_{t-c_x+1})`` (sections 5.1,
   5.2), regularised towards the pooled covariance (``input_pseudo_count``) plus a variance floor.

At synthesis the input model replaces the output model in the forward/Viterbi recursions and
each selected state emits its output mean (see :mod:`gesture_model.inference`).

Covariances: the output HMM uses diagonal covariances by default (5 correlated log-parameters x
48 states would need 720 covariance entries from 12 minutes of data; extra states absorb the
correlation instead). The input model uses full covariances, because the lags of one context
window are strongly correlated and a diagonal model would count the same evidence c_x times.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from gesture_model.models.base import GaussianInputModel, weighted_gaussians


class RemappedGaussianHMM(GaussianInputModel):
    """Continuous remapped HMM; ``entropic_prior=True`` gives the entropic variant (section 6.3).

    Fitted attributes: ``startprob_`` (state prior P(Q_i), section 5.4), ``transmat_``,
    ``output_means_``/``output_variances_`` (original units), ``input_means_``/``input_covars_``
    (normalised context units), and the normalisation ``input_mean_``, ``input_scale_``,
    ``output_mean_``, ``output_scale_``.
    """

    def __init__(
        self,
        n_states: int = 48,
        input_context: int = 3,
        covariance_type: str = "diag",
        n_iter: int = 40,
        tol: float = 1e-2,
        min_covar: float = 1e-3,
        covariance_pseudo_count: float = 1.0,
        input_pseudo_count: float = 5.0,
        input_min_variance: float = 1e-3,
        entropic_prior: bool = False,
        entropic_weight: float = 1.0,
        random_state: int | None = 0,
    ) -> None:
        self.input_pseudo_count = input_pseudo_count
        self.input_min_variance = input_min_variance
        super().__init__(n_states, input_context, covariance_type, n_iter, tol, min_covar, covariance_pseudo_count,
                         entropic_prior, entropic_weight, random_state)

    def fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> RemappedGaussianHMM:
        """Train on lists of prosody (T_k, 3) and motion-parameter (T_k, 5) sequences."""
        xs, ys = self._start_fit(X, Y)
        outputs = np.concatenate([self.normalise_output(y) for y in ys])
        contexts = np.concatenate([self.input_contexts(x) for x in xs])
        hmm, posteriors = self._fit_gaussian_hmm(outputs, [y.shape[0] for y in ys])
        variances = np.diagonal(hmm.covars_, axis1=1, axis2=2)
        self.output_means_ = self.denormalise_output(hmm.means_)
        self.output_variances_ = variances * self.output_scale_**2
        # remapping: P(x_t | q_t) from the posteriors of the output-trained states
        self.input_means_, self.input_covars_ = weighted_gaussians(
            contexts, posteriors, self.input_pseudo_count, self.input_min_variance
        )
        self._input_density = None
        return self
