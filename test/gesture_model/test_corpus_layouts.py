"""Standard corpus layouts found without a manifest (gesture_model.corpus_layouts), built, inspected, trained on."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from corpus_files import SAMPLE_RATE, make_pair, speech_like

from gesture_model.corpus import CorpusError, MissingPartnerError, build_corpus, discover_pairs, load_corpus
from gesture_model.corpus_cli import main as corpus_cli
from gesture_model.train_cli import main as train_cli
from gesture_motion.bvh import read_bvh, write_bvh


def split_folders(root: Path) -> None:
    for i, name in enumerate(("a", "b")):
        make_pair(root / "train", name, wav_dir="wav", bvh_dir="bvh", seed=i)
    make_pair(root / "test", "a", wav_dir="wav", bvh_dir="bvh", seed=5)  # the same stem in another split


def genea2022(root: Path) -> None:
    make_pair(root / "trn", "trn_2022_v1_000", wav_dir="wav", bvh_dir="bvh", seed=0)
    make_pair(root / "trn", "trn_2022_v1_001", wav_dir="wav", bvh_dir="bvh", seed=1)
    make_pair(root / "val", "val_2022_v1_000", wav_dir="wav", bvh_dir="bvh", seed=2)
    make_pair(root / "tst", "tst_2022_v1_000", wav_dir="wav", bvh_dir="bvh", seed=3)
    # the challenge withholds test motion: a test WAV alone is skipped, not an error
    (root / "tst" / "wav" / "tst_2022_v1_001.wav").write_bytes((root / "tst" / "wav" / "tst_2022_v1_000.wav")
                                                               .read_bytes())


def genea2023(root: Path) -> None:
    for split, count in (("trn", 2), ("val", 1), ("tst", 1)):
        for k in range(count):
            for j, role in enumerate(("main-agent", "interloctr")):
                make_pair(root / split / role, f"{split}_2023_v0_{k:03d}_{role}", wav_dir="wav", bvh_dir="bvh",
                          seed=10 * k + j)


def trinity(root: Path) -> None:
    for i in range(3):
        make_pair(root, f"Recording_{i + 1:03d}", wav_dir="Audio", bvh_dir="Motion", seed=i)


def beat(root: Path) -> None:
    make_pair(root / "2", "2_scott_0_1_1", seed=0)
    make_pair(root / "2", "2_scott_0_2_2", seed=1)
    make_pair(root / "4", "4_lawrence_0_1_1", seed=2)


LAYOUTS = {
    "split-folders": (split_folders, {"train/a": "train", "b": "train", "test/a": "test"}, {}),
    "genea2022": (genea2022, {"trn_2022_v1_000": "train", "trn_2022_v1_001": "train", "val_2022_v1_000": "val",
                              "tst_2022_v1_000": "test"}, {}),
    "genea2023": (genea2023, {f"{s}_2023_v0_{k:03d}_{r}": split for s, split, n in
                              (("trn", "train", 2), ("val", "val", 1), ("tst", "test", 1))
                              for k in range(n) for r in ("main-agent", "interloctr")}, {}),
    "trinity": (trinity, {f"Recording_{i:03d}": None for i in (1, 2, 3)}, {}),
    "beat": (beat, {"2_scott_0_1_1": None, "2_scott_0_2_2": None, "4_lawrence_0_1_1": None},
             {"2_scott_0_1_1": "2_scott", "2_scott_0_2_2": "2_scott", "4_lawrence_0_1_1": "4_lawrence"}),
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_layout_gives_pairs_splits_and_speakers(layout: str, tmp_path: Path) -> None:
    write, splits, speakers = LAYOUTS[layout]
    write(tmp_path)
    source = discover_pairs(tmp_path)
    assert source.layout == layout
    assert {p.name: p.split for p in source.pairs} == splits
    assert {p.name: p.speaker for p in source.pairs if p.speaker} == speakers
    if layout == "genea2023":
        # speech and motion are per role: each WAV goes with its own role's BVH
        for pair in source.pairs:
            assert pair.role in pair.name and pair.wav.stem == pair.bvh.stem
            assert pair.wav.parent.parent.name == pair.role == pair.bvh.parent.parent.name
    if layout == "genea2022":
        assert len(source.skipped) == 1 and "tst_2022_v1_001.wav" in source.skipped[0]


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_layout_builds_inspects_and_trains_without_a_manifest(layout: str, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    write, splits, speakers = LAYOUTS[layout]
    root = tmp_path / "corpus"
    write(root)
    assert corpus_cli(["inspect", str(root)]) == 0
    shown = capsys.readouterr().out
    assert f"layout {layout}, {len(splits)} pairs" in shown
    assert "gesture_humanoid" in shown and f"{SAMPLE_RATE} Hz" in shown
    for name, split in splits.items():
        assert f"  {name}: split {split or '-'}, speaker {speakers.get(name, '-')}" in shown
    for speaker in set(speakers.values()):
        assert speaker in shown.split("speakers: ")[1].splitlines()[0]

    assert corpus_cli(["build", str(root), "--jobs", "1"]) == 0
    built = capsys.readouterr().out
    assert f"layout {layout}" in built
    corpus = load_corpus(root / "corpus_cache")
    for sequence in corpus.sequences:
        if splits[sequence.name] is not None:
            assert sequence.split == splits[sequence.name]
        assert sequence.speaker == speakers.get(sequence.name)
    assert json.loads((root / "corpus_cache" / "corpus.json").read_text())["layout"] == layout

    model = tmp_path / "model.npz"
    assert train_cli([str(root), "-o", str(model), "--states", "3"]) == 0
    assert model.is_file()


def test_known_speaker_is_normalised_over_all_their_recordings(tmp_path: Path) -> None:
    beat(tmp_path)
    corpus = load_corpus(build_corpus(tmp_path).cache_dir)
    scott = [s for s in corpus.sequences if s.speaker == "2_scott"]
    # z-scores against the speaker's pooled syllables: over the speaker's recordings they have mean ~0
    voiced = np.concatenate([s.x_speaker_normalized[s.voiced_fraction > 0.5, 0] for s in scott])
    assert abs(float(voiced.mean())) < 0.5
    # the two takes differ in F0 (seeds 0 and 1: 120-180 Hz); against the pooled statistics the higher
    # voice stays higher, where per-recording z-scores would centre both
    raw_f0 = [float(np.median(s.x_raw[s.voiced_fraction > 0.5, 0])) for s in scott]
    z_f0 = [float(np.median(s.x_speaker_normalized[s.voiced_fraction > 0.5, 0])) for s in scott]
    assert (raw_f0[0] < raw_f0[1]) == (z_f0[0] < z_f0[1]) and abs(z_f0[0] - z_f0[1]) > 0.5
    per_recording = [float(np.median(s.x_recording_normalized[s.voiced_fraction > 0.5, 0])) for s in scott]
    assert abs(per_recording[0] - per_recording[1]) < abs(z_f0[0] - z_f0[1])
    (lawrence,) = [s for s in corpus.sequences if s.speaker == "4_lawrence"]
    assert not np.array_equal(lawrence.x_speaker_normalized, lawrence.x_recording_normalized)


def test_two_folders_for_one_split_and_unpaired_files_are_errors(tmp_path: Path) -> None:
    make_pair(tmp_path / "val", "a", wav_dir="wav", bvh_dir="bvh")
    make_pair(tmp_path / "dev", "b", wav_dir="wav", bvh_dir="bvh")
    with pytest.raises(CorpusError, match=r"folders '(dev|val)' and '(dev|val)' are both the val split"):
        discover_pairs(tmp_path)
    other = tmp_path / "other"
    make_pair(other / "train", "a", wav_dir="wav", bvh_dir="bvh")
    sf.write(other / "train" / "wav" / "lonely.wav", speech_like(1.0, 0), SAMPLE_RATE)
    with pytest.raises(MissingPartnerError, match=r"lonely\.wav: no matching lonely\.bvh"):
        discover_pairs(other)  # outside a challenge's test split a missing BVH is an error


def test_genea2023_layout_with_the_real_samples(tmp_path: Path, speech_dir: Path, mocap_dir: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """The two GENEA 2023 captures cut to real utterances, as main agent and interlocutor of a GENEA 2023 tree."""
    root = tmp_path / "genea2023"
    sample1 = read_bvh(mocap_dir / "genea2023_sample1.bvh")
    sample2 = read_bvh(mocap_dir / "genea2023_sample2.bvh")
    takes = [  # split, role, speech, motion, first frame
        ("trn", "main-agent", "jfk.wav", sample1, 0),
        ("trn", "interloctr", "arctic_a0007.wav", sample2, 0),
        ("trn", "main-agent", "the_north_wind_and_the_sun.wav", sample2, 400),
        ("val", "main-agent", "timit_LDC93S1.wav", sample1, 400),
        ("tst", "interloctr", "arctic_a0009.wav", sample2, 200),
    ]
    for k, (split, role, speech, motion, first) in enumerate(takes):
        stem = f"{split}_2023_v0_{k:03d}_{role}"
        (root / split / role / "wav").mkdir(parents=True, exist_ok=True)
        (root / split / role / "bvh").mkdir(parents=True, exist_ok=True)
        wav = root / split / role / "wav" / f"{stem}.wav"
        wav.write_bytes((speech_dir / speech).read_bytes())
        frames = round(sf.info(str(wav)).duration / motion.frame_time)
        cut = read_bvh(mocap_dir / Path(motion.source).name)
        cut.frames = motion.frames[first : first + frames]
        write_bvh(cut, root / split / role / "bvh" / f"{stem}.bvh")
    assert corpus_cli(["inspect", str(root)]) == 0
    shown = capsys.readouterr().out
    assert "layout genea2023, 5 pairs" in shown and "genea2023 (5 pairs)" in shown
    assert "roles: interloctr (2 pairs), main-agent (3 pairs)" in shown
    assert "16000 Hz" in shown and "44100 Hz" in shown
    assert "warning: mixed sample rates" in shown
    assert corpus_cli(["build", str(root), "--jobs", "1"]) == 0
    corpus = load_corpus(root / "corpus_cache")
    assert [len(corpus.train), len(corpus.val), len(corpus.test)] == [3, 1, 1]
    assert all(s.info["skeleton"]["name"] == "genea2023" and np.isfinite(s.y).all() for s in corpus.sequences)
    assert train_cli([str(root), "-o", str(tmp_path / "model.npz"), "--states", "4"]) == 0
