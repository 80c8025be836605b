"""OnlineSynthesizer: the decoder sees exactly the offline x, horizons react to syllables, silence decays to rest."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesture_model.inference import OnlineDecoder, horizon_moments
from gesture_model.models import RemappedGaussianHMM
from gesture_model.models.synthetic_hmm import GroundTruthHMM
from gesture_model.online_grid import OnlineGrid, Syllable
from gesture_model.online_synthesis import OnlineSynthesizer, mixture_moments
from gesture_model.time_grid import SyllableTable, common_grid, prosody_on_grid

FLOOR_DB = 40.0


@pytest.fixture(scope="module")
def model() -> RemappedGaussianHMM:
    xs, ys, _ = GroundTruthHMM.random(4, seed=0).sample(3, 200, seed=1)
    return RemappedGaussianHMM(n_states=4, input_context=2, n_iter=10).fit(xs, ys)


def synthesizer(model: RemappedGaussianHMM, mode: str = "alpha", horizon: int = 6,
                silence_timeout_s: float = 1.0) -> OnlineSynthesizer:
    grid = OnlineGrid(FLOOR_DB, float(model.input_mean_[0]), lateness_s=0.8)
    return OnlineSynthesizer(model, grid, mode, horizon, silence_timeout_s=silence_timeout_s)


def speech(n: int, seed: int = 0, t0: float = 0.0) -> list[Syllable]:
    rng = np.random.default_rng(seed)
    out, t = [], t0
    for i in range(n):
        length = float(rng.uniform(0.15, 0.3))
        out.append(Syllable(t, t + length, float(rng.uniform(110, 220)), float(rng.normal(0, 100)),
                            float(rng.uniform(55, 75)), 1.0, seq=i))
        t += length + (0.8 if rng.random() < 0.15 else 0.0)
    return out


@pytest.mark.parametrize("mode", ["alpha", "gamma", "alpha_gamma"])
def test_decoder_state_matches_offline_decoding_of_the_offline_grid(model: RemappedGaussianHMM, mode: str) -> None:
    syllables = speech(40)
    synth = synthesizer(model, mode)
    for s in syllables:
        assert synth.add_syllable(s, now_s=s.end_s + 0.05).accepted
        synth.tick(s.end_s + 0.1)
    end = syllables[-1].end_s + 1.0
    synth.tick(end)
    table = SyllableTable(*(np.array([getattr(s, k) for s in syllables]) for k in (
        "start_s", "end_s", "mean_f0_hz", "mean_df0_dt_hz_per_s", "mean_intensity_db", "voiced_fraction")))
    x = prosody_on_grid(table, common_grid(end, end), FLOOR_DB).x[: synth.steps_decoded]
    offline = OnlineDecoder(model, mode=mode)
    for x_t in x:
        offline.step(x_t)
    assert synth.steps_decoded == len(x) > 30
    np.testing.assert_allclose(synth.decoder.forward_probs, offline.forward_probs, atol=1e-12)
    assert synth.decoder.state == offline.state


def test_new_syllable_refreshes_the_horizon_without_committing_the_partial_step(model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model)
    for s in speech(6):
        synth.add_syllable(s, s.end_s)
    start = synth.grid.latest_end_s + 0.2  # a pause, then a loud, high syllable inside the open step
    synth.tick(start)
    before = synth.horizon(start)
    steps, forward = synth.steps_decoded, synth.decoder.forward_probs.copy()
    assert synth.add_syllable(Syllable(start, start + 0.1, 400.0, 900.0, 90.0, 1.0, seq=99), start + 0.1).accepted
    after = synth.horizon(start + 0.1)
    assert after.n_observed == 1 and after.last_syllable_seq == 99
    assert after.first_step == before.first_step
    assert not np.allclose(after.means, before.means)
    # the heard part is not yet in the decoder: it is only committed when the step completes
    assert synth.steps_decoded == steps
    np.testing.assert_array_equal(synth.decoder.forward_probs, forward)
    np.testing.assert_array_equal(synth.horizon(start + 0.1).means, after.means)


def test_prediction_beyond_heard_steps_is_the_transition_model(model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model, horizon=5, silence_timeout_s=5.0)
    for s in speech(8):
        synth.add_syllable(s, s.end_s)
    now = synth.grid.latest_end_s + 1 / 3 + 0.81  # the open step's end + the allowance: no partial step
    synth.tick(now)
    prediction = synth.horizon(now)
    assert prediction.n_observed == 0 and not prediction.in_silence
    expected = horizon_moments(synth.decoder.state_probs, model.transmat_, model.output_means_,
                               model.output_variances_, 5)
    np.testing.assert_allclose(prediction.means, expected.means)
    np.testing.assert_allclose(prediction.stddevs, np.sqrt(expected.variances))
    assert prediction.first_step_start_s == pytest.approx(prediction.first_step / 3)


def test_silence_decays_toward_the_resting_state(model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model, horizon=9)
    syllables = speech(12)
    for s in syllables:
        synth.add_syllable(s, s.end_s)
    last = syllables[-1].end_s
    speaking = synth.horizon(last)
    assert not speaking.in_silence
    rest = synth.resting_output()
    distances = []
    for now in last + np.arange(1, 30) / 3:
        synth.tick(float(now))
        prediction = synth.horizon(float(now))
        distances.append(float(np.linalg.norm(prediction.means.mean(axis=0) - rest)))
    assert prediction.in_silence
    assert distances[-1] < 0.05 * max(distances[0], 1e-6) + 1e-6
    # silent steps reached the decoder as floor-intensity x
    assert synth.grid.next_step > math.floor(last * 3) + 20


def test_the_silence_begins_silence_timeout_s_after_the_last_syllable(model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model, silence_timeout_s=0.35)
    syllables = speech(6)
    for s in syllables:
        synth.add_syllable(s, s.end_s)
        assert synth.silence_starts_s() == pytest.approx(s.end_s + 0.35)
    onset = synth.silence_starts_s()
    assert not synth.horizon(onset - 1e-6).in_silence and synth.horizon(onset + 1e-6).in_silence


def test_with_voice_activity_the_silence_follows_the_voice_not_the_syllable_timeout(
        model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model, silence_timeout_s=0.35)
    first = Syllable(0.0, 0.2, 150.0, 0.0, 65.0, 1.0, seq=0)
    synth.add_syllable(first, 0.25)
    assert synth.set_voice_activity(True, 0.3) is False  # speaking: nothing changes
    # a long syllable being spoken, not yet published: the timeout alone would call it silence
    assert synth.horizon(0.2 + 0.35 + 0.2).in_silence is False
    # the voice stops: the silence begins at once, before the timeout, and the change is reported
    assert synth.set_voice_activity(False, 0.7) is True
    assert synth.horizon(0.7).in_silence
    # the voice comes back: speech again, without waiting for the syllable that is being spoken
    assert synth.set_voice_activity(True, 2.0) is True
    assert not synth.horizon(2.01).in_silence
    # a detector stuck on: a silence all the same once no syllable came for voice_timeout_s
    stuck = 2.0 + synth.voice_timeout_s
    assert synth.silence_starts_s() == pytest.approx(stuck)
    assert not synth.horizon(stuck - 1e-6).in_silence and synth.horizon(stuck + 1e-6).in_silence


def test_resting_state_is_the_models_response_to_sustained_silence(model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model)
    decoder = OnlineDecoder(model)
    for _ in range(300):
        result = decoder.step([float(model.input_mean_[0]), 0.0, FLOOR_DB])
    expected, _ = mixture_moments(result.state_probs, model.output_means_, model.output_variances_)
    np.testing.assert_allclose(synth.resting_output(), expected, atol=1e-9)


def test_clock_going_back_or_far_forward_restarts_the_stream(model: RemappedGaussianHMM) -> None:
    synth = synthesizer(model)
    for s in speech(10, t0=100.0):
        synth.add_syllable(s, s.end_s)
    synth.tick(104.0)
    restarts = synth.restarts  # one already: the stream began 100 s after the grid
    assert synth.decoder.steps > 0
    synth.tick(2.0)  # simulation restarted
    # the stream restarts the allowance (0.8 s) back: a syllable that just ended still counts
    assert synth.restarts == restarts + 1 and synth.grid.next_step == 3 and synth.decoder.steps == 0
    assert synth.add_syllable(Syllable(1.1, 1.9, 150.0, 0.0, 70.0, 1.0, seq=1), 2.0).status == "accepted"
    synth.tick(500.0)  # 500 s of catch-up is more than max_catch_up_s
    assert synth.restarts == restarts + 2 and synth.grid.next_step == math.floor((500.0 - 0.8) * 3)
    # and it keeps working
    assert synth.add_syllable(Syllable(500.1, 500.3, 150.0, 0.0, 70.0, 1.0, seq=1), 500.3).accepted


@pytest.mark.parametrize("kwargs", [{"mode": "viterbi"}, {"horizon_steps": 0}, {"silence_timeout_s": 0.0},
                                    {"voice_timeout_s": 0.0}])
def test_bad_settings_raise(model: RemappedGaussianHMM, kwargs: dict[str, object]) -> None:
    grid = OnlineGrid(FLOOR_DB, 150.0)
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        OnlineSynthesizer(model, grid, **kwargs)  # type: ignore[arg-type]


def test_horizon_output_selected_state_or_expectation_over_states(model: RemappedGaussianHMM) -> None:
    grid_args = (FLOOR_DB, float(model.input_mean_[0]))
    weighted = OnlineSynthesizer(model, OnlineGrid(*grid_args, lateness_s=0.8), "alpha", 6)
    report = OnlineSynthesizer(model, OnlineGrid(*grid_args, lateness_s=0.8), "alpha", 6, output="state_mean")
    for s in speech(12):
        weighted.add_syllable(s, s.end_s)
        report.add_syllable(s, s.end_s)
    now = weighted.grid.latest_end_s + 0.05
    mixture, selected = weighted.horizon(now), report.horizon(now)
    states = {tuple(row) for row in np.round(model.output_means_, 9)}
    # the report's reading gives one state's mean at every step; the default a mixture of them
    assert all(tuple(row) in states for row in np.round(selected.means, 9))
    assert not all(tuple(row) in states for row in np.round(mixture.means, 9))
    np.testing.assert_array_equal(mixture.n_observed, selected.n_observed)
    with pytest.raises(ValueError, match="output must be one of"):
        OnlineSynthesizer(model, OnlineGrid(*grid_args), output="mode")
