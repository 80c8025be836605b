"""Viterbi, online alpha/gamma/hybrid selection and horizon prediction (Levine 2009, section 5.5)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.special import logsumexp

from gesture_model.context import ContextBuffer, stack_context
from gesture_model.inference import OnlineDecoder, decode_states, horizon_moments, synthesize, viterbi
from gesture_model.models import RemappedGaussianHMM


def hand_model(
    transmat: np.ndarray, input_means: np.ndarray, input_context: int = 1, spread: float = 1.0
) -> RemappedGaussianHMM:
    """A remapped HMM with hand-set parameters in unnormalised units (scale 1, mean 0)."""
    n = transmat.shape[0]
    d = 3 * input_context
    model = RemappedGaussianHMM(n_states=n, input_context=input_context)
    stationary = np.linalg.matrix_power(transmat, 200)[0]
    model.restore_arrays(
        {
            "input_mean_": np.zeros(3),
            "input_scale_": np.ones(3),
            "output_mean_": np.zeros(5),
            "output_scale_": np.ones(5),
            "startprob_": stationary,
            "transmat_": transmat,
            "output_means_": np.outer(np.arange(n, dtype=float), np.ones(5)) * 10.0,
            "output_variances_": np.ones((n, 5)),
            "input_means_": input_means,
            "input_covars_": np.broadcast_to(spread * np.eye(d), (n, d, d)).copy(),
        }
    )
    return model


@pytest.fixture
def three_state_model() -> RemappedGaussianHMM:
    transmat = np.array([[0.8, 0.15, 0.05], [0.1, 0.7, 0.2], [0.25, 0.05, 0.7]])
    means = np.array([[-2.0, 0.0, 0.0], [0.0, 1.5, 0.0], [2.0, -1.0, 1.0]])
    return hand_model(transmat, means, spread=1.5)


def sample_inputs(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(scale=1.8, size=(n, 3))


def test_viterbi_matches_exhaustive_search() -> None:
    rng = np.random.default_rng(4)
    start = rng.dirichlet(np.ones(3))
    trans = rng.dirichlet(np.ones(3), size=3)
    loglik = rng.normal(size=(6, 3))
    best, best_path = -np.inf, None
    for path in itertools.product(range(3), repeat=6):
        score = np.log(start[path[0]]) + loglik[0, path[0]]
        score += sum(np.log(trans[a, b]) + loglik[t + 1, b] for t, (a, b) in enumerate(itertools.pairwise(path)))
        if score > best:
            best, best_path = score, path
    path, log_prob = viterbi(start, trans, loglik)
    assert tuple(path.tolist()) == best_path
    assert log_prob == pytest.approx(best)


def test_viterbi_respects_forbidden_transitions() -> None:
    trans = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    loglik = np.log(np.array([[0.9, 0.05, 0.05], [0.05, 0.05, 0.9], [0.9, 0.05, 0.05]]))
    path, _ = viterbi(np.array([1.0, 0.0, 0.0]), trans, loglik)
    assert all(trans[a, b] > 0 for a, b in itertools.pairwise(path))


def test_online_alpha_equals_the_forward_algorithm(three_state_model: RemappedGaussianHMM) -> None:
    x = sample_inputs(40)
    loglik = three_state_model.input_log_likelihood(three_state_model.input_contexts(x))
    log_alpha = np.log(three_state_model.startprob_) + loglik[0]
    decoder = OnlineDecoder(three_state_model, mode="alpha")
    for t in range(x.shape[0]):
        if t > 0:
            log_alpha = logsumexp(log_alpha[:, None] + np.log(three_state_model.transmat_), axis=0) + loglik[t]
        result = decoder.step(x[t])
        expected = np.exp(log_alpha - logsumexp(log_alpha))
        np.testing.assert_allclose(result.state_probs, expected, atol=1e-10)
        assert result.state == int(np.argmax(expected))
        np.testing.assert_allclose(result.output, three_state_model.output_means_[result.state])


def test_gamma_conditions_on_the_selected_state(three_state_model: RemappedGaussianHMM) -> None:
    x = sample_inputs(10, seed=1)
    loglik = three_state_model.input_log_likelihood(three_state_model.input_contexts(x))
    decoder = OnlineDecoder(three_state_model, mode="gamma")
    previous = None
    for t in range(x.shape[0]):
        result = decoder.step(x[t])
        prior = three_state_model.startprob_ if previous is None else three_state_model.transmat_[previous]
        expected = prior * np.exp(loglik[t])
        np.testing.assert_allclose(result.state_probs, expected / expected.sum(), atol=1e-10)
        previous = result.state


def test_hybrid_is_the_normalised_product(three_state_model: RemappedGaussianHMM) -> None:
    x = sample_inputs(12, seed=2)
    loglik = three_state_model.input_log_likelihood(three_state_model.input_contexts(x))
    decoder = OnlineDecoder(three_state_model, mode="alpha_gamma")
    previous = None
    for t in range(x.shape[0]):
        result = decoder.step(x[t])
        prior = three_state_model.startprob_ if previous is None else three_state_model.transmat_[previous]
        gamma = prior * np.exp(loglik[t])
        gamma /= gamma.sum()
        product = result.forward_probs * gamma
        np.testing.assert_allclose(result.state_probs, product / product.sum(), atol=1e-10)
        previous = result.state


def test_posterior_mean_output(three_state_model: RemappedGaussianHMM) -> None:
    decoder = OnlineDecoder(three_state_model, mode="alpha", output="posterior_mean")
    result = decoder.step([0.3, 0.2, -0.1])
    np.testing.assert_allclose(result.output, result.state_probs @ three_state_model.output_means_)


def test_offline_online_modes_match_step_by_step(three_state_model: RemappedGaussianHMM) -> None:
    x = sample_inputs(25, seed=3)
    states, _ = decode_states(three_state_model, x, mode="alpha_gamma")
    decoder = OnlineDecoder(three_state_model, mode="alpha_gamma")
    assert states.tolist() == [decoder.step(x_t).state for x_t in x]
    y = synthesize(three_state_model, x, mode="viterbi")
    np.testing.assert_allclose(y, three_state_model.output_means_[decode_states(three_state_model, x)[0]])


def test_horizon_mixture_moments_by_hand() -> None:
    transmat = np.array([[0.9, 0.1], [0.2, 0.8]])
    means = np.array([[0.0] * 5, [10.0] * 5])
    horizon = horizon_moments(np.array([1.0, 0.0]), transmat, means, np.ones((2, 5)), 2)
    np.testing.assert_allclose(horizon.state_probs[0], [0.9, 0.1])
    np.testing.assert_allclose(horizon.means[0], 1.0)
    np.testing.assert_allclose(horizon.variances[0], 0.9 * 1.0 + 0.1 * 101.0 - 1.0)
    np.testing.assert_allclose(horizon.state_probs[1], [0.83, 0.17])


def test_horizon_converges_to_the_stationary_distribution(three_state_model: RemappedGaussianHMM) -> None:
    decoder = OnlineDecoder(three_state_model, mode="alpha")
    decoder.step([2.0, -1.0, 1.0])
    horizon = decoder.predict_horizon(300)
    assert horizon.means.shape == (300, 5) and horizon.variances.shape == (300, 5)
    np.testing.assert_allclose(horizon.state_probs[-1], three_state_model.startprob_, atol=1e-8)
    assert np.all(horizon.variances >= 0)
    # one step ahead differs from the long-run mean: the horizon uses the current belief
    assert not np.allclose(horizon.means[0], horizon.means[-1], atol=0.1)


def test_impossible_input_restarts_from_the_prior() -> None:
    model = hand_model(np.eye(2), np.array([[0.0, 0.0, 0.0], [1e4, 0.0, 0.0]]), spread=1.0)
    decoder = OnlineDecoder(model, mode="alpha")
    assert decoder.step([0.0, 0.0, 0.0]).state == 0
    result = decoder.step([1e4, 0.0, 0.0])  # state 0 cannot leave itself; x is impossible there
    assert result.state == 1
    assert np.all(np.isfinite(result.state_probs))


def test_long_stream_stays_normalised(three_state_model: RemappedGaussianHMM) -> None:
    decoder = OnlineDecoder(three_state_model, mode="alpha_gamma")
    for x_t in sample_inputs(3000, seed=5) * 3:
        result = decoder.step(x_t)
    assert result.state_probs.sum() == pytest.approx(1.0)
    assert decoder.steps == 3000


@pytest.mark.parametrize("bad", [[np.nan, 0.0, 1.0], [0.0, 1.0], [np.inf, 0.0, 0.0]])
def test_step_rejects_bad_input_without_changing_state(three_state_model: RemappedGaussianHMM, bad: list) -> None:
    decoder = OnlineDecoder(three_state_model)
    decoder.step([0.0, 0.0, 0.0])
    before = decoder.state_probs.copy()
    with pytest.raises(ValueError, match="3 finite prosody values"):
        decoder.step(bad)
    assert decoder.steps == 1
    np.testing.assert_array_equal(decoder.state_probs, before)


def test_invalid_mode_and_output_are_named(three_state_model: RemappedGaussianHMM) -> None:
    with pytest.raises(ValueError, match="inference mode"):
        OnlineDecoder(three_state_model, mode="viterbi")
    with pytest.raises(ValueError, match="output"):
        OnlineDecoder(three_state_model, output="median")


@pytest.mark.parametrize("context", [1, 2, 3, 5])
def test_context_buffer_equals_offline_stacking(context: int) -> None:
    x = sample_inputs(9, seed=context)
    buffer = ContextBuffer(3, context)
    online = np.array([buffer.push(x_t).copy() for x_t in x])
    np.testing.assert_array_equal(online, stack_context(x, context))
    np.testing.assert_array_equal(online[0], np.tile(x[0], context))  # start padded with x_0
    if context > 1:
        np.testing.assert_array_equal(online[4, 3:6], x[3])  # second slot is x_{t-1}


def test_reset_starts_a_new_stream(three_state_model: RemappedGaussianHMM) -> None:
    decoder = OnlineDecoder(three_state_model)
    first = decoder.step([2.0, -1.0, 1.0]).state_probs.copy()
    decoder.step([-2.0, 0.0, 0.0])
    decoder.reset()
    np.testing.assert_allclose(decoder.step([2.0, -1.0, 1.0]).state_probs, first)


@pytest.mark.parametrize("mode", ["alpha", "gamma", "alpha_gamma"])
def test_a_copy_decodes_on_alone_and_leaves_the_original_as_it_was(three_state_model: RemappedGaussianHMM,
                                                                   mode: str) -> None:
    """The synthesizer's look-ahead (OnlineSynthesizer.horizon) steps a copy: it must continue exactly as
    the original would, and the original must not move."""
    inputs = sample_inputs(12, seed=4)
    decoder = OnlineDecoder(three_state_model, mode=mode)
    for x in inputs[:5]:
        decoder.step(x)
    before = (decoder.forward_probs.copy(), decoder.state_probs.copy(), decoder.state, decoder.steps)
    twin = decoder.copy()
    copied = [twin.step(x) for x in inputs[5:]]
    assert (decoder.forward_probs.tolist(), decoder.state_probs.tolist(), decoder.state, decoder.steps) == (
        before[0].tolist(), before[1].tolist(), before[2], before[3])
    original = [decoder.step(x) for x in inputs[5:]]
    for a, b in zip(copied, original, strict=True):
        assert np.array_equal(a.state_probs, b.state_probs) and a.state == b.state


def test_step_without_input_uses_the_transition_model_only(three_state_model: RemappedGaussianHMM) -> None:
    decoder = OnlineDecoder(three_state_model, mode="alpha")
    first = decoder.step([2.0, -1.0, 1.0]).state_probs.copy()
    result = decoder.step_without_input()
    np.testing.assert_allclose(result.state_probs, first @ three_state_model.transmat_)
    for _ in range(300):
        result = decoder.step_without_input()
    np.testing.assert_allclose(result.state_probs, three_state_model.startprob_, atol=1e-8)
    gamma = OnlineDecoder(three_state_model, mode="gamma")
    selected = gamma.step([2.0, -1.0, 1.0]).state
    np.testing.assert_allclose(gamma.step_without_input().state_probs, three_state_model.transmat_[selected])


def test_horizon_read_as_the_most_probable_states_output() -> None:
    transmat = np.array([[0.9, 0.1], [0.2, 0.8]])
    means = np.array([[0.0] * 5, [10.0] * 5])
    variances = np.array([[1.0] * 5, [4.0] * 5])
    horizon = horizon_moments(np.array([0.3, 0.7]), transmat, means, variances, 3, output="state_mean")
    # p_1 = (0.41, 0.59): state 1; p_2 = (0.487, 0.513): state 1; p_3 = (0.5409, 0.4591): state 0
    np.testing.assert_allclose(horizon.means[:, 0], [10.0, 10.0, 0.0])
    np.testing.assert_allclose(horizon.variances[:, 0], [4.0, 4.0, 1.0])
    mixture = horizon_moments(np.array([0.3, 0.7]), transmat, means, variances, 3)
    np.testing.assert_allclose(mixture.means[0], 5.9)  # the default: the expectation over states
    with pytest.raises(ValueError, match="output must be one of"):
        horizon_moments(np.array([0.3, 0.7]), transmat, means, variances, 3, output="median")


def test_decoder_horizon_defaults_to_the_expectation_over_states(three_state_model: RemappedGaussianHMM) -> None:
    from gesture_model.inference import DEFAULT_ONLINE_OUTPUT

    decoder = OnlineDecoder(three_state_model, mode="alpha")
    decoder.step([2.0, -1.0, 1.0])
    p = decoder.state_probs @ three_state_model.transmat_
    assert DEFAULT_ONLINE_OUTPUT == "posterior_mean"
    np.testing.assert_allclose(decoder.predict_horizon(1).means[0], p @ three_state_model.output_means_)
    np.testing.assert_allclose(decoder.predict_horizon(1, output="state_mean").means[0],
                               three_state_model.output_means_[np.argmax(p)])
