"""Corpus discovery, ingestion, cache and errors (gesture_model.corpus, gesture-corpus build)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from corpus_files import SAMPLE_RATE, make_pair, speech_like

from gesture_model.corpus import (
    BuildSettings,
    CorpusBuildError,
    CorpusError,
    MissingPartnerError,
    assign_splits,
    build_corpus,
    discover_pairs,
    load_corpus,
)
from gesture_model.corpus_cli import main as corpus_cli
from gesture_motion.bvh import read_bvh, write_bvh


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def corpus_dir(tmp_path: Path) -> Path:
    root = tmp_path / "corpus"
    for i, name in enumerate(("alpha", "bravo", "charlie")):
        make_pair(root, name, seed=i)
    return root


def test_build_writes_manifest_hashes_and_grid_arrays(corpus_dir: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    report = build_corpus(corpus_dir, cache, BuildSettings(test_fraction=0.34))
    assert sorted(report.built) == ["alpha", "bravo", "charlie"] and report.reused == ()
    manifest = json.loads((cache / "corpus.json").read_text())
    assert manifest["synthetic"] is False
    assert manifest["settings"]["steps_per_second"] == 3.0
    assert {"numpy", "scipy", "analysis_code_sha256"} <= set(manifest["versions"])
    entry = next(e for e in manifest["sequences"] if e["name"] == "alpha")
    assert entry["wav"]["sha256"] == sha(corpus_dir / "alpha.wav")
    assert entry["bvh"]["sha256"] == sha(corpus_dir / "alpha.bvh")
    assert entry["skeleton"]["name"] == "gesture_humanoid"  # detected from the joint names
    assert entry["npz_sha256"] == sha(cache / entry["npz"])
    assert sorted(manifest["splits"]["train"] + manifest["splits"]["test"]) == ["alpha", "bravo", "charlie"]
    assert len(manifest["splits"]["test"]) == 1

    corpus = load_corpus(cache, reading="printed", features="raw")
    assert len(corpus.train) == 2 and len(corpus.test) == 1
    for sequence in corpus.sequences:
        assert sequence.x.shape == (9, 3) and sequence.y.shape == (9, 5)  # 3 s at 3 steps/s
        np.testing.assert_allclose(sequence.times_s, np.arange(9) / 3)
        assert np.isfinite(sequence.x).all() and np.isfinite(sequence.y).all()
        np.testing.assert_array_equal(sequence.y, sequence.y_printed)
        # harmonic bursts at 120-180 Hz: measured F0 in that range; silence in the middle at the floor
        assert 110 < np.median(sequence.x[:, 0]) < 190
        assert sequence.speech_fraction[4] == 0.0
        assert sequence.x[4, 2] == pytest.approx(sequence.info["audio"]["silence_floor_db"])
    xs, ys = corpus.xy("train")
    assert len(xs) == 2 and xs[0].shape[1] == 3 and ys[0].shape[1] == 5
    normalized = load_corpus(cache, features="speaker_normalized")
    # the project's defaults: magnitude reading, speaker-normalised prosody
    default = load_corpus(cache)
    assert (default.reading, default.features) == ("magnitude", "speaker_normalized")
    for sequence in normalized.sequences:
        np.testing.assert_array_equal(sequence.x, sequence.x_speaker_normalized)
        assert np.isfinite(sequence.x).all()
        assert sequence.x[4, 2] == sequence.x[:, 2].min()  # the silent step is the quietest
    magnitude = load_corpus(cache, reading="magnitude")
    np.testing.assert_array_equal(magnitude.sequences[0].y, magnitude.sequences[0].y_magnitude)
    # mean of speeds >= speed of the mean (triangle inequality): V magnitude >= V printed everywhere
    assert np.all(magnitude.sequences[0].y_magnitude[:, 1] >= magnitude.sequences[0].y_printed[:, 1] - 1e-9)


def test_rebuild_reuses_unchanged_and_rebuilds_changed(corpus_dir: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    build_corpus(corpus_dir, cache)
    npz = cache / "sequences" / "alpha.npz"
    stamp = npz.stat().st_mtime_ns
    again = build_corpus(corpus_dir, cache)
    assert again.built == () and sorted(again.reused) == ["alpha", "bravo", "charlie"]
    assert npz.stat().st_mtime_ns == stamp
    make_pair(corpus_dir, "bravo", seed=7)  # new content
    changed = build_corpus(corpus_dir, cache)
    assert changed.built == ("bravo",)
    # settings are part of the key
    assert len(build_corpus(corpus_dir, cache, BuildSettings(steps_per_second=4)).built) == 3
    assert load_corpus(cache).sequences[0].x.shape == (12, 3)
    # a tampered npz is detected and rebuilt
    (cache / "sequences" / "alpha.npz").write_bytes(b"junk")
    with pytest.raises(CorpusError, match=r"alpha\.npz: sha256 differs"):
        load_corpus(cache)
    assert build_corpus(corpus_dir, cache, BuildSettings(steps_per_second=4)).built == ("alpha",)


def test_wav_and_bvh_subfolders_and_missing_partner(tmp_path: Path) -> None:
    root = tmp_path / "genea"
    make_pair(root, "trn_001", wav_dir="wav", bvh_dir="bvh")
    assert [p.name for p in discover_pairs(root).pairs] == ["trn_001"]
    sf.write(root / "wav" / "trn_002.wav", speech_like(1.0, 0), SAMPLE_RATE)
    with pytest.raises(MissingPartnerError, match=r"trn_002\.wav: no matching trn_002\.bvh"):
        discover_pairs(root)


def build_problems(root: Path, tmp_path: Path, settings: BuildSettings | None = None) -> list[str]:
    with pytest.raises(CorpusBuildError) as info:
        build_corpus(root, tmp_path / "cache", settings)
    return info.value.problems


def test_duration_mismatch_names_both_files_and_the_amount(tmp_path: Path) -> None:
    root = tmp_path / "c"
    make_pair(root, "short", seconds=3.0, bvh_seconds=2.0)
    (problem,) = build_problems(root, tmp_path)
    assert "short.wav lasts 3.000 s" in problem and "short.bvh lasts 2.000 s" in problem
    assert "WAV is 1.000 s longer" in problem and "tolerance of 0.5 s" in problem


def test_frame_rate_in_milliseconds_is_named(tmp_path: Path) -> None:
    root = tmp_path / "c"
    _, bvh = make_pair(root, "ms")
    bvh.write_text(bvh.read_text().replace("Frame Time: 0.033333333", "Frame Time: 33.333333"))
    (problem,) = build_problems(root, tmp_path)
    assert "ms.bvh: frame rate 0.03 fps (Frame Time 33.3333 s)" in problem and "milliseconds" in problem


def test_missing_required_joint_names_skeleton_joint_and_file(tmp_path: Path) -> None:
    root = tmp_path / "c"
    _, bvh = make_pair(root, "armless")
    bvh.write_text(bvh.read_text().replace("JOINT left_elbow", "JOINT l_elbow"))
    (problem,) = build_problems(root, tmp_path, BuildSettings(skeleton="gesture_humanoid"))
    assert "armless.bvh" in problem and "left_elbow -> 'left_elbow'" in problem and "gesture_humanoid" in problem


def test_unreadable_audio_and_errors_are_all_reported_by_the_cli(tmp_path: Path, capsys) -> None:
    root = tmp_path / "c"
    wav, _ = make_pair(root, "text")
    wav.write_text("this is not audio\n")
    make_pair(root, "short", seconds=3.0, bvh_seconds=1.0)
    make_pair(root, "fine")
    assert corpus_cli(["build", str(root), "-o", str(tmp_path / "cache"), "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert "2 problem(s)" in err
    assert f"{wav}: not a readable audio file" in err
    assert "short.bvh lasts 1.000 s" in err


def test_manifest_pairs_offsets_splits_and_synthetic_flag(tmp_path: Path) -> None:
    root = tmp_path / "m"
    make_pair(root, "one", seconds=3.0, bvh_seconds=2.0, wav_dir="audio", bvh_dir="mocap")
    make_pair(root, "two", wav_dir="audio", bvh_dir="mocap", seed=3)
    (root / "manifest.yaml").write_text(
        "synthetic: true\n"
        "skeleton: gesture_humanoid\n"
        "pairs:\n"
        "  - {name: first, wav: audio/one.wav, bvh: mocap/one.bvh, audio_offset_s: 1.0, split: test, speaker: s1}\n"
        "  - {wav: audio/two.wav, bvh: mocap/two.bvh, split: train}\n")
    build_corpus(root, tmp_path / "cache")
    corpus = load_corpus(tmp_path / "cache")
    assert corpus.synthetic and "SYNTHETIC" in corpus.manifest["note"]
    assert [s.name for s in corpus.test] == ["first"] and [s.name for s in corpus.train] == ["two"]
    first = corpus.test[0]
    assert first.speaker == "s1" and first.n_steps == 6  # the 2 s BVH starts 1 s into the 3 s WAV
    # motion step k covers audio [1 + k/3, 1 + (k+1)/3): audio 1.2-1.8 s is silent in speech_like(3.0), so
    # step 1 (audio 1.33-1.67 s) is silence and steps 0 and 2 are partly speech
    assert first.speech_fraction[1] == 0.0
    assert first.speech_fraction[0] > 0.1 and first.speech_fraction[2] > 0.1
    (root / "manifest.yaml").write_text("pairs:\n  - {wav: audio/one.wav, bvh: mocap/nope.bvh}\n")
    with pytest.raises(MissingPartnerError, match=r"nope\.bvh: listed in .*manifest\.yaml: pairs\[0\] but not found"):
        discover_pairs(root)


def test_split_assignment_is_deterministic_and_by_sequence() -> None:
    names = [f"seq{i:02d}" for i in range(19)]
    splits = assign_splits(names, {}, 7 / 19)
    assert sum(s == "test" for s in splits.values()) == 7
    assert assign_splits(list(reversed(names)), {}, 7 / 19) == splits
    given = assign_splits(names, {"seq00": "train", "seq01": "test"}, 0.5)
    assert given["seq00"] == "train" and given["seq01"] == "test"
    assert sum(s == "test" for s in assign_splits(["a", "b"], {}, 0.1).values()) == 1


def test_real_genea_motion_with_real_speech(tmp_path: Path, speech_dir: Path, mocap_dir: Path) -> None:
    """A GENEA 2023 BVH cut to the length of a CMU ARCTIC utterance ingests with the GENEA map."""
    root = tmp_path / "real"
    root.mkdir()
    (root / "a.wav").write_bytes((speech_dir / "arctic_a0007.wav").read_bytes())
    motion = read_bvh(mocap_dir / "genea2023_sample1.bvh")
    motion.frames = motion.frames[:120]  # 4.0 s at 30 fps, like the utterance (Frame Time 0.03333: 3.9996 s)
    write_bvh(motion, root / "a.bvh")
    build_corpus(root, tmp_path / "cache")
    (sequence,) = load_corpus(tmp_path / "cache").sequences
    assert sequence.info["skeleton"]["name"] == "genea2023"
    assert sequence.n_steps == 12 and np.isfinite(sequence.y).all()
    assert sequence.speech_fraction.max() > 0.5


def test_cli_skeleton_path_and_steps_per_second(corpus_dir: Path, tmp_path: Path, capsys) -> None:
    from gesture_motion.skeleton import load_skeleton_map

    custom = tmp_path / "my_character.yaml"
    source = Path(load_skeleton_map("gesture_humanoid").source).read_text()
    custom.write_text(source.replace("name: gesture_humanoid", "name: my_character"))
    cache = tmp_path / "cache"
    assert corpus_cli(["build", str(corpus_dir), "-o", str(cache), "--skeleton", str(custom),
                       "--steps-per-second", "2", "--test-fraction", "0", "--jobs", "2"]) == 0
    assert "3 built, 0 reused" in capsys.readouterr().out
    corpus = load_corpus(cache)
    assert corpus.test == [] and all(s.info["skeleton"]["name"] == "my_character" for s in corpus.sequences)
    assert corpus.sequences[0].n_steps == 6  # 3 s at 2 steps per second
    assert corpus_cli(["build", str(corpus_dir), "-o", str(cache), "--skeleton", "nonexistent"]) == 2
    assert "no shipped skeleton map named 'nonexistent'" in capsys.readouterr().err


def test_speaker_normalized_table_matches_the_prosody_nodes_z_scores() -> None:
    from gesture_model.corpus import speaker_normalized_table
    from prosody_audio.stream import Syllable

    def syllable(start: float, f0: float, intensity: float) -> Syllable:
        return Syllable(start, start + 0.2, start + 0.1, f0, 0.0, intensity, 1.0, start + 0.3)

    rows = [syllable(0.0, 100.0, 60.0), syllable(0.3, 200.0, 70.0), syllable(0.6, float("nan"), 65.0)]
    table, floor = speaker_normalized_table(rows, silence_floor_db=40.0)
    # second syllable against the statistics of the first two: semitones 12 log2(100), 12 log2(200) -> +-6 st
    assert table.mean_f0_hz[1] == pytest.approx(1.0)
    assert np.isnan(table.mean_f0_hz[2])  # unvoiced stays undefined (the grid carries F0)
    # intensity mean 65 dB, population std sqrt(50/3) dB after all three syllables
    assert table.mean_intensity_db[2] == pytest.approx(0.0)
    assert floor == pytest.approx((40.0 - 65.0) / np.sqrt(50 / 3))


def test_build_warns_about_tiny_splits_and_downmixed_audio(tmp_path: Path, capsys) -> None:
    root = tmp_path / "c"
    wav, _ = make_pair(root, "stereo")
    mono = sf.read(wav)[0]
    sf.write(wav, np.stack([mono, 0.5 * mono], axis=1), SAMPLE_RATE, subtype="PCM_16")
    assert corpus_cli(["build", str(root), "-o", str(tmp_path / "cache"), "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert ("warning: the train split has 9 steps (0.05 min) in 1 sequence(s), below the floor of 480 steps "
            "(10 steps per state of the report's 48-state HMMs): stereo.wav (9 steps)") in out
    assert "warning: the test split has 0 steps" in out and "gesture-eval needs a test split" in out
    assert "1 WAV(s) with more than one channel are downmixed to mono" in out and "'stereo'" in out
    manifest = json.loads((tmp_path / "cache" / "corpus.json").read_text())
    assert any("downmixed" in w for w in manifest["warnings"])
    assert manifest["sequences"][0]["audio"]["channels"] == 2


def test_mixed_skeletons_are_named(tmp_path: Path, mocap_dir: Path) -> None:
    from gesture_model.corpus_layouts import consistency_warnings, inspect_pairs

    root = tmp_path / "c"
    make_pair(root, "character")
    genea = read_bvh(mocap_dir / "genea2023_sample1.bvh")
    genea.frames = genea.frames[:90]
    write_bvh(genea, root / "genea.bvh")
    sf.write(root / "genea.wav", speech_like(3.0, 1), SAMPLE_RATE)
    facts = inspect_pairs(discover_pairs(root))
    (warning,) = consistency_warnings([(f.pair.name, f.skeleton, f.sample_rate, f.channels) for f in facts])
    assert warning.startswith("mixed skeletons: ") and "genea2023" in warning and "gesture_humanoid" in warning
