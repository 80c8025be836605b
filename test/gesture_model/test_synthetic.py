"""The SYNTHETIC co-speech corpus generator (gesture_model.synthetic): determinism, flags, timing, coupling."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from gesture_model.corpus import build_corpus, load_corpus
from gesture_model.synthetic.generator import SynthesisConfig, SynthesisError, derangement, generate_corpus
from gesture_model.synthetic.speech import SpeechSynthesisError
from gesture_motion.bvh import read_bvh
from gesture_motion.character_skeleton import degrees_within_limits, load_character_skeleton
from gesture_motion.skeleton import detect_skeleton_map

# 20 seconds in two 10-second files: small enough for unit tests
TINY = SynthesisConfig(seed=0, train_minutes=20 / 60, test_minutes=0.0, file_seconds=10.0, coupling=1.0)


def files_of(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny_corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("tiny") / "corpus"
    generate_corpus(out, TINY, jobs=1)
    return out


def test_same_seed_gives_byte_identical_files_whatever_the_process_count(tiny_corpus: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    generate_corpus(again, TINY, jobs=2)
    first, second = files_of(tiny_corpus), files_of(again)
    assert sorted(first) == sorted(second)
    assert {"wav/train_000.wav", "bvh/train_001.bvh", "truth/train_000.json", "manifest.yaml"} <= set(first)
    for name in first:
        assert first[name] == second[name], name
    other = tmp_path / "other"
    generate_corpus(other, SynthesisConfig(**{**TINY.__dict__, "seed": 1}), jobs=1)
    assert files_of(other)["bvh/train_000.bvh"] != first["bvh/train_000.bvh"]
    assert files_of(other)["wav/train_000.wav"] != first["wav/train_000.wav"]


def test_output_is_flagged_synthetic_everywhere(tiny_corpus: Path, tmp_path: Path) -> None:
    manifest = yaml.safe_load((tiny_corpus / "manifest.yaml").read_text())
    assert manifest["synthetic"] is True and "SYNTHETIC" in manifest["description"]
    assert manifest["generator"]["seed"] == 0 and manifest["generator"]["coupling"] == 1.0
    assert "**This corpus is SYNTHETIC.**" in (tiny_corpus / "README.md").read_text()
    assert json.loads((tiny_corpus / "truth" / "train_000.json").read_text())["SYNTHETIC"] is True
    build_corpus(tiny_corpus, tmp_path / "cache")
    corpus = load_corpus(tmp_path / "cache")
    assert corpus.synthetic and "SYNTHETIC" in corpus.manifest["note"]
    assert all(s.synthetic for s in corpus.sequences)
    assert [s.n_steps for s in corpus.train] == [30, 30]
    assert corpus.train[0].speaker == "en-us" and corpus.train[1].speaker == "en+m3"


def test_motion_is_character_bvh_within_urdf_limits(tiny_corpus: Path) -> None:
    skeleton = load_character_skeleton()
    velocity = np.array([skeleton.limits[n].velocity for n in skeleton.hinge_names])
    for path in sorted((tiny_corpus / "bvh").glob("*.bvh")):
        motion = read_bvh(path)
        assert motion.frame_time == pytest.approx(1 / 30) and motion.n_frames == 300
        assert detect_skeleton_map(motion).name == "gesture_humanoid"
        assert degrees_within_limits(skeleton, motion)
        speed = np.abs(np.diff(skeleton.hinge_angles(motion), axis=0)) * 30
        assert np.all(speed <= velocity), path


def test_beats_end_on_stressed_syllables_with_gesture_phases(tiny_corpus: Path) -> None:
    truth = json.loads((tiny_corpus / "truth" / "train_000.json").read_text())
    peaks = {round(p, 4) for phrase in truth["speech_phrases"] for p in phrase["syllable_peaks_s"]}
    stressed = {round(p, 4) for phrase in truth["speech_phrases"]
                for p, s in zip(phrase["syllable_peaks_s"], phrase["stressed"], strict=True) if s}
    beats = truth["beats"]
    assert beats and all(b["source"] == "speech" for b in beats)  # coupling 1
    assert all(b["apex_s"] in peaks for b in beats)
    assert any(b["apex_s"] in stressed for b in beats)
    for hand in ("left", "right"):
        phases = [p for p in truth["phases"] if p["hand"] == hand]
        for before, after in itertools.pairwise(phases):
            assert before["end_s"] <= after["start_s"] + 1e-9  # phases of one hand do not overlap
        names = [p["phase"] for p in phases]
        if names:
            assert names[0] == "preparation" and names[-1] == "retraction"
            strokes = [p for p in phases if p["phase"] == "stroke"]
            assert {round(p["end_s"], 4) for p in strokes} <= {b["apex_s"] for b in beats}
    # phrases carry the SSML that drove espeak-ng, with the state's prosody
    phrase = truth["speech_phrases"][0]
    assert phrase["ssml"].startswith("<speak><prosody pitch=") and phrase["state"] in ("calm", "emphatic", "resting")


def intensity_velocity_correlation(directory: Path, cache: Path) -> float:
    build_corpus(directory, cache)
    sequences = load_corpus(cache, reading="magnitude", features="raw").sequences
    x = np.concatenate([s.x for s in sequences])
    y = np.concatenate([s.y for s in sequences])
    return float(np.corrcoef(x[:, 2], y[:, 1])[0, 1])


@pytest.mark.slow
def test_coupling_and_shuffled_pairs_change_prosody_motion_correlation(tmp_path: Path) -> None:
    """Per-step intensity I vs log velocity V: clearly positive when motion follows the speech, near zero when
    it does not (coupling 0) or when it follows another file's speech (shuffled pairs)."""
    base = {**TINY.__dict__, "train_minutes": 1.0, "file_seconds": 30.0, "seed": 2}
    r = {}
    for label, changes in (("coupled", {"coupling": 1.0}), ("independent", {"coupling": 0.0}),
                           ("shuffled", {"coupling": 1.0, "shuffle_pairs": True})):
        out = tmp_path / label
        generate_corpus(out, SynthesisConfig(**{**base, **changes}), jobs=2)
        r[label] = intensity_velocity_correlation(out, tmp_path / f"{label}_cache")
    assert r["coupled"] > 0.35, r
    assert r["coupled"] - r["independent"] > 0.25, r
    assert r["coupled"] - r["shuffled"] > 0.25, r
    truth = json.loads((tmp_path / "shuffled" / "truth" / "train_000.json").read_text())
    assert truth["motion_made_from_speech_of"] == "train_001"


def test_bad_settings_and_directories_are_refused(tmp_path: Path) -> None:
    with pytest.raises(SynthesisError, match=r"coupling must be in \[0, 1\], got 1.5"):
        generate_corpus(tmp_path / "a", SynthesisConfig(coupling=1.5))
    with pytest.raises(SpeechSynthesisError, match="variant 'nosuchvariant'"):
        generate_corpus(tmp_path / "b", SynthesisConfig(voices=("en-us+nosuchvariant",)))
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    with pytest.raises(SynthesisError, match="not empty and not a synthetic corpus"):
        generate_corpus(busy, TINY)
    with pytest.raises(SynthesisError, match="shuffle-pairs needs at least 2 files"):
        generate_corpus(tmp_path / "c", SynthesisConfig(train_minutes=0.2, test_minutes=0, shuffle_pairs=True))


def test_derangement_moves_every_file() -> None:
    for n in range(2, 9):
        perm = derangement(n, np.random.default_rng(n))
        assert sorted(perm.tolist()) == list(range(n)) and np.all(perm != np.arange(n))


def test_cli_synth_and_build(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gesture_model.corpus_cli import main

    out = tmp_path / "cli"
    assert main(["synth", str(out), "--seed", "3", "--train-minutes", "0.25", "--test-minutes", "0.25",
                 "--file-seconds", "15", "--jobs", "1", "--build"]) == 0
    printed = capsys.readouterr().out
    assert "SYNTHETIC corpus, 2 pairs" in printed and "train: 1 sequences, 45 steps" in printed
    assert main(["synth", str(tmp_path / "bad"), "--coupling", "-0.1"]) == 2
    assert "coupling must be in [0, 1], got -0.1" in capsys.readouterr().err
