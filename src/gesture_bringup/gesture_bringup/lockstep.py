"""``gesture-bag-lockstep BAG [-o OUT] [--rate R]``: replay a bag's speech through the model and planner
nodes in lockstep, in one process, so that the recorded horizons and trajectories depend on the bag alone.

The real nodes (:class:`gesture_model.model_node.GestureModelNode`,
:class:`motion_planner.planner_node.MotionPlannerNode` with ``lockstep:=true``; both ``use_sim_time``, their
parameter files and the graph's remappings) and a player/recorder node run under one
``SingleThreadedExecutor``. The replay's ROS time goes from event to event of
:class:`gesture_bag.lockstep_replay.LockstepSchedule` (every replayed message, every call of the nodes'
timers). At each event, in this order: the model's and the planner's clocks are set to the event and, when
the model's timer is due, its callback runs; the messages due are published in bag order (the syllables and
voice activity to the model, the emphasis onsets to the planner) and the executor spins until the model has
taken them all and the planner every horizon published and every onset; the planner's tick runs when due (it
re-plans from each onset's arrival, as the live node does at once); it spins until the recorder has every
horizon and trajectory published. The schedule calls the timer callbacks itself (its replicas follow rcl's
timer rule; the nodes' rcl timers are destroyed), and subscriptions to topics outside the graph and QoS
event handlers are dropped (nothing publishes or raises them here). Every wait is on a count, so
the output is the same at any load and any ``--rate`` (which only caps the speed, 0 = as fast as the CPU
allows). The clocks are set in-process (``set_ros_time_override``, what rclpy's TimeSource does on a /clock
message): a /clock over DDS would arrive at a time of its own.

It prints the replayed and wall time, the real-time factor, the load average, the message counts and the
sha256 of the horizons and trajectories as published (CDR bytes); ``-o`` writes them, with the syllables,
to a bag at their event times. The in-process replay of the model
(:func:`gesture_bag.lockstep_replay.replay_model`: no ROS, no DDS) gives the same horizon digest:
``--in-process`` runs it after the ROS replay and compares, ``--only-in-process`` runs it alone.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from std_msgs.msg import Bool, Header
from trajectory_msgs.msg import JointTrajectory

from gesture_bag.bag_io import BagWriter, make_qos
from gesture_bag.lockstep_replay import (
    EMPHASIS_TOPIC,
    EMPHASIS_TYPE,
    HORIZON_TOPIC,
    HORIZON_TYPE,
    SYLLABLE_TYPE,
    SYLLABLES_TOPIC,
    TRAJECTORY_TOPIC,
    TRAJECTORY_TYPE,
    VOICE_TOPIC,
    VOICE_TYPE,
    LockstepSchedule,
    Pacer,
    TopicDigest,
    read_replayed,
    runs_by_topic,
    timer_period_ns,
)
from gesture_interfaces.msg import MotionHorizon, SyllableProsody

#: no message or callback for this long (wall time) while one is expected: something is lost, stop with an error
STALL_S = 60.0


class LockstepError(RuntimeError):
    """The replay cannot go on (a message that never arrives, a node that did not start)."""


def default_config(name: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("gesture_bringup")) / "config" / name


def read_node_parameters(path: Path, node: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` in a parameter file."""
    import yaml

    data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    try:
        return dict(data[node]["ros__parameters"])
    except (KeyError, TypeError):
        raise LockstepError(f"parameter file {path}: no {node}.ros__parameters") from None


class PlayerRecorder(Node):
    """Publishes the bag's syllables, voice activity and emphasis onsets when told; records what model and
    planner publish (raw CDR bytes)."""

    def __init__(self, context: Context) -> None:
        super().__init__("lockstep_player", context=context, start_parameter_services=False, enable_rosout=False,
                         parameter_overrides=[Parameter("start_type_description_service", value=False)])
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.syllable_publisher = self.create_publisher(SyllableProsody, SYLLABLES_TOPIC, reliable)
        # as the prosody node publishes it: latched
        self.voice_publisher = self.create_publisher(Bool, VOICE_TOPIC, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.emphasis_publisher = self.create_publisher(Header, EMPHASIS_TOPIC, reliable)
        keep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.received: dict[str, list[tuple[int, bytes]]] = {HORIZON_TOPIC: [], TRAJECTORY_TOPIC: []}
        self.digests = {HORIZON_TOPIC: TopicDigest(HORIZON_TYPE), TRAJECTORY_TOPIC: TopicDigest(TRAJECTORY_TYPE)}
        self.now_ns = 0
        self.create_subscription(MotionHorizon, HORIZON_TOPIC, self._taker(HORIZON_TOPIC), keep, raw=True)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self._taker(TRAJECTORY_TOPIC), keep, raw=True)

    def _taker(self, topic: str) -> Callable[[bytes], None]:
        def take(data: bytes) -> None:
            self.received[topic].append((self.now_ns, bytes(data)))
            self.digests[topic].add(data)
        return take


@dataclass
class LockstepResult:
    """``wall_s``: the replay itself (from the first event to the last); ``cpu_s``: the process's CPU time
    over it (what other jobs on the machine change least); ``startup_s``: building the nodes (model file,
    motion library) and matching their topics before it."""

    replayed_s: float
    wall_s: float
    cpu_s: float
    startup_s: float
    events: int
    syllables: int
    counts: dict[str, int]
    digests: dict[str, str]
    load_before: float
    load_after: float
    #: the planner's share of ``cpu_s``: its ticks' thread CPU time (planning, checking, serialising, publishing)
    planner_cpu_s: float = 0.0
    #: points the planner streams per second of ROS time (its ``stream_rate_hz``)
    planner_points_per_s: float = 100.0

    @property
    def planner_us_per_point(self) -> float:
        """The planner's tick CPU time per streamed point, in microseconds."""
        return self.planner_cpu_s / max(self.replayed_s * self.planner_points_per_s, 1e-9) * 1e6

    @property
    def real_time_factor(self) -> float:
        return self.replayed_s / max(self.wall_s, 1e-9)

    @property
    def cpu_real_time_factor(self) -> float:
        """Bag seconds per CPU second: the real-time factor on a core of its own."""
        return self.replayed_s / max(self.cpu_s, 1e-9)

    @property
    def digest(self) -> str:
        """One sha256 over the per-topic digests (horizons, then trajectories)."""
        import hashlib

        return hashlib.sha256("".join(self.digests[t] for t in (HORIZON_TOPIC, TRAJECTORY_TOPIC)).encode()).hexdigest()


def run_lockstep(bag: Path, model_params: Path | None = None, planner_params: Path | None = None,
                 output: Path | None = None, rate: float = 0.0, tail_s: float = 2.0,
                 ros_args: Sequence[str] = ()) -> LockstepResult:
    """Replay ``bag`` in lockstep through the model and planner nodes (module docstring)."""
    from gesture_model.model_node import GestureModelNode
    from motion_planner.planner_node import MotionPlannerNode

    model_params = model_params or default_config("gesture_model.yaml")
    planner_params = planner_params or default_config("motion_planner.yaml")
    lookahead_s = float(read_node_parameters(planner_params, "motion_planner").get("lookahead_s", 0.1))
    messages = read_replayed(bag)
    load_before = os.getloadavg()[0]
    started = time.perf_counter()
    context = Context()
    rclpy.init(context=context, args=["--ros-args", *ros_args])
    # sim time; no parameter or type-description services and no /rosout: every entity a node has is
    # looked at in each executor wait, and nobody calls these during a replay
    overrides = [Parameter("use_sim_time", value=True), Parameter("start_type_description_service", value=False)]
    slim: dict[str, Any] = {"context": context, "start_parameter_services": False, "enable_rosout": False}
    nodes: list[Node] = []
    set_aside: dict[Node, list[Any]] = {}
    try:
        # the silence horizon's one-shot timer is not among the schedule's events: the grid tick publishes it
        model = GestureModelNode(**slim, parameter_overrides=[*overrides, Parameter("silence_horizon", value=False)],
                                 cli_args=[
            "--ros-args", "--params-file", str(model_params), "-r", f"syllables:={SYLLABLES_TOPIC}",
            "-r", f"horizon:={HORIZON_TOPIC}", "-r", f"voice_activity:={VOICE_TOPIC}"])
        nodes.append(model)
        if not model.params["voice_activity"]:  # the model does not hear it: nothing to replay it to
            messages = [m for m in messages if m[1] != VOICE_TOPIC]
        planner = MotionPlannerNode(**slim, parameter_overrides=[*overrides, Parameter("lockstep", value=True)],
                                    cli_args=["--ros-args", "--params-file", str(planner_params),
                                              "-r", f"horizon:={HORIZON_TOPIC}", "-r", f"emphasis:={EMPHASIS_TOPIC}",
                                              "-r", f"joint_trajectory:={TRAJECTORY_TOPIC}"])
        nodes.append(planner)
        io = PlayerRecorder(context)
        nodes.append(io)
        # the Python SingleThreadedExecutor spent ~5 s of the 10-minute bag's CPU in its waits (wait sets
        # rebuilt from every entity, twice per callback); the events executor gives the same digests
        executor = EventsExecutor(context=context)
        for node in nodes:
            set_aside[node] = _keep_lockstep_entities(node)
            executor.add_node(node)
        result = _replay(executor, model, planner, io, messages, lookahead_s, rate, tail_s, started)
        result.load_before = load_before
        if output is not None:
            _write_bag(output, messages, io)
        return result
    finally:
        for node in nodes:
            for handler in set_aside.get(node, []):
                node.add_waitable(handler)  # destroy_node removes them with their publisher or subscription
            node.destroy_node()
        rclpy.shutdown(context=context)


#: the lockstep graph's topics: nothing else is published in it
LOCKSTEP_TOPICS = (SYLLABLES_TOPIC, VOICE_TOPIC, EMPHASIS_TOPIC, HORIZON_TOPIC, TRAJECTORY_TOPIC)


def _keep_lockstep_entities(node: Node) -> list[Any]:
    """Drop what never fires in the lockstep graph: subscriptions to other topics (e-stop, deadman, joint
    states, /clock: ROS time is set in-process) and the QoS event handlers (incompatible-QoS warnings; the
    topics' match is awaited before the replay): nothing in the graph publishes or raises them, and an
    executor's entity set is kept small. Returns the event handlers set
    aside (the node's destroy_node expects them back)."""
    for subscription in [s for s in node.subscriptions if s.topic_name not in LOCKSTEP_TOPICS]:
        node.destroy_subscription(subscription)
    waitables = list(node.waitables)
    handlers = [h for entity in node.publishers for h in entity.event_handlers if h in waitables]
    handlers += [h for entity in node.subscriptions for h in entity.event_handlers if h in waitables]
    for handler in handlers:
        node.remove_waitable(handler)
    return handlers


def _spin_until(executor: Executor, done: Callable[[], bool], what: Callable[[], str]) -> None:
    last_progress = time.monotonic()
    while not done():
        before = time.monotonic()
        executor.spin_once(timeout_sec=1.0)
        if time.monotonic() - before < 1.0:
            last_progress = time.monotonic()
        elif time.monotonic() - last_progress > STALL_S:
            raise LockstepError(f"nothing happened for {STALL_S:g} s while waiting for {what()}")


def _replay(executor: Executor, model: Any, planner: Any, io: PlayerRecorder,
            messages: list[tuple[int, str, bytes]], lookahead_s: float, rate: float, tail_s: float,
            started: float) -> LockstepResult:
    model_timers, planner_timers = list(model.timers), list(planner.timers)
    if len(model_timers) != 1 or len(planner_timers) != 1:
        raise LockstepError(f"expected one timer each in model and planner, got {len(model_timers)} and "
                            f"{len(planner_timers)}")
    model_timer, planner_timer = model_timers[0], planner_timers[0]
    schedule = LockstepSchedule([t for t, _, _ in messages],
                                {"model": model_timer.timer_period_ns, "planner": timer_period_ns(lookahead_s)},
                                tail_s)
    if schedule.timers["planner"].period_ns != planner_timer.timer_period_ns:
        raise LockstepError(f"the planner's timer period is {planner_timer.timer_period_ns} ns, not its lookahead_s")
    # the schedule calls the timers' callbacks when rcl would (its replicas follow rcl's rule, which
    # test_lockstep checks on an rclpy timer): no executor wait per tick, and no timer in the wait sets
    model_tick, planner_tick = model_timer.callback, planner_timer.callback
    model.destroy_timer(model_timer)
    planner.destroy_timer(planner_timer)
    voiced = any(topic == VOICE_TOPIC for _, topic, _ in messages)
    emphasised = any(topic == EMPHASIS_TOPIC for _, topic, _ in messages)
    _spin_until(executor, lambda: (io.syllable_publisher.get_subscription_count() >= 1
                                   and (not voiced or io.voice_publisher.get_subscription_count() >= 1)
                                   and (not emphasised or io.emphasis_publisher.get_subscription_count() >= 1)
                                   and model.horizon_pub.get_subscription_count() >= 2
                                   and planner.publisher.get_subscription_count() >= 1),
                lambda: "model, planner and recorder to match each other's topics")
    replay_started, cpu_started = time.perf_counter(), time.process_time()
    pacer = Pacer(schedule.start_ns, rate)
    published = 0  # syllables
    voice_published = 0
    emphasis_published = 0
    events = 0
    planner_cpu_s = 0.0
    horizons, trajectories = io.received[HORIZON_TOPIC], io.received[TRAJECTORY_TOPIC]

    def model_done() -> bool:  # every message taken by the model, every horizon and onset by the planner
        return (model.syllables_received == published and model.voice_messages_received == voice_published
                and planner.horizons_received == model.horizons_published
                and planner.emphasis_received == emphasis_published)

    def model_waits() -> str:
        return (f"the model to take syllable {published} (it has {model.syllables_received}) and voice activity "
                f"message {voice_published} (it has {model.voice_messages_received}), and the planner horizon "
                f"{model.horizons_published} (it has {planner.horizons_received}) and emphasis onset "
                f"{emphasis_published} (it has {planner.emphasis_received})")

    def recorder_done() -> bool:
        return len(horizons) == model.horizons_published and len(trajectories) == planner.sent_messages

    for event in schedule:
        pacer.wait_for(event.time_ns)
        now = Time(nanoseconds=event.time_ns)
        io.now_ns = event.time_ns
        model.get_clock().set_ros_time_override(now)
        planner.get_clock().set_ros_time_override(now)  # an onset counts from its arrival
        if "model" in event.timers:
            model_tick()
        for topic, run in runs_by_topic(messages, event.messages):
            for k in run:
                if topic == VOICE_TOPIC:  # depth 1 (latched): one at a time, each taken before the next
                    io.voice_publisher.publish(messages[k][2])
                    voice_published += 1
                    _spin_until(executor, model_done, model_waits)
                elif topic == EMPHASIS_TOPIC:
                    io.emphasis_publisher.publish(messages[k][2])
                    emphasis_published += 1
                else:
                    io.syllable_publisher.publish(messages[k][2])
                    published += 1
            _spin_until(executor, model_done, model_waits)  # a run is taken before the next topic's
        _spin_until(executor, model_done, model_waits)  # and the planner has the model tick's horizon
        if "planner" in event.timers:
            tick_started = time.thread_time()
            planner_tick()
            planner_cpu_s += time.thread_time() - tick_started
        _spin_until(executor, recorder_done, lambda: "the recorder to take every horizon and trajectory")
        events += 1
    wall_s, cpu_s = time.perf_counter() - replay_started, time.process_time() - cpu_started
    load_after = os.getloadavg()[0]
    counts = {SYLLABLES_TOPIC: published, **({EMPHASIS_TOPIC: emphasis_published} if emphasised else {}),
              **{t: len(v) for t, v in io.received.items()}}
    return LockstepResult(schedule.duration_s, wall_s, cpu_s, replay_started - started, events, published, counts,
                          {t: d.hexdigest() for t, d in io.digests.items()}, 0.0, load_after, planner_cpu_s,
                          1.0 / float(planner.period_s))


def _write_bag(output: Path, messages: list[tuple[int, str, bytes]], io: PlayerRecorder) -> None:
    with BagWriter(output, overwrite=True) as bag:
        replayed = {topic for _, topic, _ in messages}
        for topic, msgtype in ((SYLLABLES_TOPIC, SYLLABLE_TYPE), (VOICE_TOPIC, VOICE_TYPE),
                               (EMPHASIS_TOPIC, EMPHASIS_TYPE), (HORIZON_TOPIC, HORIZON_TYPE),
                               (TRAJECTORY_TOPIC, TRAJECTORY_TYPE)):
            if topic in replayed or topic in io.received:
                bag.add_topic(topic, msgtype, [make_qos(durability="transient_local") if topic == VOICE_TOPIC
                                               else make_qos()])
        records = [(t, topic, data) for t, topic, data in messages]
        records += [(t, topic, data) for topic, rows in io.received.items() for t, data in rows]
        for t, topic, data in sorted(records, key=lambda r: r[0]):  # stable: per topic in publishing order
            bag.write(topic, t, data)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gesture-bag-lockstep", description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="bag with /speech/syllables (a demo's bag/, a recorded run)")
    parser.add_argument("-o", "--output", type=Path, help="write syllables, horizons and trajectories to this bag")
    parser.add_argument("--rate", type=float, default=0.0, help="at most this many times real time (0: no cap)")
    parser.add_argument("--tail-s", type=float, default=2.0, help="replay on this long after the last message")
    parser.add_argument("--model-params", type=Path, help="model parameter file (default: the installed config)")
    parser.add_argument("--planner-params", type=Path, help="planner parameter file (default: the installed config)")
    parser.add_argument("--in-process", action="store_true",
                        help="also run the model's in-process replay (no ROS) and compare its horizon digest")
    parser.add_argument("--only-in-process", action="store_true",
                        help="only the model's in-process replay: its real-time factor and horizon digest")
    return parser


def _in_process(args: argparse.Namespace) -> tuple[str, str]:
    """Run the model's in-process replay; returns (its horizon digest, the line to print)."""
    from gesture_bag.lockstep_replay import replay_model

    model_params = args.model_params or default_config("gesture_model.yaml")
    planner_params = args.planner_params or default_config("motion_planner.yaml")
    tick = float(read_node_parameters(planner_params, "motion_planner").get("lookahead_s", 0.1))
    cpu = time.process_time()
    replay = replay_model(args.bag, read_node_parameters(model_params, "gesture_model"), tick, args.tail_s)
    cpu = time.process_time() - cpu
    digest = replay.digest.hexdigest()
    return digest, (f"in-process model replay (no ROS): {replay.replayed_s:.1f} s of bag in {replay.wall_s:.2f} s = "
                    f"{replay.real_time_factor:.1f}x real time, CPU {cpu:.2f} s = {replay.replayed_s / cpu:.1f}x "
                    f"(model file load included; load average {os.getloadavg()[0]:.2f}); {len(replay.horizons)} "
                    f"horizons, {replay.dropped} of {replay.syllables} syllables dropped; sha256 {HORIZON_TOPIC}: "
                    f"{digest}")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.only_in_process:
        try:
            print(_in_process(args)[1])
        except (ValueError, OSError) as error:
            print(f"gesture-bag-lockstep: {error}", file=sys.stderr)
            return 2
        return 0
    try:
        result = run_lockstep(args.bag, args.model_params, args.planner_params, args.output, args.rate, args.tail_s)
    except (LockstepError, ValueError, OSError) as error:
        print(f"gesture-bag-lockstep: {error}", file=sys.stderr)
        return 2
    print(f"lockstep replay of {args.bag}: {result.replayed_s:.1f} s of bag time in {result.wall_s:.2f} s wall = "
          f"{result.real_time_factor:.1f}x real time, {result.cpu_s:.2f} s CPU = {result.cpu_real_time_factor:.1f}x "
          f"on a core of its own ({result.events} events, after {result.startup_s:.1f} s of "
          f"start-up; load average "
          f"{result.load_before:.2f} before, {result.load_after:.2f} after; {os.cpu_count()} cores)")
    print(f"planner ticks: {result.planner_cpu_s:.2f} s CPU = {result.planner_us_per_point:.0f} us per streamed point")
    print("messages: " + ", ".join(f"{t} {n}" for t, n in result.counts.items()))
    for topic, digest in result.digests.items():
        print(f"sha256 {topic}: {digest}")
    print(f"sha256 horizons + trajectories: {result.digest}")
    if args.in_process:
        digest, line = _in_process(args)
        same = digest == result.digests[HORIZON_TOPIC]
        print(line + (" (the same as the ROS replay's)" if same else " (DIFFERENT from the ROS replay's)"))
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
