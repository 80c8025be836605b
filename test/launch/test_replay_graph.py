"""The README's replay recipe: a recorded run's syllables through model, planner and simulator, recorded again.

The recorded bag here is a run's bag as the recorder writes it: syllables, the old run's horizons (named
``recorded run``, so an echo is recognisable), its trajectories and joint states. By default the player
replays only the inputs, so the new bag holds the live model's horizons, each once, and none of the old
ones; ``replay_topics:=`` (empty: every topic) brings the echo back, which shows what the default prevents.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from builtin_interfaces.msg import Duration, Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from gesture_bag.bag_io import BagReader, BagWriter, make_qos
from gesture_interfaces.msg import MotionHorizon, SyllableProsody

pytestmark = [pytest.mark.ros, pytest.mark.slow]

START_S = 1000.0
SYLLABLE_PERIOD_S = 0.25
N_SYLLABLES = 12
RECORDED_HORIZON_PERIOD_S = 0.1
RECORDED_MODEL = "recorded run"
_PUBLISHED = re.compile(r"\[gesture_model\].* (\d+) horizons published;")


def _time(seconds: float) -> Time:
    return Time(sec=int(seconds), nanosec=round((seconds % 1) * 1e9))


@pytest.fixture(scope="module")
def recorded_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "recorded"
    reliable = [make_qos("reliable", "volatile", 100)]
    end_s = START_S + N_SYLLABLES * SYLLABLE_PERIOD_S
    with BagWriter(path) as bag:
        bag.add_topic("/speech/syllables", "gesture_interfaces/msg/SyllableProsody", reliable)
        bag.add_topic("/gesture/horizon", "gesture_interfaces/msg/MotionHorizon", reliable)
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", reliable)
        messages: list[tuple[float, str, bytes]] = []
        for seq in range(N_SYLLABLES):
            end = START_S + (seq + 1) * SYLLABLE_PERIOD_S
            syllable = SyllableProsody(
                header=Header(stamp=_time(end), frame_id="voice_0"), seq=seq, start=_time(end - 0.2),
                end=_time(end), peak=_time(end - 0.1), mean_f0_hz=120.0 + 10.0 * (seq % 3),
                mean_df0_dt_hz_per_s=5.0, mean_intensity_db=60.0 + seq % 4, voiced_fraction=0.8,
                normalized_f0=0.1 * (seq % 3), normalized_df0_dt=0.0, normalized_intensity=0.1 * (seq % 4),
                normalization_calibrated=False)
            messages.append((end + 0.03, "/speech/syllables", serialize_message(syllable)))
        t = START_S
        while t < end_s:
            horizon = MotionHorizon(header=Header(stamp=_time(t)), first_step_stamp=_time(t),
                                    step_period=Duration(nanosec=100_000_000), model_name=RECORDED_MODEL)
            messages.append((t, "/gesture/horizon", serialize_message(horizon)))
            states = JointState(header=Header(stamp=_time(t)), name=["recorded_joint"], position=[0.0])
            messages.append((t, "/joint_states", serialize_message(states)))
            t += RECORDED_HORIZON_PERIOD_S
        for stamp_s, topic, data in sorted(messages, key=lambda m: m[0]):
            bag.write(topic, round(stamp_s * 1e9), data)
    return path


def _replay(bag: Path, output: Path, *arguments: str) -> tuple[list[MotionHorizon], list[JointState], int]:
    """The README's recipe; the new bag's horizons and joint states, and how many horizons the model published."""
    result = subprocess.run(
        [sys.executable, "-m", "gesture_bringup.run_graph", "replay", f"bag:={bag}", f"bag_output:={output}",
         "publish_clock:=true", "use_sim_time:=true", *arguments],
        capture_output=True, text=True, timeout=240,
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr
    # the bag is the graph's source: it starts once model, planner and simulator subscribed to their inputs
    lines = result.stdout.splitlines()
    ready = next(i for i, line in enumerate(lines) if line.startswith("[run_graph] ready (subscribed): gesture_model"))
    assert ready < next(i for i, line in enumerate(lines) if line.startswith("[run_graph] started bag_player"))
    published = [int(m.group(1)) for m in _PUBLISHED.finditer(result.stdout)]
    assert published, result.stdout[-4000:]
    with BagReader(output) as reader:
        horizons = [deserialize_message(m.data, MotionHorizon) for m in reader.messages(["/gesture/horizon"])]
        states = [deserialize_message(m.data, JointState) for m in reader.messages(["/joint_states"])]
    return horizons, states, published[-1]


def test_replay_records_each_live_horizon_once_and_no_recorded_one(recorded_bag: Path, tmp_path: Path) -> None:
    horizons, states, published = _replay(recorded_bag, tmp_path / "replayed")
    assert published > N_SYLLABLES  # one after each syllable and one per grid step
    assert len(horizons) == published  # each live horizon recorded once
    assert all(h.model_name != RECORDED_MODEL for h in horizons)
    assert states and all("recorded_joint" not in s.name for s in states)


def test_replaying_every_topic_on_request_brings_the_recorded_horizons_back(recorded_bag: Path,
                                                                            tmp_path: Path) -> None:
    with BagReader(recorded_bag) as reader:
        recorded = reader.topics["/gesture/horizon"].message_count
    horizons, _, published = _replay(recorded_bag, tmp_path / "echo", "replay_topics:=")
    assert sum(h.model_name == RECORDED_MODEL for h in horizons) == recorded
    assert sum(h.model_name != RECORDED_MODEL for h in horizons) == published
