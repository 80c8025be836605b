"""The probabilistic gesture-speech models of Levine (2009), chapter 5.

=============================  ==========================================  ==========
class                          model                                        section
=============================  ==========================================  ==========
RemappedGaussianHMM            continuous remapped HMM (Brand 1999)         5.2
JointGaussianHMM               continuous jointly-trained HMM               5.2
DiscreteRemappedHMM            discrete remapped HMM (clustered x, y)       5.2
DiscreteJointHMM               discrete jointly-trained HMM                 5.2
DiscreteCRF                    CRF with features f_ij, f_io                 5.3
ContinuousCRF                  CRF with features f_ij, f_ip, f_ipq          5.3
(entropic_prior=True)          entropic-prior variants of the HMMs          5.4, 6.3
=============================  ==========================================  ==========

Data: lists of aligned sequences on the 3 steps/s grid, prosody ``x`` (T, 3) = (F0, dF0/dt, I)
and motion parameters ``y`` (T, 5) = (T, V, D, A, C); NaN is rejected (fill unvoiced steps first).

Example::

    model = RemappedGaussianHMM(n_states=48, input_context=3).fit(x_train, y_train)
    y_offline = model.predict(x_test)                      # Viterbi (section 5.5)
    y_online = model.predict(x_test, mode="alpha")         # argmax alpha_t, step by step
    decoder = gesture_model.inference.OnlineDecoder(model, mode="alpha")
    step = decoder.step(x_t)                               # state_probs, state, output
    horizon = decoder.predict_horizon(9)                   # means, variances (9, 5)
    gesture_model.model_io.save_model(model, "model.npz", corpus_hash=...)
"""

from gesture_model.features import INPUT_FEATURES, OUTPUT_FEATURES
from gesture_model.models.base import GestureModel, LatentStateModel, NotFittedError
from gesture_model.models.crf import ContinuousCRF, DiscreteCRF
from gesture_model.models.discrete_hmm import DiscreteJointHMM, DiscreteRemappedHMM
from gesture_model.models.joint_hmm import JointGaussianHMM
from gesture_model.models.remapped_hmm import RemappedGaussianHMM

__all__ = [
    "INPUT_FEATURES",
    "OUTPUT_FEATURES",
    "ContinuousCRF",
    "DiscreteCRF",
    "DiscreteJointHMM",
    "DiscreteRemappedHMM",
    "GestureModel",
    "JointGaussianHMM",
    "LatentStateModel",
    "NotFittedError",
    "RemappedGaussianHMM",
]
