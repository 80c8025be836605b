"""Lockstep replay, ROS-free: the schedule of a replay whose output is a function of the bag alone, the
in-process replay of the model on it, and digests of what was recorded.

A free-running replay (``bag_player`` with ``/clock`` at a rate) lets every node compute when its messages
happen to arrive, so its output depends on the machine's load. In lockstep the replay's ROS time
advances from *event* to *event* and only once every node has consumed what was due:

* the replayed messages are the syllables and, when the bag has them, the prosody node's voice activity
  (the model starts a silence when the voice stops, as it does live) and its emphasis onsets (the planner
  strikes a beat on each, as it does live; the model does not hear them);
* the events are the bag time of every replayed message and every call of the nodes' ROS-clock timers
  (the model's grid tick, the lockstep planner's tick), from the bag's first message to ``tail_s``
  after its last; :class:`LockstepSchedule` yields them in time order, each with the messages and timers
  due then;
* at one event the order is fixed: the model's timer, then the messages due (the model takes them, the
  planner its onsets), then the planner's timer (it applies the horizons and onsets received so far, in the
  order they came, then streams). The messages due at one event are taken in bag order
  (:func:`runs_by_topic`). The ROS driver
  (:mod:`gesture_bringup.lockstep`) sets each node's clock to the event in that order and spins until
  the counts of messages sent and taken agree;
* timers follow rcl's rule (:func:`rcl_next_call`): a timer created while ROS time is 0 (a sim-time node
  before its first clock reading) is due at multiples of its period, fires once at the first reading,
  then at the next multiple after each call.

:func:`replay_model` is the same replay without ROS: the model node's core
(:class:`gesture_model.synthesis_session.SynthesisSession`) called at the schedule's times, its horizons
serialised as the node publishes them, so its :class:`TopicDigest` equals the ROS replay's.
"""

from __future__ import annotations

import bisect
import hashlib
import itertools
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

NS_PER_S = 1_000_000_000
SYLLABLES_TOPIC = "/speech/syllables"
VOICE_TOPIC = "/speech/voice_activity"
EMPHASIS_TOPIC = "/speech/emphasis"
HORIZON_TOPIC = "/gesture/horizon"
TRAJECTORY_TOPIC = "/joint_trajectory"
SYLLABLE_TYPE = "gesture_interfaces/msg/SyllableProsody"
VOICE_TYPE = "std_msgs/msg/Bool"
EMPHASIS_TYPE = "std_msgs/msg/Header"
HORIZON_TYPE = "gesture_interfaces/msg/MotionHorizon"
TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"


def timer_period_ns(period_s: float) -> int:
    """A timer period as rclpy stores it (``create_timer`` truncates to integer nanoseconds)."""
    return int(float(period_s) * NS_PER_S)


def rcl_next_call(next_call_ns: int, now_ns: int, period_ns: int) -> int:
    """rcl's next call time after a call at ``now_ns``: one period on, or, if that is not after ``now_ns``
    (the call was late, the clock jumped), the first time after ``now_ns`` on the timer's grid of periods
    (as measured on rclpy timers, ``test_lockstep.py``: a timer is never due twice at one time)."""
    next_call_ns += period_ns
    if next_call_ns <= now_ns:
        next_call_ns += (1 + (now_ns - next_call_ns) // period_ns) * period_ns
    return next_call_ns


@dataclass
class TimerReplica:
    """When a ROS-clock timer of ``period_ns`` created at ROS time ``created_ns`` is due."""

    period_ns: int
    created_ns: int = 0
    next_call_ns: int = field(init=False)

    def __post_init__(self) -> None:
        if self.period_ns <= 0:
            raise ValueError(f"timer period must be > 0 ns, got {self.period_ns}")
        self.next_call_ns = self.created_ns + self.period_ns

    def due(self, now_ns: int) -> bool:
        return now_ns >= self.next_call_ns

    def call(self, now_ns: int) -> None:
        self.next_call_ns = rcl_next_call(self.next_call_ns, now_ns, self.period_ns)


@dataclass(frozen=True)
class Event:
    """One step of a lockstep replay: ROS time, the indices of the messages due, the timers due (names)."""

    time_ns: int
    messages: range
    timers: tuple[str, ...]


class LockstepSchedule:
    """The events of a lockstep replay (module docstring), in time order.

    ``message_times_ns``: the replayed messages' bag times, sorted; ``timers``: name -> period (ns) of
    each node timer on the replay's clock, all created at ROS time 0. The replay runs from
    ``start_ns`` (default: the first message) to ``end_ns`` (default: ``tail_s`` after the last).
    """

    def __init__(self, message_times_ns: Sequence[int], timers: Mapping[str, int], tail_s: float = 2.0,
                 start_ns: int | None = None, end_ns: int | None = None) -> None:
        times = [int(t) for t in message_times_ns]
        if any(b < a for a, b in itertools.pairwise(times)):
            raise ValueError("message times must be sorted")
        if not times and (start_ns is None or end_ns is None):
            raise ValueError("a replay without messages needs start_ns and end_ns")
        if not (math.isfinite(tail_s) and tail_s >= 0):
            raise ValueError(f"tail_s must be >= 0 s, got {tail_s}")
        self.message_times_ns = times
        self.start_ns = times[0] if start_ns is None else int(start_ns)
        self.end_ns = times[-1] + round(tail_s * NS_PER_S) if end_ns is None else int(end_ns)
        if self.start_ns <= 0:
            raise ValueError(f"the replay must start after ROS time 0, got {self.start_ns} ns")
        self.timers = {name: TimerReplica(period) for name, period in timers.items()}

    def __iter__(self) -> Iterator[Event]:
        times = self.message_times_ns
        sent = bisect.bisect_left(times, self.start_ns)  # messages before the start are not replayed
        now = self.start_ns
        while now <= self.end_ns:
            due = [name for name, timer in self.timers.items() if timer.due(now)]
            for name in due:
                self.timers[name].call(now)
            last = bisect.bisect_right(times, now, lo=sent)
            yield Event(now, range(sent, last), tuple(due))
            sent = last
            upcoming = [timer.next_call_ns for timer in self.timers.values()]
            if sent < len(times):
                upcoming.append(times[sent])
            if not upcoming:
                return
            now = min(upcoming)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S


class TopicDigest:
    """sha256 over a topic's messages in the order they were published, each length-prefixed in canonical CDR.

    The bytes a publisher sends are not canonical: CDR alignment padding is whatever the serializer left in
    its buffer (rclpy's ``serialize_message`` and a DDS publish of the same message differ there). Each
    message is therefore decoded and encoded again with the rosbags typestore (zero padding) before hashing.
    """

    def __init__(self, msgtype: str) -> None:
        self.msgtype = msgtype
        self.messages: list[bytes] = []

    @property
    def count(self) -> int:
        return len(self.messages)

    def add(self, data: bytes | memoryview) -> None:
        self.messages.append(bytes(data))

    def hexdigest(self) -> str:
        from gesture_bag.bag_io import MessageTypes

        store = MessageTypes().typestore
        digest = hashlib.sha256()
        for data in self.messages:
            canonical = bytes(store.serialize_cdr(store.deserialize_cdr(data, self.msgtype), self.msgtype))
            digest.update(len(canonical).to_bytes(8, "little"))
            digest.update(canonical)
        return digest.hexdigest()


class Pacer:
    """``rate`` > 0: the replay goes no faster than ``rate`` x real time (it waits before an event whose
    time is ahead of the wall clock); 0: as fast as it can. Pacing changes when, never what."""

    def __init__(self, start_ns: int, rate: float) -> None:
        if not (math.isfinite(rate) and rate >= 0):
            raise ValueError(f"rate must be >= 0 (0 = as fast as possible), got {rate}")
        self.start_ns = start_ns
        self.rate = rate
        self.wall_start = time.monotonic()

    def wait_for(self, time_ns: int) -> None:
        if self.rate > 0:
            delay = self.wall_start + (time_ns - self.start_ns) / NS_PER_S / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)


# ---- the model without ROS ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ModelSetup:
    """The model node's synthesis from its parameters (``config/gesture_model.yaml``), as the node sets it up."""

    session: Any  # gesture_model.synthesis_session.SynthesisSession
    model_name: str
    inference_mode: str
    parameter_reading: str
    tick_period_ns: int


def model_setup(params: Mapping[str, Any]) -> ModelSetup:
    """What :class:`gesture_model.model_node.GestureModelNode` builds from ``params`` (model file, silence
    floor, prosody features); a parameter the node would refuse raises ValueError naming it."""
    from gesture_model.default_model import default_model_path
    from gesture_model.model_io import load_model, read_metadata
    from gesture_model.synthesis_session import SessionSettings, SynthesisSession

    path = Path(params["model_path"]).expanduser() if params.get("model_path") else default_model_path()
    metadata = read_metadata(path)
    model = load_model(path)
    settings = metadata.settings
    floor = float(params.get("silence_floor", math.nan))
    if math.isnan(floor):
        if "silence_floor" not in settings:
            raise ValueError(f"parameter 'silence_floor': the model file {path} records no settings.silence_floor")
        floor = float(settings["silence_floor"])
    rate = float(params.get("steps_per_second", 3.0))
    mode = str(params.get("inference_mode", "alpha"))
    session = SynthesisSession(model, SessionSettings(
        floor, float(model.input_mean_[0]), str(settings.get("prosody_features", "raw")), rate,
        float(params.get("lateness_s", 0.8)), mode, int(params.get("horizon_steps", 9)),
        float(params.get("silence_timeout_s", 1.0))))
    return ModelSetup(session, f"{path.stem}:{metadata.model_class}", mode, str(settings.get("reading", "")),
                      timer_period_ns(1.0 / rate))


@dataclass
class ModelReplay:
    """What :func:`replay_model` produced: the horizons as published (CDR bytes, in order) and its speed."""

    horizons: list[bytes]
    digest: TopicDigest
    syllables: int
    dropped: int
    replayed_s: float
    wall_s: float

    @property
    def real_time_factor(self) -> float:
        return self.replayed_s / max(self.wall_s, 1e-9)


def read_replayed(bag: str | Path, topics: Sequence[str] = (SYLLABLES_TOPIC,),
                  optional: Sequence[str] = (VOICE_TOPIC, EMPHASIS_TOPIC)) -> list[tuple[int, str, bytes]]:
    """(bag time ns, topic, CDR bytes) of the replayed topics, in bag order; ``optional`` ones are replayed
    when the bag has them (bags recorded before the voice activity or the emphasis onsets were recorded lack
    them)."""
    from gesture_bag.bag_io import BagReader

    with BagReader(bag) as reader:
        missing = [t for t in topics if t not in reader.topics]
        if missing:
            raise ValueError(f"bag {bag}: no topic {missing[0]} to replay (topics: {sorted(reader.topics)})")
        present = [*topics, *(t for t in optional if t in reader.topics and t not in topics)]
        return [(m.timestamp_ns, m.topic, bytes(m.data)) for m in reader.messages(present)]


def runs_by_topic(messages: Sequence[tuple[int, str, bytes]], indices: range) -> list[tuple[str, range]]:
    """``indices`` (messages due at one event) cut into runs of one topic, in bag order: a driver hands each
    run to the model and waits until it has taken it before the next, so messages on different topics are
    taken in the bag's order whatever the executor's order of subscriptions."""
    runs: list[tuple[str, range]] = []
    for k in indices:
        topic = messages[k][1]
        if runs and runs[-1][0] == topic:
            runs[-1] = (topic, range(runs[-1][1].start, k + 1))
        else:
            runs.append((topic, range(k, k + 1)))
    return runs


def replay_model(bag: str | Path, params: Mapping[str, Any], planner_tick_s: float | None = 0.1,
                 tail_s: float = 2.0) -> ModelReplay:
    """The model node's horizons on a lockstep replay of ``bag``'s syllables, in-process (no DDS).

    ``params``: the model node's parameters; ``planner_tick_s``: the lockstep planner's tick (its
    ``lookahead_s``), whose events the ROS replay also has (they do not call the model, but the
    schedule is the same); the output is that of :mod:`gesture_bag.lockstep_node` on the same bag.
    """
    from gesture_bag.bag_io import MessageTypes
    from gesture_model.horizon_conversions import horizon_cdr, syllable_from_message

    started = time.perf_counter()
    setup = model_setup(params)
    # the node subscribes to the voice activity only with its voice_activity parameter (default true); the
    # emphasis onsets go to the planner, but they are events of the ROS replay's schedule too
    voiced = (VOICE_TOPIC,) if params.get("voice_activity", True) else ()
    messages = read_replayed(bag, optional=(*voiced, EMPHASIS_TOPIC))
    store = MessageTypes().typestore
    decoded: list[Any] = [store.deserialize_cdr(data, SYLLABLE_TYPE if topic == SYLLABLES_TOPIC else VOICE_TYPE)
                          if topic != EMPHASIS_TOPIC else None for _, topic, data in messages]
    n_syllables = sum(topic == SYLLABLES_TOPIC for _, topic, _ in messages)
    timers = {"model": setup.tick_period_ns}
    if planner_tick_s is not None:
        timers["planner"] = timer_period_ns(planner_tick_s)
    schedule = LockstepSchedule([t for t, _, _ in messages], timers, tail_s)
    session = setup.session
    features = session.settings.prosody_features
    horizons: list[bytes] = []
    digest = TopicDigest(HORIZON_TYPE)
    dropped = 0

    def publish(prediction: Any, now_ns: int) -> None:
        data = horizon_cdr(prediction, session.epoch_ns, now_ns, setup.model_name, setup.inference_mode,
                           setup.parameter_reading)
        horizons.append(data)
        digest.add(data)

    for event in schedule:
        if "model" in event.timers:
            publish(session.tick(event.time_ns)[0], event.time_ns)
        for k in event.messages:
            if messages[k][1] == EMPHASIS_TOPIC:  # the planner's
                continue
            if messages[k][1] == VOICE_TOPIC:  # a horizon when the silence turns on or off
                voice = session.voice_activity(bool(decoded[k].data), event.time_ns)
                if voice is not None:
                    publish(voice, event.time_ns)
                continue
            _, prediction = session.add_syllable(
                lambda epoch_ns, m=decoded[k]: syllable_from_message(m, epoch_ns, features), event.time_ns)
            if prediction is None:
                dropped += 1
            else:
                publish(prediction, event.time_ns)
    return ModelReplay(horizons, digest, n_syllables, dropped, schedule.duration_s,
                       time.perf_counter() - started)
