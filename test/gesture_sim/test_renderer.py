"""Offscreen rendering, PNG snapshots and the MP4 writer with an audio track."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest
import soundfile

from gesture_motion.character import load_rest_pose
from gesture_sim.model import HumanoidModel
from gesture_sim.renderer import Renderer, VideoWriter
from gesture_sim.simulation import Simulation


@pytest.fixture(scope="module")
def humanoid() -> HumanoidModel:
    return Simulation().humanoid


def test_frames_show_the_character_and_follow_its_pose(humanoid: HumanoidModel) -> None:
    with Renderer(humanoid.model) as renderer:
        humanoid.reset(humanoid.pose_vector(load_rest_pose()))
        rest = renderer.render(humanoid.data)
        assert rest.shape == (240, 320, 3) and rest.dtype == np.uint8
        raised = dict(load_rest_pose(), left_shoulder_x=0.5, right_shoulder_x=-0.5)
        humanoid.reset(humanoid.pose_vector(raised))
        arms_up = renderer.render(humanoid.data)
    assert rest.std() > 10  # not a blank frame
    changed = np.abs(rest.astype(int) - arms_up.astype(int)).sum(axis=2) > 30
    assert changed.mean() > 0.01  # the raised arms moved pixels


def test_snapshot_writes_a_png(humanoid: HumanoidModel, tmp_path: Path) -> None:
    with Renderer(humanoid.model, 160, 120) as renderer:
        path = renderer.snapshot(humanoid.data, tmp_path / "sub" / "shot.png")
    assert iio.imread(path).shape == (120, 160, 3)


def test_video_with_audio_track(humanoid: HumanoidModel, tmp_path: Path) -> None:
    wav = tmp_path / "tone.wav"
    soundfile.write(wav, 0.2 * np.sin(2 * np.pi * 440 * np.arange(16000) / 16000), 16000)
    video_path = tmp_path / "clip.mp4"
    with Renderer(humanoid.model) as renderer, VideoWriter(video_path, 10, 320, 240, audio_path=wav) as video:
        for _ in range(10):
            video.append(renderer.render(humanoid.data))
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video_path))
    assert frames == 10 and seconds == pytest.approx(1.0, abs=0.05)
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video_path)], capture_output=True, text=True)
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr


def test_video_writer_bad_input(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"missing\.wav"):
        VideoWriter(tmp_path / "a.mp4", 10, 64, 48, audio_path=tmp_path / "missing.wav")
    with VideoWriter(tmp_path / "b.mp4", 10, 64, 48) as video, pytest.raises(ValueError, match="64x48"):
        video.append(np.zeros((10, 10, 3), np.uint8))


def test_video_longer_than_its_audio_ends_with_the_audio_and_stays_valid(
    humanoid: HumanoidModel, tmp_path: Path
) -> None:
    """ffmpeg's -shortest closes the pipe at the audio's end: frames after it are dropped, no OSError."""
    wav = tmp_path / "short.wav"
    soundfile.write(wav, 0.2 * np.sin(2 * np.pi * 440 * np.arange(8000) / 16000), 16000)  # 0.5 s
    video_path = tmp_path / "long.mp4"
    with Renderer(humanoid.model) as renderer, VideoWriter(video_path, 10, 320, 240, audio_path=wav) as video:
        frame = renderer.render(humanoid.data)
        taken = [video.append(frame) for _ in range(80)]  # 8 s of video for 0.5 s of audio
    assert video.audio_ended and taken[0] and not taken[-1]
    assert video.frames_written == taken.count(True) < 80
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video_path))
    assert seconds == pytest.approx(0.5, abs=0.15) and frames >= 4
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video_path)], capture_output=True, text=True)
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr
