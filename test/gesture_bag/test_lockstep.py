"""Lockstep replay: the schedule follows rcl's timers, a replay's output depends on the bag alone, the
in-process replay of the model publishes the same horizons as the ROS nodes, and the planner gets the
bag's emphasis onsets in order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time as TimeMessage
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rclpy.time import Time
from std_msgs.msg import Header

from gesture_bag.bag_io import BagReader, BagWriter, MessageTypes, make_qos
from gesture_bag.lockstep_replay import (
    EMPHASIS_TOPIC,
    EMPHASIS_TYPE,
    HORIZON_TOPIC,
    SYLLABLE_TYPE,
    SYLLABLES_TOPIC,
    TRAJECTORY_TOPIC,
    VOICE_TOPIC,
    VOICE_TYPE,
    LockstepSchedule,
    TimerReplica,
    TopicDigest,
    rcl_next_call,
    replay_model,
)
from gesture_bag.speech_bag import speech_bag
from gesture_bringup.lockstep import default_config, read_node_parameters, run_lockstep
from gesture_interfaces.msg import SyllableProsody

NS = 1_000_000_000


def test_next_call_keeps_the_timer_grid_after_a_jump() -> None:
    assert rcl_next_call(100, 100, 100) == 200
    assert rcl_next_call(100, 1050, 100) == 1100  # jumped: the first grid time after now
    assert rcl_next_call(100, 1000, 100) == 1100  # exactly on the grid: the next one, never twice at one time
    assert rcl_next_call(1100, 1200, 100) == 1300  # one period late


def test_schedule_yields_messages_and_timer_calls_in_time_order() -> None:
    schedule = LockstepSchedule([1_050, 1_050, 1_230], {"tick": 100}, start_ns=1_000, end_ns=1_300)
    events = [(e.time_ns, list(e.messages), e.timers) for e in schedule]
    assert events == [(1_000, [], ("tick",)), (1_050, [0, 1], ()), (1_100, [], ("tick",)),
                      (1_200, [], ("tick",)), (1_230, [2], ()), (1_300, [], ("tick",))]


def test_timer_replica_agrees_with_an_rclpy_timer_on_a_sim_clock() -> None:
    context = Context()
    rclpy.init(context=context)
    try:
        node = Node("lockstep_timer_probe", context=context,
                    parameter_overrides=[Parameter("use_sim_time", value=True)])
        period = int(1e9 / 3)
        timer = node.create_timer(1.0 / 3.0, lambda: None)
        replica = TimerReplica(timer.timer_period_ns)
        assert replica.period_ns == period
        on_grid = 3000 * period  # a first reading exactly on the timer's grid, then a call one period late
        for now in (on_grid, on_grid, on_grid + 100, on_grid + 2 * period, 1000 * NS + 700_000_000,
                    3003 * period - 1, 3003 * period, 1002 * NS, 1002 * NS + 400_000_000):
            node.get_clock().set_ros_time_override(Time(nanoseconds=now))
            assert timer.is_ready() == replica.due(now), now
            assert timer.time_until_next_call() == replica.next_call_ns - now, now
            if replica.due(now):
                timer.handle.call_timer()
                replica.call(now)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _stamp(ns: int) -> TimeMessage:
    return TimeMessage(sec=ns // NS, nanosec=ns % NS)


@pytest.fixture(scope="module")
def syllable_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Eight seconds of speech-like syllables (varying prosody, two pauses), each published 30 ms after its end."""
    rng = np.random.default_rng(5)
    path = tmp_path_factory.mktemp("lockstep") / "speech"
    with BagWriter(path) as bag:
        bag.add_topic(SYLLABLES_TOPIC, SYLLABLE_TYPE, [make_qos()])
        t = 1000 * NS + 300_000_000
        for seq in range(28):
            length = int(rng.uniform(0.12, 0.3) * NS)
            if seq in (9, 19):
                t += int(1.2 * NS)  # a pause: the model predicts silence, the planner idles
            message = SyllableProsody(seq=seq, start=_stamp(t), end=_stamp(t + length), peak=_stamp(t + length // 2),
                                      mean_f0_hz=float(rng.uniform(100, 220)),
                                      mean_df0_dt_hz_per_s=float(rng.normal(0, 80)),
                                      mean_intensity_db=float(rng.uniform(55, 75)), voiced_fraction=0.8,
                                      normalized_f0=float(rng.normal()), normalized_df0_dt=float(rng.normal()),
                                      normalized_intensity=float(rng.normal()), normalization_calibrated=True)
            bag.write(SYLLABLES_TOPIC, t + length + 30_000_000, serialize_message(message))
            t += length
    return path


def test_lockstep_replay_twice_gives_the_same_output_and_the_in_process_model_the_same_horizons(
        syllable_bag: Path, tmp_path: Path) -> None:
    first = run_lockstep(syllable_bag, output=tmp_path / "first")
    second = run_lockstep(syllable_bag, rate=20.0)  # a paced run: pacing changes when, never what
    assert first.counts[SYLLABLES_TOPIC] == 28
    assert first.counts[HORIZON_TOPIC] > 28 and first.counts[TRAJECTORY_TOPIC] > 50
    assert first.counts == second.counts
    assert first.digests == second.digests
    in_process = replay_model(syllable_bag, read_node_parameters(default_config("gesture_model.yaml"),
                                                                 "gesture_model"))
    assert (in_process.syllables, in_process.dropped) == (28, 0)
    assert in_process.digest.hexdigest() == first.digests[HORIZON_TOPIC]
    with BagReader(tmp_path / "first") as reader:  # the recording holds what was hashed, in order
        recorded = TopicDigest("gesture_interfaces/msg/MotionHorizon")
        for message in reader.messages([HORIZON_TOPIC]):
            recorded.add(message.data)
        assert recorded.hexdigest() == first.digests[HORIZON_TOPIC]
        assert reader.topics[TRAJECTORY_TOPIC].message_count == first.counts[TRAJECTORY_TOPIC]


@pytest.fixture(scope="module")
def emphasis_bag(syllable_bag: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[int]]:
    """:func:`syllable_bag` with emphasis onsets, as the prosody node publishes them (stamp = the onset), 4 ms
    after the peaks of syllables 7, 14 and 24 (inside speech, after the planner has started, a second or more
    apart); and the onsets (ns)."""
    path = tmp_path_factory.mktemp("lockstep") / "emphasis"
    store = MessageTypes().typestore
    with BagReader(syllable_bag) as reader, BagWriter(path) as bag:
        bag.add_topic(SYLLABLES_TOPIC, SYLLABLE_TYPE, [make_qos()])
        bag.add_topic(EMPHASIS_TOPIC, EMPHASIS_TYPE, [make_qos()])
        records = [(m.timestamp_ns, m.topic, bytes(m.data)) for m in reader.messages([SYLLABLES_TOPIC])]
        peaks = [store.deserialize_cdr(data, SYLLABLE_TYPE).peak for _, _, data in records]
        onsets = [peaks[k].sec * NS + peaks[k].nanosec + 4_000_000 for k in (7, 14, 24)]
        records += [(t, EMPHASIS_TOPIC, serialize_message(Header(stamp=_stamp(t)))) for t in onsets]
        for t, topic, data in sorted(records, key=lambda r: r[0]):
            bag.write(topic, t, data)
    return path, onsets


def test_lockstep_replay_strikes_at_the_emphasis_onsets_and_the_model_agrees_in_process(
        syllable_bag: Path, emphasis_bag: tuple[Path, list[int]], tmp_path: Path) -> None:
    """The planner gets each onset at its bag time and re-plans from there (a trajectory starting within one
    point of it), the same on every run; the model does not hear them: its horizons are those of the bag without
    onsets and of the in-process replay."""
    bag, onsets = emphasis_bag
    first = run_lockstep(bag, output=tmp_path / "first")
    second = run_lockstep(bag, rate=20.0)
    plain = run_lockstep(syllable_bag)
    assert first.counts[EMPHASIS_TOPIC] == len(onsets) and first.counts == second.counts
    assert first.digests == second.digests
    assert first.digests[HORIZON_TOPIC] == plain.digests[HORIZON_TOPIC]
    assert first.digests[TRAJECTORY_TOPIC] != plain.digests[TRAJECTORY_TOPIC]  # the onsets act
    in_process = replay_model(bag, read_node_parameters(default_config("gesture_model.yaml"),
                                                                 "gesture_model"))
    assert in_process.digest.hexdigest() == first.digests[HORIZON_TOPIC]
    store = MessageTypes().typestore
    with BagReader(tmp_path / "first") as reader:
        assert reader.topics[EMPHASIS_TOPIC].message_count == len(onsets)
        starts = [store.deserialize_cdr(m.data, "trajectory_msgs/msg/JointTrajectory").header.stamp
                  for m in reader.messages([TRAJECTORY_TOPIC])]
    first_points = np.array([stamp.sec * NS + stamp.nanosec for stamp in starts])
    for t in onsets:
        assert np.any((first_points > t) & (first_points <= t + 10_000_000 + 1000)), f"no re-plan at {t} ns"


def test_speech_bag_repeats_the_analysed_syllables_one_recording_apart(tmp_path: Path) -> None:
    rate = 16000
    t = np.arange(int(2.0 * rate)) / rate
    envelope = np.clip(np.sin(2 * np.pi * 2.5 * t), 0, None) ** 2  # five bursts: syllable-like intensity peaks
    samples = 0.3 * envelope * np.sin(2 * np.pi * 150 * t) + 1e-3 * np.random.default_rng(0).normal(size=t.size)
    bag = speech_bag(samples, rate, tmp_path / "bag", repeats=3)
    store = MessageTypes().typestore
    with BagReader(bag) as reader:
        rows = [(m.timestamp_ns, store.deserialize_cdr(m.data, SYLLABLE_TYPE))
                for m in reader.messages([SYLLABLES_TOPIC])]
        voice = [(m.timestamp_ns, store.deserialize_cdr(m.data, VOICE_TYPE).data)
                 for m in reader.messages([VOICE_TOPIC])]
    assert len(rows) % 3 == 0 and len(rows) >= 3
    n = len(rows) // 3
    assert [m.seq for _, m in rows] == list(range(3 * n))
    for k in range(n):
        (arrival, a), (later, b) = rows[k], rows[k + n]
        assert later - arrival == 2 * NS
        assert (b.start.sec - a.start.sec) * NS + b.start.nanosec - a.start.nanosec == 2 * NS
        assert a.mean_f0_hz == b.mean_f0_hz
        assert arrival > a.end.sec * NS + a.end.nanosec  # published after its end
    # the voice activity as the node publishes it: changes only, on first, off at the end of each recording
    assert len(voice) % 3 == 0 and len(voice) >= 6
    states = [active for _, active in voice]
    assert states == [k % 2 == 0 for k in range(len(states))]
    assert voice[len(voice) // 3][0] - voice[0][0] == 2 * NS


def _bursts_with_a_pause(rate: int) -> np.ndarray:
    """1.5 s of syllable-like bursts, 1.2 s of silence, 1.5 s of bursts."""
    t = np.arange(int(1.5 * rate)) / rate
    bursts = np.clip(np.sin(2 * np.pi * 2.5 * t), 0, None) ** 2 * np.sin(2 * np.pi * 150 * t) * 0.3
    samples = np.concatenate([bursts, np.zeros(int(1.2 * rate)), bursts])
    return samples + 1e-3 * np.random.default_rng(0).normal(size=samples.size)


def test_lockstep_replays_the_voice_activity_and_the_model_starts_the_silence_when_the_voice_stops(
        tmp_path: Path) -> None:
    """The live model starts a silence when the prosody node's voice activity turns off; a lockstep replay of a
    bag that recorded it does the same, in the ROS graph and in-process alike."""
    bag = speech_bag(_bursts_with_a_pause(16000), 16000, tmp_path / "bag")
    result = run_lockstep(bag, output=tmp_path / "replayed")
    in_process = replay_model(bag, read_node_parameters(default_config("gesture_model.yaml"), "gesture_model"))
    assert in_process.digest.hexdigest() == result.digests[HORIZON_TOPIC]
    store = MessageTypes().typestore
    with BagReader(tmp_path / "replayed") as reader:
        offs = [m.timestamp_ns for m in reader.messages([VOICE_TOPIC])
                if not store.deserialize_cdr(m.data, VOICE_TYPE).data]
        silent = {m.timestamp_ns for m in reader.messages([HORIZON_TOPIC])
                  if store.deserialize_cdr(m.data, "gesture_interfaces/msg/MotionHorizon").in_silence}
    assert len(offs) >= 2  # the pause and the end
    for off in offs:  # a silent horizon at the very event of each voice-off, not a timeout later
        assert off in silent, f"no in_silence horizon at the voice-off at {off} ns"


def test_a_bag_without_speech_is_refused_naming_the_topic(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "empty") as bag:
        bag.add_topic(TRAJECTORY_TOPIC, "trajectory_msgs/msg/JointTrajectory", [make_qos()])
    with pytest.raises(ValueError, match="/speech/syllables"):
        replay_model(tmp_path / "empty", {})
