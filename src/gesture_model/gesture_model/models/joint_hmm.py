"""Continuous jointly-trained HMM (Levine 2009, section 5.2, Figure 5.1).

One Gaussian HMM (hmmlearn ``GaussianHMM``) is trained by EM on the concatenated observation
``(y_t, x_context_t)``: normalised motion parameters followed by the stacked normalised input
context. Its state Gaussians factor into the output block (the state's output mean/variance)
and the input block, whose marginal ``N(x; mu_x, Sigma_xx)`` is the input observation model
P(x_t | q_t) used at synthesis.

Covariances are full by default: the context lags are strongly correlated (see
:mod:`gesture_model.models.remapped_hmm`), and a full joint Gaussian is what the report's joint
model over ``(y, x)^T`` describes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from gesture_model.features import N_OUTPUT
from gesture_model.models.base import GaussianInputModel


class JointGaussianHMM(GaussianInputModel):
    """Continuous jointly-trained HMM; ``entropic_prior=True`` gives the entropic variant (section 6.3).

    Hyper-parameters: those of :class:`GaussianInputModel` (full covariances by default).
    """

    def fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> JointGaussianHMM:
        """Train on lists of prosody (T_k, 3) and motion-parameter (T_k, 5) sequences."""
        xs, ys = self._start_fit(X, Y)
        joint = np.concatenate(
            [np.hstack([self.normalise_output(y), self.input_contexts(x)]) for x, y in zip(xs, ys, strict=True)]
        )
        hmm, _ = self._fit_gaussian_hmm(joint, [y.shape[0] for y in ys])
        covars = np.array(hmm.covars_)
        means = np.array(hmm.means_)
        self.output_means_ = self.denormalise_output(means[:, :N_OUTPUT])
        self.output_variances_ = np.diagonal(covars[:, :N_OUTPUT, :N_OUTPUT], axis1=1, axis2=2) * self.output_scale_**2
        self.input_means_ = means[:, N_OUTPUT:]
        self.input_covars_ = covars[:, N_OUTPUT:, N_OUTPUT:]
        self._input_density = None
        return self
