"""gesture-bag-eval: replay of a bag through a model, scored with section 6.1's metrics (no DDS).

The bag is built so the answer is known: one syllable per grid step whose prosody is the step's x_t,
so the online grid must hand the model exactly x, and the scores must equal those of
``model.predict(x, mode)`` against the ground truth computed directly.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from rclpy.serialization import serialize_message

from gesture_bag.bag_io import BagReader, BagWriter, MessageTypes, make_qos
from gesture_bag.evaluate_cli import main
from gesture_bag.evaluation import (
    GROUND_TRUTH_TOPIC,
    EvaluationError,
    evaluate_bag,
    ground_truth_messages,
    read_ground_truth,
)
from gesture_interfaces.msg import AudioStamped, MotionHorizon, MotionParameters, SyllableProsody
from gesture_model.metrics import evaluate_series
from gesture_model.model_io import load_model, read_metadata, save_model
from gesture_model.models import RemappedGaussianHMM
from gesture_model.models.synthetic_hmm import GroundTruthHMM
from gesture_motion.motion_parameters import MotionParameters as Parameters

NS = 1_000_000_000
ORIGIN_NS = 1000 * NS
STEP_NS = round(NS / 3)
N_STEPS = 45


def stamp(ns: int) -> Time:
    return Time(sec=ns // NS, nanosec=ns % NS)


def parameters(row: np.ndarray) -> MotionParameters:
    return MotionParameters(**{name: float(v) for name, v in zip(Parameters.ARRAY_ORDER, row, strict=True)})


@pytest.fixture(scope="module")
def truth() -> tuple[np.ndarray, np.ndarray]:
    xs, ys, _ = GroundTruthHMM.random(n_states=4, seed=3).sample(1, N_STEPS, seed=4)
    return xs[0], ys[0]


@pytest.fixture(scope="module")
def model_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    xs, ys, _ = GroundTruthHMM.random(n_states=4, seed=3).sample(8, 60, seed=5)
    model = RemappedGaussianHMM(n_states=4, input_context=1, random_state=0).fit(xs, ys)
    return save_model(model, tmp_path_factory.mktemp("model") / "hmm.npz",
                      settings={"steps_per_second": 3.0, "prosody_features": "raw", "silence_floor_db": 30.0})


def write_bag(path: Path, x: np.ndarray, y: np.ndarray, ground_truth: str = "horizon") -> Path:
    """One syllable per step (prosody x[k], known 40 ms after its end) and ground truth y."""
    with BagWriter(path) as bag:
        bag.add_topic("/speech/syllables", "gesture_interfaces/msg/SyllableProsody", [make_qos()])
        gt_type = "MotionHorizon" if ground_truth == "horizon" else "MotionParameters"
        bag.add_topic("/gesture/ground_truth", f"gesture_interfaces/msg/{gt_type}", [make_qos()])
        for k in range(len(x)):
            start, end = ORIGIN_NS + k * STEP_NS, ORIGIN_NS + (k + 1) * STEP_NS
            if ground_truth == "horizon":
                message = MotionHorizon(first_step_stamp=stamp(start), step_period=Duration(nanosec=STEP_NS),
                                        mean=[parameters(y[k])])
                bag.write("/gesture/ground_truth", start, serialize_message(message))
            else:
                bag.write("/gesture/ground_truth", start + 2_000_000, serialize_message(parameters(y[k])))
            syllable = SyllableProsody(seq=k, start=stamp(start), end=stamp(end), peak=stamp(start),
                                       mean_f0_hz=float(x[k, 0]), mean_df0_dt_hz_per_s=float(x[k, 1]),
                                       mean_intensity_db=float(x[k, 2]), voiced_fraction=1.0)
            bag.write("/speech/syllables", end + 40_000_000, serialize_message(syllable))
    return path


@pytest.mark.parametrize("ground_truth", ["horizon", "parameters"])
@pytest.mark.parametrize("mode", ["alpha", "viterbi"])
def test_replay_scores_equal_direct_prediction(tmp_path: Path, model_path: Path, truth: tuple[np.ndarray,
                                               np.ndarray], ground_truth: str, mode: str) -> None:
    x, y = truth
    bag = write_bag(tmp_path / "bag", x, y, ground_truth)
    model = load_model(model_path)
    with BagReader(bag) as reader:
        result = evaluate_bag(reader, model, read_metadata(model_path).settings, mode=mode)
    assert result.source == "syllables"
    assert (result.n_syllables, result.n_syllables_dropped) == (N_STEPS, 0)
    assert result.ground_truth.steps.tolist() == list(range(N_STEPS))
    np.testing.assert_allclose(result.x, x, rtol=1e-6)  # float32 message fields
    np.testing.assert_allclose(result.ground_truth.values, y, rtol=1e-6)
    expected = evaluate_series(result.ground_truth.values, model.predict(result.x, mode=mode))
    for name in ("cross_corr", "cross_corr_dtw", "err", "err_dtw"):
        np.testing.assert_allclose(result.scores[name], getattr(expected, name), rtol=1e-12)
    # the fitted model hears the generating chain: synthesis follows the ground truth in V
    assert result.scores["cross_corr"][Parameters.ARRAY_ORDER.index("log_velocity")] > 0.3


def test_offline_grid_agrees_with_online_on_full_coverage(tmp_path: Path, model_path: Path,
                                                          truth: tuple[np.ndarray, np.ndarray]) -> None:
    bag = write_bag(tmp_path / "bag", *truth)
    model, settings = load_model(model_path), read_metadata(model_path).settings
    with BagReader(bag) as reader:
        online = evaluate_bag(reader, model, settings, grid="online")
        offline = evaluate_bag(reader, model, settings, grid="offline")
    np.testing.assert_allclose(online.x, offline.x, rtol=1e-9)
    assert online.scores == offline.scores


def test_cli_output_is_byte_identical_for_same_bag_and_seed(tmp_path: Path, model_path: Path,
                                                            truth: tuple[np.ndarray, np.ndarray],
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_bag(tmp_path / "bag", *truth)
    arguments = [str(bag), "--model", str(model_path), "--seed", "7", "-o", str(tmp_path / "r.json")]
    assert main(arguments) == 0
    outputs = [capsys.readouterr().out]
    reports = [(tmp_path / "r.json").read_bytes()]
    (tmp_path / "r.json").unlink()
    # a second run in a fresh interpreter with another hash seed (set and dict orders differ)
    environment = {**os.environ, "PYTHONHASHSEED": "12345"}
    run = subprocess.run([sys.executable, "-m", "gesture_bag.evaluate_cli", *arguments], env=environment,
                         capture_output=True, text=True, timeout=60, check=True)
    outputs.append(run.stdout)
    reports.append((tmp_path / "r.json").read_bytes())
    assert outputs[0] == outputs[1]
    assert reports[0] == reports[1]
    report = json.loads(reports[0])
    assert report["seed"] == 7 and report["n_steps_scored"] == N_STEPS
    assert set(report["metrics"]) == {"cross_corr", "cross_corr_dtw", "err", "err_dtw"}
    assert "CrossCorr+DTW" in outputs[0] and "Err" in outputs[0]


def test_cli_errors_name_the_bag_or_topic(tmp_path: Path, model_path: Path,
                                          truth: tuple[np.ndarray, np.ndarray],
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "missing"), "--model", str(model_path)]) == 2
    assert f"{tmp_path / 'missing'}: no such file" in capsys.readouterr().err
    with BagWriter(tmp_path / "no_truth") as bag:
        bag.add_topic("/speech/syllables", "gesture_interfaces/msg/SyllableProsody")
    assert main([str(tmp_path / "no_truth"), "--model", str(model_path)]) == 2
    assert "no ground-truth topic /gesture/ground_truth" in capsys.readouterr().err
    assert main([str(tmp_path / "no_truth"), "--model", str(tmp_path / "none.npz")]) == 2
    assert "none.npz" in capsys.readouterr().err


def test_ground_truth_on_another_grid_or_given_twice_is_rejected(tmp_path: Path, model_path: Path) -> None:
    model, settings = load_model(model_path), read_metadata(model_path).settings
    with BagWriter(tmp_path / "bag") as bag:
        bag.add_topic("/gesture/ground_truth", "gesture_interfaces/msg/MotionHorizon")
        wrong = MotionHorizon(first_step_stamp=stamp(ORIGIN_NS), step_period=Duration(nanosec=100_000_000),
                              mean=[parameters(np.zeros(5))])
        bag.write("/gesture/ground_truth", ORIGIN_NS, serialize_message(wrong))
    with BagReader(tmp_path / "bag") as reader, pytest.raises(EvaluationError, match="step_period 100000000 ns"):
        evaluate_bag(reader, model, settings)
    with BagWriter(tmp_path / "twice") as bag:
        bag.add_topic("/gesture/ground_truth", "gesture_interfaces/msg/MotionHorizon")
        step = MotionHorizon(first_step_stamp=stamp(ORIGIN_NS), step_period=Duration(nanosec=STEP_NS),
                             mean=[parameters(np.zeros(5))])
        bag.write("/gesture/ground_truth", ORIGIN_NS, serialize_message(step))
        bag.write("/gesture/ground_truth", ORIGIN_NS + 1, serialize_message(step))
    with BagReader(tmp_path / "twice") as reader, pytest.raises(EvaluationError, match="twice"):
        evaluate_bag(reader, model, settings)


def test_audio_bag_is_analysed_like_the_prosody_node(tmp_path: Path, model_path: Path, speech_dir: Path) -> None:
    from prosody_audio.audio_io import encode_pcm, load_audio

    samples, rate = load_audio(speech_dir / "arctic_a0007.wav")
    chunk = rate // 50  # 20 ms messages
    n_steps = int(samples.size / rate * 3)
    with BagWriter(tmp_path / "audio") as bag:
        bag.add_topic("/audio", "gesture_interfaces/msg/AudioStamped", [make_qos()])
        bag.add_topic("/gesture/ground_truth", "gesture_interfaces/msg/MotionHorizon", [make_qos()])
        for k in range(n_steps):
            message = MotionHorizon(first_step_stamp=stamp(ORIGIN_NS + k * STEP_NS),
                                    step_period=Duration(nanosec=STEP_NS),
                                    mean=[parameters(np.array([0.5, -0.5 + 0.1 * (k % 3), -1.5, 1.0, 0.5]))])
            bag.write("/gesture/ground_truth", ORIGIN_NS + k * STEP_NS, serialize_message(message))
        for first in range(0, samples.size - chunk + 1, chunk):
            capture_ns = ORIGIN_NS + round(first / rate * NS)
            message = AudioStamped()
            message.header.stamp = stamp(capture_ns)
            message.info.channels, message.info.sample_rate = 1, rate
            message.info.sample_format, message.info.coding_format = "S16LE", "raw"
            message.audio.data = list(encode_pcm(samples[first:first + chunk], "S16LE"))
            bag.write("/audio", capture_ns + round(chunk / rate * NS), serialize_message(message))
    with BagReader(tmp_path / "audio") as reader:
        result = evaluate_bag(reader, load_model(model_path), read_metadata(model_path).settings)
    assert result.source == "audio"
    assert result.n_syllables >= 8  # 4 s of read speech
    assert result.ground_truth.steps.size == n_steps
    # speech raises the step intensity above the silence floor on most steps of the utterance
    assert np.mean(result.x[:, 2] > 30.0 + 3.0) > 0.5
    assert all(np.all(np.isfinite(v)) for v in result.scores.values())


def test_ground_truth_helper_writes_the_convention(tmp_path: Path, truth: tuple[np.ndarray, np.ndarray]) -> None:
    _, y = truth
    types = MessageTypes()
    with BagWriter(tmp_path / "bag", types=types) as bag:
        bag.add_topic(GROUND_TRUTH_TOPIC, "gesture_interfaces/msg/MotionHorizon")
        for timestamp, data in ground_truth_messages(y, ORIGIN_NS, STEP_NS, types):
            bag.write(GROUND_TRUTH_TOPIC, timestamp, data)
    with BagReader(tmp_path / "bag") as reader:
        read = read_ground_truth(reader, types, STEP_NS)
    assert read.origin_ns == ORIGIN_NS and read.steps.tolist() == list(range(N_STEPS))
    np.testing.assert_allclose(read.values, y, rtol=1e-6)
    with pytest.raises(EvaluationError, match="finite"):
        ground_truth_messages(np.full((2, 5), np.nan), ORIGIN_NS, STEP_NS, types)
