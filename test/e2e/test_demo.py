"""The one-command demo end to end: a short utterance through the real node graph, then its three outputs.

Runs ``gesture_bringup.demo`` (what ``scripts/demo.sh`` executes after the setup) on the project's one-phrase
utterance (about 4 s) with a small video, and checks what a user gets: an MP4 with a video and an audio
stream, a rosbag2 MCAP with every pipeline topic at plausible rates, a plot, and a character that moves
more while it speaks than before.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def demo_output(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo") / "run"
    result = subprocess.run(
        [sys.executable, "-m", "gesture_bringup.demo", "--phrases", "1", "-o", str(out),
         "--width", "160", "--height", "120", "--fps", "15"],
        capture_output=True, text=True, timeout=400, cwd=REPO,  # a bound on a hung demo, not a speed check
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


def _streams(video: Path) -> tuple[list[str], float]:
    import imageio_ffmpeg

    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(video)],
                           capture_output=True, text=True)
    kinds = re.findall(r"Stream #\d+:\d+\S*: (Video|Audio)", probe.stderr)
    match = re.search(r"Duration: (\d+):(\d+):([\d.]+)", probe.stderr)
    assert match, probe.stderr
    hours, minutes, seconds = match.groups()
    return kinds, 3600 * int(hours) + 60 * int(minutes) + float(seconds)


@pytest.mark.ros
@pytest.mark.slow
def test_demo_writes_a_video_with_the_speech_on_its_audio_track(demo_output: Path) -> None:
    kinds, duration_s = _streams(demo_output / "demo.mp4")
    assert sorted(kinds) == ["Audio", "Video"]
    import soundfile as sf

    speech_s = sf.info(str(demo_output / "speech.wav")).duration
    summary = json.loads((demo_output / "summary.json").read_text())
    # the video starts half a second before the speech and lasts until the graph stopped after it
    assert summary["audio_offset_in_video_s"] == pytest.approx(0.5, abs=1e-3)
    assert duration_s >= speech_s
    # every online syllable stamp is the offline analysis' audio time plus one origin: alignment is exact
    assert summary["audio_origin_deviation_ms"] < 1.0


@pytest.mark.ros
@pytest.mark.slow
def test_demo_bag_holds_every_pipeline_topic_at_plausible_rates(demo_output: Path) -> None:
    from rosbags.rosbag2 import Reader

    with Reader(demo_output / "bag") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        duration_s = reader.duration * 1e-9
        assert {c.msgtype for c in reader.connections} >= {
            "gesture_interfaces/msg/SyllableProsody", "gesture_interfaces/msg/MotionHorizon",
            "trajectory_msgs/msg/JointTrajectory", "sensor_msgs/msg/JointState"}
    assert list((demo_output / "bag").glob("*.mcap"))
    assert counts["/speech/syllables"] >= 5  # one phrase of about ten words
    # the voice turned on and off at least once: a replay's model hears the silence as the live one did
    assert counts["/speech/voice_activity"] >= 2
    from gesture_bringup.run_analysis import load_run

    # the file starts only once model and recorder listen: no syllable is missing from the bag
    run = load_run(demo_output / "bag")
    seq = run.syllables.seq.tolist()
    assert seq == list(range(len(seq)))
    # ...and the speech starts once the recorder hears model and planner: their streams are there before it
    assert run.horizons.stamp_ns.min() < run.syllables.start_ns.min()
    assert run.trajectories.stamp_ns.min() < run.syllables.start_ns.min()
    # horizons at least on the 3 steps/s grid while the model ran; streams at ~100 Hz
    assert counts["/gesture/horizon"] >= 2 * duration_s * 0.5
    assert counts["/joint_states"] >= 50 * duration_s
    assert counts["/joint_trajectory"] >= 30 * duration_s


@pytest.mark.ros
@pytest.mark.slow
def test_demo_character_gestures_while_speaking_and_the_plot_exists(demo_output: Path) -> None:
    from gesture_bringup.run_analysis import joint_speed, load_run

    run = load_run(demo_output / "bag")
    summary = json.loads((demo_output / "summary.json").read_text())
    speech_start = summary["video_start_ros_ns"] + round(summary["audio_offset_in_video_s"] * 1e9)
    js = run.joint_states
    speed = joint_speed(js, [n for n in js.names if "shoulder" in n or "elbow" in n])
    before = speed[js.stamp_ns < speech_start]
    during = speed[(js.stamp_ns >= speech_start) & (js.stamp_ns <= run.syllables.end_ns.max() + 1_000_000_000)]
    assert during.size and before.size
    assert np.percentile(during, 90) > 2 * np.percentile(before, 90)
    plot = demo_output / "plot.png"
    assert plot.is_file() and plot.stat().st_size > 20_000


@pytest.mark.ros
@pytest.mark.slow
def test_demo_replays_its_own_bag_with_the_same_syllables_and_speech(demo_output: Path, tmp_path: Path) -> None:
    from gesture_bringup.run_analysis import load_run

    out = tmp_path / "replay"
    result = subprocess.run(
        [sys.executable, "-m", "gesture_bringup.demo", "--bag", str(demo_output / "bag"), "-o", str(out),
         "--width", "160", "--height", "120", "--fps", "15"],
        capture_output=True, text=True, timeout=400, cwd=REPO,  # a busy machine may restart the player twice
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    original, replayed = load_run(demo_output / "bag").syllables, load_run(out / "bag").syllables
    assert replayed.seq.tolist() == original.seq.tolist()
    # same features, same spacing in time, only moved
    assert replayed.mean_intensity_db.tolist() == original.mean_intensity_db.tolist()
    assert np.diff(replayed.end_ns).tolist() == np.diff(original.end_ns).tolist()
    kinds, _ = _streams(out / "demo.mp4")
    assert sorted(kinds) == ["Audio", "Video"]  # the demo folder's speech.wav, aligned again
    assert json.loads((out / "summary.json").read_text())["audio_origin_deviation_ms"] < 1.0
    assert load_run(out / "bag").horizons.stamp_ns.size > 0
