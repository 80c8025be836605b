"""gesture-train: a corpus directory or cache in, a loadable model file with its metadata out, scores printed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from gesture_model.corpus import load_corpus
from gesture_model.model_io import load_model, read_metadata
from gesture_model.models import (
    ContinuousCRF,
    DiscreteCRF,
    DiscreteJointHMM,
    DiscreteRemappedHMM,
    JointGaussianHMM,
    RemappedGaussianHMM,
)
from gesture_model.train_cli import MODEL_CHOICES, corpus_hash, main, make_model
from gesture_motion.bvh import write_bvh
from gesture_motion.character_skeleton import load_character_skeleton

SAMPLE_RATE = 16000


def write_pair(folder: Path, name: str, seconds: float, seed: int) -> None:
    """Harmonic bursts (syllables for the analysis) and an arm swinging at the same rhythm."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * SAMPLE_RATE)) / SAMPLE_RATE
    f0 = 120 + 60 * rng.random()
    rate = 2.5 + rng.random()
    voice = sum(np.sin(2 * np.pi * k * f0 * t) / k for k in range(1, 6))
    envelope = (np.sin(2 * np.pi * rate * t) > 0.2) & ((t % 4.0) < 3.0)
    sf.write(folder / f"{name}.wav", 0.3 * voice * envelope + 1e-4 * rng.standard_normal(t.size), SAMPLE_RATE,
             subtype="PCM_16")
    skeleton = load_character_skeleton()
    frames = np.arange(round(seconds * 30)) / 30
    q = skeleton.angles_array({
        "left_shoulder_x": -1.2 + 0.3 * np.sin(2 * np.pi * rate / 2 * frames),
        "left_elbow": 1.0 + 0.5 * np.sin(2 * np.pi * rate * frames) ** 2 * ((frames % 4.0) < 3.0),
        "right_elbow": 0.6 + 0.3 * np.sin(2 * np.pi * 0.9 * frames),
    }, len(frames))
    write_bvh(skeleton.motion(q, 1 / 30), folder / f"{name}.bvh")


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("corpus")
    for i, name in enumerate(("alpha", "bravo", "charlie")):
        write_pair(root, name, 12.0, seed=i)
    return root


def test_trains_from_a_corpus_directory_and_from_its_cache(corpus_dir: Path, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "model.npz"
    raw_printed = ["--reading", "printed", "--features", "raw"]
    assert main([str(corpus_dir), "-o", str(out), "--states", "3", "--context", "2", "--seed", "1", *raw_printed]) == 0
    printed = capsys.readouterr().out
    # scores table: both splits, offline and online alpha, both metrics, every parameter
    for split in ("train", "test"):
        for mode in ("viterbi", "alpha"):
            rows = [line.split() for line in printed.splitlines()
                    if line.startswith(f"{split} ") and f" {mode} " in line]
            assert [row[2] for row in rows] == ["CrossCorr", "Err"], printed
            assert all(len(row) == 8 and all(np.isfinite(float(v)) for v in row[3:]) for row in rows)

    model = load_model(out)
    assert isinstance(model, RemappedGaussianHMM) and model.n_states == 3 and model.input_context == 2
    metadata = read_metadata(out)
    cache = corpus_dir / "corpus_cache"
    corpus = load_corpus(cache, reading="printed", features="raw")
    assert metadata.corpus_hash == corpus_hash(corpus)
    assert metadata.hyper_parameters["random_state"] == 1
    settings = metadata.settings
    assert settings["steps_per_second"] == 3.0 and settings["prosody_features"] == "raw"
    assert settings["model"] == "remapped" and settings["reading"] == "printed"
    floors = [s["audio"]["silence_floor_db"] for s in json.loads((cache / "corpus.json").read_text())["sequences"]
              if s["split"] == "train"]
    assert settings["silence_floor"] == pytest.approx(float(np.median(floors)))
    assert settings["n_train_steps"] == sum(s.n_steps for s in corpus.train)

    # the cache itself is a valid CORPUS; the same data and seed give the same model
    again = tmp_path / "again.npz"
    assert main([str(cache), "-o", str(again), "--states", "3", "--context", "2", "--seed", "1", *raw_printed]) == 0
    assert read_metadata(again).corpus_hash == metadata.corpus_hash
    np.testing.assert_allclose(load_model(again).transmat_, model.transmat_)  # type: ignore[attr-defined]

    # another reading of y is other training data
    assert main([str(cache), "-o", str(again), "--states", "3", "--reading", "magnitude", "--features", "raw"]) == 0
    assert read_metadata(again).corpus_hash != metadata.corpus_hash


def test_speaker_normalized_features_are_recorded_with_their_silence_floor(corpus_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "z.npz"
    assert main([str(corpus_dir), "-o", str(out), "--states", "3", "--features", "speaker_normalized"]) == 0
    settings = read_metadata(out).settings
    assert settings["prosody_features"] == "speaker_normalized"
    corpus = load_corpus(corpus_dir / "corpus_cache", features="speaker_normalized")
    floors = [s.x_speaker_normalized[s.speech_fraction == 0, 2] for s in corpus.train]
    assert all(np.ptp(f) < 1e-9 for f in floors)  # silent steps sit exactly at the floor
    assert settings["silence_floor"] == pytest.approx(float(np.median([f[0] for f in floors])))
    assert settings["silence_floor"] < 0  # z-score units: silence is quieter than the speaker's mean
    raw = load_corpus(corpus_dir / "corpus_cache", features="raw")
    assert read_metadata(out).corpus_hash == corpus_hash(corpus) != corpus_hash(raw)
    model = load_model(out)
    np.testing.assert_allclose(model.input_mean_, np.concatenate([s.x for s in corpus.train]).mean(axis=0))


@pytest.mark.filterwarnings("ignore:Number of distinct clusters")  # tiny corpus: fewer distinct y than clusters
def test_crf_is_scored_offline_only(corpus_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "crf.npz"
    assert main([str(corpus_dir), "-o", str(out), "--model", "crf-continuous", "--context", "1"]) == 0
    printed = capsys.readouterr().out
    assert " viterbi " in printed and " alpha " not in printed
    assert isinstance(load_model(out), ContinuousCRF)


def test_missing_corpus_is_an_error_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nowhere"
    assert main([str(missing), "-o", str(tmp_path / "m.npz")]) == 2
    assert str(missing) in capsys.readouterr().err


def test_directory_without_pairs_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path), "-o", str(tmp_path / "m.npz")]) == 2
    assert "no WAV+BVH pairs" in capsys.readouterr().err


def test_bad_states_is_rejected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path), "-o", str(tmp_path / "m.npz"), "--states", "0"]) == 2
    assert "--states" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("choice", "cls", "entropic"),
    [("remapped", RemappedGaussianHMM, False), ("joint", JointGaussianHMM, False),
     ("discrete-remapped", DiscreteRemappedHMM, False), ("discrete-joint", DiscreteJointHMM, False),
     ("crf-discrete", DiscreteCRF, None), ("crf-continuous", ContinuousCRF, None),
     ("entropic-remapped", RemappedGaussianHMM, True), ("entropic-joint", JointGaussianHMM, True)],
)
def test_every_model_choice_builds_its_class_with_the_options(choice: str, cls: type, entropic: bool | None) -> None:
    model = make_model(choice, states=7, context=4, seed=3)
    assert type(model) is cls
    params = model.get_params()
    assert params["input_context"] == 4 and params["random_state"] == 3
    if entropic is not None:
        assert params["n_states"] == 7 and params["entropic_prior"] is entropic
    assert choice in MODEL_CHOICES


def test_report_sizes_are_the_defaults() -> None:
    assert make_model("remapped").get_params()["n_states"] == 48
    assert make_model("discrete-remapped").get_params()["n_states"] == 32
    assert make_model("remapped").get_params()["input_context"] == 3


def test_printed_err_is_in_the_units_gesture_eval_scores(corpus_dir: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    from gesture_model.evaluation import score

    out = tmp_path / "model.npz"
    assert main([str(corpus_dir), "-o", str(out), "--states", "3"]) == 0
    printed = capsys.readouterr().out
    assert "millimetre-based log units" in printed
    (row,) = [cells for cells in map(str.split, printed.splitlines()) if cells[:3] == ["test", "viterbi", "Err"]]
    corpus = load_corpus(corpus_dir / "corpus_cache")
    model = load_model(out)
    X, Y = corpus.xy("test")
    expected = score(Y, [model.predict(x, mode="viterbi") for x in X]).err
    np.testing.assert_allclose([float(v) for v in row[3:]], expected, atol=5e-4)


def test_a_training_split_smaller_than_the_model_names_its_files(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "tiny"
    root.mkdir()
    write_pair(root, "only", 5.0, seed=0)
    assert main([str(root), "-o", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err
    assert "the training split has 15 steps" in err and "only.wav (15 steps)" in err
    assert "fewer than the model's 48 states" in err and "--states" in err
    assert main([str(root), "-o", str(tmp_path / "m.npz"), "--states", "3"]) == 0
    assert "below 10 steps per state for 3 states (30 steps)" in capsys.readouterr().err


def test_model_stores_its_parameter_distribution_and_emits_the_library(corpus_dir: Path, tmp_path: Path,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    from gesture_motion.parameter_distribution import PARAMETER_NAMES, ParameterDistribution
    from motion_planner.scale_matching import check_scale
    from motion_planner.segment_library import SegmentLibrary

    out, library_path = tmp_path / "m.npz", tmp_path / "lib.npz"
    assert main([str(corpus_dir), "-o", str(out), "--states", "3", "--library", str(library_path)]) == 0
    summary = read_metadata(out).settings["parameter_quantiles"]
    training = ParameterDistribution.from_dict(summary["training"])
    predicted = ParameterDistribution.from_dict(summary["predicted"])
    # online predictions regress toward the mean: inside the training targets' 5-95 % range
    assert np.all(predicted.at(0.5) >= training.at(0.05)) and np.all(predicted.at(0.5) <= training.at(0.95))
    library = SegmentLibrary.load(library_path)
    assert library.metadata["retargeted_to"] == "gesture_humanoid" and library.n_segments > 5
    assert library.metadata["corpus_hash"] == read_metadata(out).corpus_hash
    assert set(PARAMETER_NAMES) <= set(library.metadata["parameter_quantiles_by_time"])
    assert "library written to" in capsys.readouterr().out
    check = check_scale(library, out, "quantile")  # same motion: matching is possible
    assert check.matcher is not None
