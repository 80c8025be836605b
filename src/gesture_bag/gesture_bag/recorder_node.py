"""ROS 2 node ``bag_recorder``: records topics to a rosbag2 bag (MCAP or sqlite3) without ``ros2 bag``.

Start: ``bag_recorder --ros-args -p output:=output/run1`` (Ctrl-C or SIGTERM to stop; the bag is
finalised either way and per-topic counts are logged).

Parameters: the table ``PARAMETERS`` (``bag_recorder --help`` prints it, and starts nothing). An existing
``output`` is refused (exit code 2, message naming it) unless ``overwrite``, which replaces a *bag*
directory, never any other directory. ``pipeline_topics`` records ``bag_io.DEFAULT_TOPICS``
(/speech/syllables, /gesture/horizon, /joint_trajectory, /joint_states, /clock, /audio); relative names in
``topics`` resolve in the node's namespace.

Subscriptions start when a topic first has a publisher (its type is then known). Each is raw
(serialized bytes, no deserialisation) with rosbag2's adapted QoS: reliable only if every
publisher offers reliable, transient-local only if every publisher offers it (so latched
messages published before the recorder started are recorded too). The publishers' offered
profiles are stored per topic (``offered_qos_profiles``) for the player.

Timestamps are the node clock at reception (with ``use_sim_time`` the /clock time). Under sim time,
messages that arrive before the first /clock are held and written with the first clock reading (a 0
stamp would make the bag start at the epoch); graph discovery runs on the steady clock either way.

Two processes, so that stopping never depends on ROS. rclpy keeps the GIL in every call except its
wait-set and clock waits (graph queries, entity creation, take, publish, shutdown): a call stuck
there (a DDS lock, a busy domain) stops every Python thread of its process, signal handlers
included, so a recorder that wrote the bag in its ROS process could ignore SIGINT/SIGTERM for
minutes and, killed, leave a bag without its summary. Hence:

- The process the user starts (``main``) owns the bag and never initialises ROS: it starts the *ROS
  process* (this module again, told by ``CHANNEL_ENV`` where to write), reads its frames from a pipe
  (:mod:`gesture_bag.recording`: bag settings, topics, serialized messages) and writes them with a
  :class:`~gesture_bag.recording.RecordingSession`, flushing the file every ``FLUSH_PERIOD_S``.
  SIGINT/SIGTERM set a flag its loop sees within 0.1 s; it then sends SIGTERM to the ROS process,
  writes what still comes for at most ``STOP_TIMEOUT_S`` (until the pipe's end), closes the bag,
  kills the ROS process if it is still there and exits 0. A second signal skips that wait. A stop
  before the ROS process sent the bag settings leaves no bag (nothing was recorded) and exits 0; a
  signal during the first second or so (Python still importing, before ``main`` runs) ends the
  process by its default action, also before any bag exists. A ROS process stuck holding its GIL
  takes the frames it had not yet sent (its last ``SEND_BATCH_S`` or so) with it.
- The ROS process (:class:`BagRecorder`, :func:`run_ros_process`) spins its executor in a worker
  thread whose callbacks only queue frames; its main thread sends them down the pipe. It ignores
  SIGINT (a terminal's Ctrl-C reaches the whole process group; the bag process decides), stops on
  SIGTERM, and dies with the bag process (``PR_SET_PDEATHSIG``).
- A killed recorder (SIGKILL, power loss) keeps what it flushed: every ``FLUSH_PERIOD_S`` the open
  MCAP chunk is closed and written to the file (:meth:`gesture_bag.bag_io.BagWriter.flush`), sqlite3
  commits. The MCAP then lacks its summary and the bag its metadata.yaml, so rosbags cannot open it,
  but the ``mcap`` library's ``StreamReader`` (or ``mcap recover`` / ``ros2 bag reindex``) reads every
  flushed message.
"""

from __future__ import annotations

import ctypes
import os
import queue
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import Qos

from gesture_bag.bag_io import DEFAULT_TOPICS, STORAGES, BagError, BagWriter, MessageTypes, adapt_qos
from gesture_bag.recording import (
    OPEN,
    ChannelError,
    FrameDecoder,
    RecordingSession,
    encode_message,
    encode_open,
    encode_topic,
    open_settings,
)
from gesture_bag.ros_conversions import message_class, qos_record, rclpy_qos
from gesture_ros.main import help_requested
from gesture_ros.parameters import Param, ParameterError, ParameterNode, ParameterTable

#: how often written messages go to the file (what a SIGKILL can lose at most)
FLUSH_PERIOD_S = 1.0
#: how long the ROS process may take, after the stop, to send what it has and exit
STOP_TIMEOUT_S = 3.0
#: environment variable that makes this module the ROS process: "<pipe fd>:<bag process pid>"
CHANNEL_ENV = "GESTURE_BAG_RECORDER_CHANNEL"
#: the ROS process sends what its callbacks queued within this time in one write
SEND_BATCH_S = 0.01
#: how ``sys.executable`` runs the ROS process (its arguments follow); the module itself by default
ROS_PROCESS = ["-m", "gesture_bag.recorder_node"]
_READ_BYTES = 1 << 20

PARAMETERS = ParameterTable(
    Param("output", str, "", "bag directory; empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    Param("overwrite", bool, False, "replace an existing bag directory (never any other directory)"),
    Param("storage", str, "mcap", "storage plugin of the bag", choices=STORAGES),
    Param("pipeline_topics", bool, True, "record the pipeline's topics (bag_io.DEFAULT_TOPICS)"),
    Param("topics", list, [], "more topics to record"),
    Param("all_topics", bool, False, "record every topic that appears in the graph"),
    Param("exclude_topics", list, ["/rosout", "/parameter_events"], "topics never recorded"),
    Param("discovery_period_s", float, 1.0, "how often the graph is polled for new publishers", unit="s",
          range=(0.05, 60.0), read_only=False),
    Param("qos_depth", int, 1000, "subscription history depth (deep, so bursts are not dropped)",
          range=(1, 1_000_000)),
)


def default_output_name(now: float | None = None) -> str:
    """rosbag2's default bag name: ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S", time.localtime(now))


class BagRecorder(ParameterNode):
    """Graph discovery + raw subscriptions -> frames in :attr:`frames` (see the module docstring).

    The first frame holds the bag settings; then a ``topic`` frame precedes the first ``message``
    frame of each topic. Callbacks only queue; whoever owns the bag writes (:func:`main`).
    """

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("bag_recorder", PARAMETERS, **node_kwargs)
        # the bag process may run elsewhere: an absolute path
        output = Path(self.params["output"].strip() or default_output_name())
        self.params["output"] = str(output.expanduser().absolute())
        self.wanted_topics = self._named_topics()
        self.excluded_topics = {self.resolve_topic_name(t) for t in self.params["exclude_topics"]}
        self.types = MessageTypes()  # to skip types the bag cannot describe before subscribing
        self._recorded: dict[str, Any] = {}  # topic -> raw subscription
        self._offers: dict[str, list[Qos]] = {}
        self._skipped: set[str] = set()  # topics that cannot be recorded (warned once)
        self._warned_qos: set[str] = set()
        self.frames: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        self.closing = False  # set by the owner at the stop: later messages are dropped
        self.frames.put(encode_open(self.params["output"], self.params["storage"], self.params["overwrite"]))
        self.get_logger().info(
            f"bag {self.params['output']} ({self.params['storage']}): "
            + ("all topics" if self.params["all_topics"] else ", ".join(sorted(self.wanted_topics)))
        )
        self.discover()
        # discovery runs on the steady clock: under use_sim_time a node-clock timer would wait for /clock,
        # which a bag player only publishes once its subscribers (this recorder among them) are there
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(self.params["discovery_period_s"], self.discover, clock=self._steady)

    # ----- parameters -------------------------------------------------------------------------
    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        if "discovery_period_s" in changed:
            self.destroy_timer(self._discovery)
            self._discovery = self.create_timer(self.params["discovery_period_s"], self.discover, clock=self._steady)

    def _named_topics(self) -> set[str]:
        """Fully qualified names of the topics asked for by name (relative ones in the node's namespace)."""
        names = list(DEFAULT_TOPICS) if self.params["pipeline_topics"] else []
        names += self.params["topics"]
        return {self.resolve_topic_name(t) for t in names}

    def _wanted(self, topic: str) -> bool:
        if topic in self.excluded_topics:
            return False
        return self.params["all_topics"] or topic in self.wanted_topics

    # ----- discovery and recording -------------------------------------------------------------
    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher; warn about QoS a subscription misses."""
        for topic, type_names in self.get_topic_names_and_types():
            if not self._wanted(topic) or topic in self._skipped:
                continue
            if topic in self._recorded:
                self._check_new_offers(topic)
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: the type may not be the publishers'
            msgtype = infos[0].topic_type
            if len(set(type_names)) > 1:
                self.get_logger().warning(f"{topic} has several types {type_names}; recording {msgtype}")
            if self.closing:
                return
            try:
                self._subscribe(topic, msgtype, infos)
            except BagError as error:
                self._skipped.add(topic)
                self.get_logger().error(f"not recording {topic}: {error}")

    def _subscribe(self, topic: str, msgtype: str, infos: list[Any]) -> None:
        cls = message_class(msgtype)
        advertised = str(infos[0].topic_type_hash)
        stored = self.types.type_hash(msgtype)
        if advertised.startswith("RIHS01_") and advertised != stored:
            self.get_logger().warning(
                f"{topic}: publisher's type hash {advertised} differs from the definition stored in the bag "
                f"({stored}, from {self.types.msg_files.get(msgtype, 'the rosbags typestore')}); "
                f"readers may decode it wrongly")
        offers = [qos_record(info.qos_profile) for info in infos if info.topic_type == msgtype]
        self.types.definition(msgtype)  # BagError here (unknown type) skips the topic before it is queued
        self.frames.put(encode_topic(topic, msgtype, offers))
        self._offers[topic] = offers
        qos = rclpy_qos(adapt_qos(offers, self.params["qos_depth"]))

        def on_message(data: bytes, topic: str = topic) -> None:
            self.record(topic, data, self.get_clock().now().nanoseconds)

        self._recorded[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.get_logger().info(f"recording {topic} [{msgtype}] "
                               f"{qos.reliability.name.lower()}/{qos.durability.name.lower()}")

    def record(self, topic: str, data: bytes, now_ns: int) -> None:
        """Queue one message received at ``now_ns`` (any thread; dropped once :attr:`closing`)."""
        if not self.closing:
            self.frames.put(encode_message(topic, now_ns, data))

    def _check_new_offers(self, topic: str) -> None:
        """A publisher that joins later with weaker QoS than the subscription asked for is not heard."""
        if topic in self._warned_qos:
            return
        subscription_qos = self._recorded[topic].qos_profile
        for info in self.get_publishers_info_by_topic(topic):
            offer = qos_record(info.qos_profile)
            weaker = (int(subscription_qos.reliability) == 1 and offer.reliability.value != 1) or (
                int(subscription_qos.durability) == 1 and offer.durability.value != 1)
            if weaker:
                self._warned_qos.add(topic)
                self.get_logger().warning(
                    f"{topic}: publisher {info.node_namespace.rstrip('/')}/{info.node_name} offers "
                    f"{offer.reliability.name.lower()}/{offer.durability.name.lower()}, weaker than the "
                    f"recording subscription; its messages are not recorded")
                return


# ----- the ROS process --------------------------------------------------------------------------


def _die_with(parent_pid: int) -> None:
    """Have the kernel SIGKILL this process when the bag process ends (Linux; elsewhere a no-op)."""
    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:  # it ended before the request took effect
        os._exit(1)


def _spin(executor: SingleThreadedExecutor, stop: threading.Event, errors: list[BaseException]) -> None:
    """The executor loop of the worker thread: until ``stop`` or rclpy shutdown; errors go to ``errors``."""
    try:
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except BaseException as error:  # reported by the main thread
        if executor.context.ok():
            errors.append(error)
    finally:
        stop.set()


def _send_queued(node: BagRecorder, channel_fd: int, timeout_s: float) -> None:
    """Write every queued frame to the pipe (waiting up to ``timeout_s`` for the first) in one batch."""
    batch: list[bytes] = []
    try:
        batch.append(node.frames.get(timeout=timeout_s) if timeout_s > 0 else node.frames.get_nowait())
        if timeout_s > 0:
            time.sleep(SEND_BATCH_S)  # one write (and one GIL hand-over) per batch, not per message
        while len(batch) < 10_000:
            batch.append(node.frames.get_nowait())
    except queue.Empty:
        pass
    data = memoryview(b"".join(batch))
    while data:  # a pipe takes a large write in parts
        data = data[os.write(channel_fd, data):]


def run_ros_process(channel_fd: int, parent_pid: int, args: list[str] | None = None) -> int:
    """The ROS half: BagRecorder's frames down the pipe ``channel_fd`` until SIGTERM or a closed pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda _signum, _frame: stop.set())
    _die_with(parent_pid)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = BagRecorder()
    except ParameterError as error:
        print(f"bag_recorder: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    errors: list[BaseException] = []
    worker = threading.Thread(target=_spin, args=(executor, stop, errors), name="bag_recorder_executor",
                              daemon=True)
    worker.start()
    try:
        while not stop.is_set():
            _send_queued(node, channel_fd, timeout_s=0.1)  # SIGTERM's handler runs during this wait
        node.closing = True
        while not node.frames.empty():
            _send_queued(node, channel_fd, timeout_s=0.0)
    except BrokenPipeError:  # the bag process is gone: nothing to send to
        stop.set()
    finally:
        os.close(channel_fd)  # the bag process sees the pipe's end: everything is sent
    rclpy.try_shutdown()  # wakes the worker out of its wait
    worker.join(STOP_TIMEOUT_S)
    if worker.is_alive():  # stuck in a callback: the interpreter's exit would wait on it
        os._exit(0)
    executor.shutdown(timeout_sec=STOP_TIMEOUT_S)
    node.destroy_node()
    if errors:
        print(f"bag_recorder: {type(errors[0]).__name__}: {errors[0]}", file=sys.stderr)
        return 1
    return 0


# ----- the bag process --------------------------------------------------------------------------


class _Stop:
    """SIGINT/SIGTERM counter: the first asks for a stop, a second one to stop waiting for the ROS process."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, _signum: int, _frame: FrameType | None) -> None:
        self.count += 1


def _log(line: str) -> None:
    print(f"[bag_recorder] {line}", file=sys.stderr, flush=True)


def _start_ros_process(args: list[str] | None) -> tuple[subprocess.Popen[bytes], int]:
    """This module as the ROS process, with the ROS arguments of ``args`` (``sys.argv`` if None)."""
    read_fd, write_fd = os.pipe()
    arguments = (sys.argv if args is None else args)[1:]
    environment = dict(os.environ, **{CHANNEL_ENV: f"{write_fd}:{os.getpid()}"})
    try:
        process = subprocess.Popen([sys.executable, *ROS_PROCESS, *arguments],
                                   env=environment, pass_fds=(write_fd,), stdin=subprocess.DEVNULL)
    finally:
        os.close(write_fd)
    return process, read_fd


def _read(channel_fd: int, timeout_s: float) -> bytes | None:
    """What the pipe has within ``timeout_s`` (b"" if nothing yet; None at its end)."""
    ready, _, _ = select.select([channel_fd], [], [], timeout_s)
    if not ready:
        return b""
    data = os.read(channel_fd, _READ_BYTES)
    return data if data else None


class _BagProcess:
    """The bag side of :func:`main`: frames from the pipe into a RecordingSession, flushed periodically."""

    def __init__(self, channel_fd: int) -> None:
        self.channel_fd = channel_fd
        self.decoder = FrameDecoder()
        self.session: RecordingSession | None = None
        self.ended = False  # the pipe reached its end (the ROS process closed it or exited)
        self._next_flush = time.monotonic() + FLUSH_PERIOD_S

    def pump(self, timeout_s: float) -> None:
        """Read and write what arrives within ``timeout_s``; BagError (cannot open) and ChannelError propagate."""
        data = _read(self.channel_fd, timeout_s)
        if data is None:
            self.ended = True
            return
        for frame in self.decoder.feed(data):
            if self.session is None:
                if frame.kind != OPEN:
                    raise ChannelError(f"recorder channel: first frame of kind {frame.kind}: expected the "
                                       f"bag settings")
                output, storage, overwrite = open_settings(frame)
                writer = BagWriter(output, storage, overwrite=overwrite)
                writer.open()
                self.session = RecordingSession(writer, on_error=_log)
                _log(f"recording to {writer.path} ({storage})")
            else:
                self.session.handle(frame)
        if self.session is not None and time.monotonic() >= self._next_flush:
            self.session.writer.flush()
            self._next_flush = time.monotonic() + FLUSH_PERIOD_S

    def close(self) -> None:
        if self.session is None:
            return
        counts = self.session.close()
        summary = ", ".join(f"{topic}: {count}" for topic, count in sorted(counts.items())) or "no topics"
        _log(f"bag {self.session.writer.path} closed, {sum(counts.values())} messages ({summary})")


def _end(process: subprocess.Popen[bytes], timeout_s: float) -> int:
    """The ROS process's exit code, killed (-9) if it has not exited within ``timeout_s``."""
    try:
        return process.wait(timeout=max(timeout_s, 0.0))
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def main(args: list[str] | None = None) -> int:
    if help_requested(args):  # before anything starts: no ROS process, no bag
        print(PARAMETERS.help_text("bag_recorder", __doc__ or ""))
        return 0
    channel = os.environ.pop(CHANNEL_ENV, None)
    if channel is not None:
        channel_fd, parent_pid = (int(part) for part in channel.split(":"))
        return run_ros_process(channel_fd, parent_pid, args)
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    process, channel_fd = _start_ros_process(args)
    bag = _BagProcess(channel_fd)
    code = 0
    stop_deadline = float("inf")
    try:
        while not stop.count and not bag.ended:
            bag.pump(timeout_s=0.1)  # a signal's handler runs during this wait
        if stop.count:  # the ROS process sends what it has queued, then closes the pipe
            stop_deadline = time.monotonic() + STOP_TIMEOUT_S
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
            while not bag.ended and stop.count < 2 and time.monotonic() < stop_deadline:
                bag.pump(timeout_s=min(0.1, max(stop_deadline - time.monotonic(), 0.0)))
    except BagError as error:  # the bag cannot be created: nothing was recorded
        _log(str(error))
        code = 2
    except ChannelError as error:
        _log(f"{error}; closing the bag")
        code = 1
    finally:
        bag.close()
        os.close(channel_fd)
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
        # a ROS process that ended its pipe gets the rest of STOP_TIMEOUT_S to leave the DDS domain cleanly
        grace_s = STOP_TIMEOUT_S if stop_deadline == float("inf") else stop_deadline - time.monotonic()
        ros_code = _end(process, 0.0 if stop.count >= 2 else max(grace_s, 0.5))
    if code == 0 and not stop.count and ros_code != 0:  # the ROS process ended by itself, with an error
        code = ros_code if ros_code > 0 else 1
    return code


if __name__ == "__main__":
    sys.exit(main())
