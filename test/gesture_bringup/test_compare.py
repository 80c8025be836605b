"""gesture-compare: one MP4 (speech + a labelled grid of six conditions) and a PNG strip from a corpus and a model."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest
from corpus_files import character_motion, make_pair
from PIL import Image

from gesture_bringup.compare import (
    CONDITIONS,
    HorizonUpdate,
    online_schedule,
    planned_positions,
    retargeted_positions,
)
from gesture_bringup.compare_cli import main
from gesture_bringup.compare_video import band_height, label_band, strip_image
from gesture_model.model_io import load_model, read_metadata, save_model
from gesture_model.train_cli import main as train_main
from gesture_motion.character_skeleton import SKELETON_MAP_NAME, load_character_skeleton
from motion_planner.joint_map import load_joint_map
from motion_planner.segment_library import build_library_from_bvh

TILE_W, TILE_H, FPS = 96, 72, 10


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A train/test layout (two 12 s training takes, one 6 s test take) and a 3-state remapped HMM trained on it."""
    root = tmp_path_factory.mktemp("compare_corpus")
    for name, seconds, seed in (("talk_a", 12.0, 0), ("talk_b", 12.0, 1)):
        make_pair(root / "train", name, seconds, wav_dir="wav", bvh_dir="bvh", seed=seed)
    make_pair(root / "test", "talk_c", 6.0, wav_dir="wav", bvh_dir="bvh", seed=2)
    model = root / "model.npz"
    assert train_main([str(root), "-o", str(model), "--states", "3", "--quiet"]) == 0
    return root / "corpus_cache", model


def test_video_has_the_speech_and_six_labelled_tiles(corpus: tuple[Path, Path], tmp_path: Path) -> None:
    cache, model = corpus
    video, strip = tmp_path / "cmp.mp4", tmp_path / "cmp.png"
    assert main([str(cache), "--model", str(model), "-o", str(video), "--strip", str(strip), "--start", "1.0",
                 "--duration", "1.5", "--fps", str(FPS), "--tile", f"{TILE_W}x{TILE_H}", "--quiet"]) == 0
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == 15 and seconds == pytest.approx(1.5, abs=0.1)
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(video)],
                           capture_output=True, text=True)
    assert "Audio: aac" in probe.stderr
    images = iio.imread(video)
    assert images.shape[1:] == (2 * TILE_H, 3 * TILE_W, 3)  # 3 x 2 grid of 96x72 tiles

    def tile(image: np.ndarray, k: int) -> np.ndarray:
        r, c = divmod(k, 3)
        return image[r * TILE_H:(r + 1) * TILE_H, c * TILE_W:(c + 1) * TILE_W].astype(float)

    band = band_height(TILE_H)
    expected = [label_band(label, TILE_W, band).astype(float) for _, label in CONDITIONS]
    for k in range(len(CONDITIONS)):  # every tile carries its own label, not another's
        shown = tile(images[0], k)[:band]
        errors = [np.mean((shown - e) ** 2) for e in expected]
        assert int(np.argmin(errors)) == k
    bodies = [np.stack([tile(image, k)[band:] for image in images]) for k in range(len(CONDITIONS))]
    for body in bodies:  # every tile moves
        assert np.abs(body[-1] - body[0]).mean() > 0.2
    # the retargeted capture is not what the planner made of its parameters
    assert np.abs(bodies[0] - bodies[1]).mean() > 0.5
    with Image.open(strip) as png:
        assert png.width > 6 * TILE_W // 2 and png.height > len(CONDITIONS) * TILE_H // 2


def test_retargeting_gives_back_the_characters_own_hinge_angles(tmp_path: Path) -> None:
    """A BVH on the character's skeleton, retargeted through the joint map, is the character's motion itself."""
    motion = character_motion(4.0)
    skeleton = load_character_skeleton()
    library = build_library_from_bvh([motion], skeleton=SKELETON_MAP_NAME)
    joint_map = load_joint_map("character")
    times = np.arange(motion.n_frames) * motion.frame_time
    positions = retargeted_positions(library, joint_map, times)
    truth = skeleton.hinge_angles(motion)
    columns = [skeleton.hinge_names.index(name) for name in joint_map.joint_names]
    np.testing.assert_allclose(positions, truth[:, columns], atol=1e-6)


def test_online_horizons_are_causal(corpus: tuple[Path, Path]) -> None:
    """The horizon handed over after step k depends on x_0..x_k only, and starts at step k + 1."""
    _, model_path = corpus
    model = load_model(model_path)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(12, 3))  # the model's x: per-speaker z-scores
    changed = x.copy()
    changed[6:] += [2.0, -2.0, 2.0]
    for mode in ("alpha", "gamma", "alpha_gamma"):
        first = online_schedule(model, x, 0.0, 1 / 3, mode, "posterior_mean")
        second = online_schedule(model, changed, 0.0, 1 / 3, mode, "posterior_mean")
        assert [u.time_s for u in first] == pytest.approx([(k + 1) / 3 for k in range(12)])
        assert all(u.first_step_time_s == u.time_s for u in first)
        for k in range(6):
            np.testing.assert_array_equal(first[k].means, second[k].means)
        assert any(not np.allclose(first[k].means, second[k].means) for k in range(6, 12))


def test_the_planner_sees_a_horizon_only_from_its_arrival() -> None:
    """Until a horizon's time the stream is what it would be without it (idle); after it, it differs."""
    library = build_library_from_bvh([character_motion(8.0)], skeleton=SKELETON_MAP_NAME)
    joint_map = load_joint_map("character")
    times = np.arange(1, 61) / 20  # 0.05 .. 3 s
    busiest = library.parameters[np.argmax(library.parameters[:, 1])]  # the fastest segment's parameters
    update = HorizonUpdate(1.5, np.tile(busiest, (9, 1)), np.zeros((9, 5)), 1.5, 1 / 3)
    idle = planned_positions(library, joint_map, [], times)
    fed = planned_positions(library, joint_map, [update], times)
    before = times < 1.5
    np.testing.assert_array_equal(fed[before], idle[before])
    assert not np.allclose(fed[~before], idle[~before])


def test_strip_has_one_row_per_condition_and_one_column_per_time() -> None:
    colours = [(200, 0, 0), (0, 200, 0), (0, 0, 200)]
    frames = [[np.full((40, 60, 3), colour, dtype=np.uint8) for colour in colours] for _ in range(4)]
    strip = strip_image(frames, ["one", "two", "three"], [0.5, 1.0, 1.5, 2.0], scale=0.5).convert("RGB")
    pixels = np.asarray(strip)
    # bottom-right corner: the last row's colour in the last column; the row above it the middle colour
    assert tuple(pixels[-5, -5]) == pytest.approx(colours[2], abs=8)
    assert tuple(pixels[-25, -5]) == pytest.approx(colours[1], abs=8)
    assert tuple(pixels[-45, -5]) == pytest.approx(colours[0], abs=8)
    assert strip.height - 3 * 20 > 0 and (strip.width - 4 * 30) > 0  # header and label column around the tiles


def _run_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main([*argv, "--quiet"]) == 2
    return capsys.readouterr().err


def test_a_missing_or_training_take_is_named(corpus: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    cache, model = corpus
    err = _run_error([str(cache), "--model", str(model), "--take", "talk_z"], capsys)
    assert "take 'talk_z' is not in the corpus" in err and "test takes: talk_c" in err
    err = _run_error([str(cache), "--model", str(model), "--take", "talk_a"], capsys)
    assert "take 'talk_a' is in the train split, not a test take" in err


def test_a_model_of_another_corpus_or_grid_is_refused(corpus: tuple[Path, Path], tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    cache, model_path = corpus
    model, settings = load_model(model_path), read_metadata(model_path).settings
    other = save_model(model, tmp_path / "other.npz", corpus_hash="0" * 64, settings=settings)
    err = _run_error([str(cache), "--model", str(other)], capsys)
    assert f"model file {other} was trained on another corpus" in err and "--other-corpus" in err
    assert main([str(cache), "--model", str(other), "--other-corpus", "-o", str(tmp_path / "other.mp4"),
                 "--duration", "0.2", "--fps", "10", "--tile", "32x24", "--quiet"]) == 0  # allowed when asked for
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "other.mp4"))[0] == 2
    coarse = save_model(model, tmp_path / "coarse.npz", corpus_hash=read_metadata(model_path).corpus_hash,
                        settings={**settings, "steps_per_second": 2.0})
    err = _run_error([str(cache), "--model", str(coarse)], capsys)
    assert "trained on a grid of 2.0 steps/s" in err and "has 3.0" in err
    err = _run_error([str(cache), "--model", str(tmp_path / "absent.npz")], capsys)
    assert "absent.npz: no such file" in err


@pytest.mark.filterwarnings("ignore:Number of distinct clusters")  # k-means on a tiny corpus
def test_a_crf_is_refused(corpus: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cache, _ = corpus
    crf = tmp_path / "crf.npz"
    assert train_main([str(cache), "-o", str(crf), "--model", "crf-continuous", "--quiet"]) == 0
    capsys.readouterr()
    err = _run_error([str(cache), "--model", str(crf)], capsys)
    assert "has no online α_t/γ_t inference" in err


def test_moved_corpus_files_are_named(corpus: tuple[Path, Path], tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    cache, model = corpus
    root = cache.parent
    moved = tmp_path / "moved.wav"
    wav = root / "test" / "wav" / "talk_c.wav"
    shutil.move(wav, moved)
    try:
        err = _run_error([str(cache), "--model", str(model)], capsys)
    finally:
        shutil.move(moved, wav)
    assert f"take 'talk_c': its WAV {wav} (listed in corpus.json) no longer exists" in err


def test_a_library_in_another_reading_is_refused(corpus: tuple[Path, Path], tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    cache, model = corpus
    printed = build_library_from_bvh([character_motion(6.0)], skeleton=SKELETON_MAP_NAME, reading="printed")
    path = printed.save(tmp_path / "printed.npz")
    err = _run_error([str(cache), "--model", str(model), "--library", str(path)], capsys)
    assert f"library {path}: its parameters are in the 'printed' reading, the model predicts the 'magnitude' one" in err
