"""The eight chapter-5 model variants on data from a known joint HMM (hidden state drives y and x)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gesture_model.models import (
    ContinuousCRF,
    DiscreteCRF,
    DiscreteJointHMM,
    DiscreteRemappedHMM,
    GestureModel,
    JointGaussianHMM,
    NotFittedError,
    RemappedGaussianHMM,
)
from gesture_model.models.discrete_hmm import ProductCategoricalHMM
from gesture_model.models.synthetic_hmm import GroundTruthHMM

GROUND_TRUTH = GroundTruthHMM.random(5, seed=3)
SMALL = {"n_states": 6}
SMALL_DISCRETE = {"n_states": 6, "n_output_clusters": 8, "n_input_clusters": 12}
VARIANTS: dict[str, tuple[type[GestureModel], dict]] = {
    "remapped": (RemappedGaussianHMM, SMALL),
    "entropic_remapped": (RemappedGaussianHMM, {**SMALL, "entropic_prior": True}),
    "joint": (JointGaussianHMM, SMALL),
    "entropic_joint": (JointGaussianHMM, {**SMALL, "entropic_prior": True}),
    "discrete_remapped": (DiscreteRemappedHMM, SMALL_DISCRETE),
    "discrete_joint": (DiscreteJointHMM, SMALL_DISCRETE),
    "discrete_crf": (DiscreteCRF, {"n_output_clusters": 8, "n_input_clusters": 12}),
    "continuous_crf": (ContinuousCRF, {"n_output_clusters": 8}),
}


@pytest.fixture(scope="module")
def data() -> dict[str, list[np.ndarray]]:
    x_train, y_train, _ = GROUND_TRUTH.sample(8, 150, seed=11)
    x_test, y_test, _ = GROUND_TRUTH.sample(3, 150, seed=12)
    return {"x_train": x_train, "y_train": y_train, "x_test": x_test, "y_test": y_test}


def mean_correlation(model: GestureModel, xs: list[np.ndarray], ys: list[np.ndarray], **kwargs: str) -> np.ndarray:
    """Per-parameter Pearson correlation of predictions with the truth, pooled over sequences."""
    predicted = np.vstack([model.predict(x, **kwargs) for x in xs])
    truth = np.vstack(ys)
    return np.array([np.corrcoef(predicted[:, k], truth[:, k])[0, 1] for k in range(5)])


@pytest.mark.parametrize("name", list(VARIANTS))
def test_every_variant_recovers_the_coupling(name: str, data: dict) -> None:
    cls, params = VARIANTS[name]
    model = cls(**params).fit(data["x_train"], data["y_train"])
    prediction = model.predict(data["x_test"][0])
    assert prediction.shape == (150, 5) and np.all(np.isfinite(prediction))
    correlation = mean_correlation(model, data["x_test"], data["y_test"])
    assert correlation.min() > 0.35, correlation
    assert correlation.mean() > 0.6, correlation


def test_remapped_hmm_beats_the_shuffled_input_control(data: dict) -> None:
    """Inputs paired with the wrong utterance carry no information; the real pairing must."""
    model = RemappedGaussianHMM(**SMALL).fit(data["x_train"], data["y_train"])
    shuffled_inputs = data["x_train"][1:] + data["x_train"][:1]
    control = RemappedGaussianHMM(**SMALL).fit(shuffled_inputs, data["y_train"])
    real = mean_correlation(model, data["x_test"], data["y_test"])
    shuffled = mean_correlation(control, data["x_test"], data["y_test"])
    assert np.all(real - shuffled > 0.3), (real, shuffled)
    assert np.all(np.abs(shuffled) < 0.45), shuffled


def test_online_alpha_is_close_to_offline_viterbi(data: dict) -> None:
    model = RemappedGaussianHMM(**SMALL).fit(data["x_train"], data["y_train"])
    agreement = np.mean(
        [np.mean(model.predict_states(x, "alpha") == model.predict_states(x, "viterbi")) for x in data["x_test"]]
    )
    assert agreement > 0.8
    offline = mean_correlation(model, data["x_test"], data["y_test"])
    online = mean_correlation(model, data["x_test"], data["y_test"], mode="alpha")
    assert np.all(online > offline - 0.1), (online, offline)


def test_state_prior_is_occupancy_not_first_state(data: dict) -> None:
    """Section 5.4: every training sequence starts in state 0, yet P(Q_i) is spread over states."""
    always_first = dataclasses.replace(GROUND_TRUTH, startprob=np.eye(GROUND_TRUTH.n_states)[0])
    xs, ys, _ = always_first.sample(8, 150, seed=5)
    model = RemappedGaussianHMM(**SMALL).fit(xs, ys)
    stationary = np.linalg.matrix_power(model.transmat_, 500)[0]
    np.testing.assert_allclose(model.startprob_, stationary, atol=0.05)
    assert model.startprob_.max() < 0.5


@pytest.mark.parametrize("context", [1, 2, 5])
def test_input_context_sets_the_observation_size(context: int, data: dict) -> None:
    model = RemappedGaussianHMM(n_states=4, input_context=context, n_iter=5)
    model.fit(data["x_train"][:3], data["y_train"][:3])
    assert model.input_means_.shape == (4, 3 * context)
    assert model.input_covars_.shape == (4, 3 * context, 3 * context)
    assert np.all(np.linalg.eigvalsh(model.input_covars_) > 0)


def test_normalisation_is_stored(data: dict) -> None:
    model = DiscreteRemappedHMM(**SMALL_DISCRETE).fit(data["x_train"], data["y_train"])
    stacked = np.vstack(data["x_train"])
    np.testing.assert_allclose(model.input_mean_, stacked.mean(axis=0))
    np.testing.assert_allclose(model.input_scale_, stacked.std(axis=0))
    np.testing.assert_allclose(model.output_mean_, np.vstack(data["y_train"]).mean(axis=0))


def test_crf_predictions_are_output_centroids(data: dict) -> None:
    model = DiscreteCRF(n_output_clusters=8, n_input_clusters=12).fit(data["x_train"], data["y_train"])
    prediction = model.predict(data["x_test"][0])
    distances = np.abs(prediction[:, None, :] - model.output_centroids_[None, :, :]).sum(axis=2)
    assert np.all(distances.min(axis=1) < 1e-12)


def test_crf_is_offline_only(data: dict) -> None:
    model = ContinuousCRF(n_output_clusters=4, max_iterations=5).fit(data["x_train"][:2], data["y_train"][:2])
    with pytest.raises(ValueError, match="supports only mode='viterbi'"):
        model.predict(data["x_test"][0], mode="alpha")


def test_product_emission_em_does_not_decrease_likelihood() -> None:
    rng = np.random.default_rng(0)
    states = np.repeat(rng.integers(0, 3, size=80), 4)
    output_symbols = states * 2 + rng.integers(0, 2, states.size)
    input_symbols = states + 3 * rng.integers(0, 2, states.size)
    symbols = np.column_stack([output_symbols, input_symbols])
    hmm = ProductCategoricalHMM(3, 6, 6, random_state=0, n_iter=25, tol=-np.inf).fit(symbols)
    history = np.array(hmm.monitor_.history)
    assert np.all(np.diff(history) > -1e-6)
    np.testing.assert_allclose(hmm.output_emission_.sum(axis=1), 1.0)
    np.testing.assert_allclose(hmm.input_emission_.sum(axis=1), 1.0)


@pytest.mark.parametrize("cls", [RemappedGaussianHMM, DiscreteJointHMM, ContinuousCRF])
def test_nan_input_is_rejected_with_its_location(cls: type[GestureModel], data: dict) -> None:
    xs = [x.copy() for x in data["x_train"]]
    xs[2][7, 0] = np.nan
    with pytest.raises(ValueError, match=r"X\[2\]: contains NaN at step 7 \(feature F0\)"):
        cls().fit(xs, data["y_train"])


def test_nan_at_prediction_is_rejected(data: dict) -> None:
    model = RemappedGaussianHMM(n_states=3, n_iter=3).fit(data["x_train"][:2], data["y_train"][:2])
    x = data["x_test"][0].copy()
    x[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"step 4 \(feature intensity\)"):
        model.predict(x)


def test_malformed_training_data_is_named(data: dict) -> None:
    x, y = data["x_train"], data["y_train"]
    with pytest.raises(ValueError, match="sequence 1: X has 150 steps but Y has 149"):
        RemappedGaussianHMM().fit(x[:2], [y[0], y[1][:-1]])
    with pytest.raises(ValueError, match=r"expected shape \(T, 5\)"):
        RemappedGaussianHMM().fit(x[:1], [y[0][:, :4]])
    with pytest.raises(ValueError, match="X has 2 sequences but Y has 1"):
        JointGaussianHMM().fit(x[:2], y[:1])
    with pytest.raises(TypeError, match="list"):
        RemappedGaussianHMM().fit(x[0], y[0])
    with pytest.raises(ValueError, match=r"c_x must be an integer in 1\.\.5"):
        RemappedGaussianHMM(input_context=6).fit(x, y)
    with pytest.raises(ValueError, match="fewer than n_states"):
        RemappedGaussianHMM(n_states=48).fit([x[0][:20]], [y[0][:20]])


def test_unfitted_model_says_so() -> None:
    with pytest.raises(NotFittedError, match="not fitted"):
        RemappedGaussianHMM().predict(np.zeros((4, 3)))


def test_unvisited_state_gets_a_usable_transition_row() -> None:
    model = RemappedGaussianHMM(n_states=3)
    model._set_transitions(np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(model.transmat_.sum(axis=1), 1.0)
    np.testing.assert_allclose(model.transmat_[1], 1.0 / 3.0)
    np.testing.assert_allclose(model.transmat_[0], [0.5, 0.5, 0.0])


def test_em_falls_back_to_log_space_when_the_scaled_pass_underflows() -> None:
    from hmmlearn.hmm import GaussianHMM

    from gesture_model.models.hmm_backends import em_progress, fit_in_log_space_if_needed

    rng = np.random.default_rng(0)
    data = np.concatenate([rng.normal(0, 1, 100), rng.normal(5, 1, 100)])
    data[40] = 10000.0  # one step far from both states: the scaled forward pass underflows on it
    hmm = GaussianHMM(2, n_iter=5, init_params="", implementation="scaling")
    hmm.startprob_ = np.array([0.0, 1.0])
    hmm.transmat_ = np.array([[0.4, 0.6], [0.6, 0.4]])
    hmm.means_ = np.array([[0.0], [5.0]])
    hmm.covars_ = np.array([[1.0], [1.0]])
    reported: list[tuple[int, float]] = []
    with em_progress(lambda iteration, log_likelihood: reported.append((iteration, log_likelihood))):
        assert fit_in_log_space_if_needed(hmm, data[:, None], [data.size]) == "log"
    assert np.isfinite(hmm.means_).all() and hmm.implementation == "log"
    assert [i for i, _ in reported] == list(range(1, len(reported) + 1)) and len(reported) >= 1
    assert all(np.isfinite(value) for _, value in reported)
