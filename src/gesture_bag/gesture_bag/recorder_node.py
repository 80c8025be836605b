"""ROS 2 node ``bag_recorder``: records topics to a rosbag2 bag (MCAP or sqlite3) without ``ros2 bag``.

The bag is written by :class:`gesture_bag.bag_io.BagWriter`; this class only discovers topics,
subscribes and hands the serialized bytes over. Parameters: ``config/bag_recorder.yaml``.

Start: ``bag_recorder --ros-args -p output:=output/run1`` (Ctrl-C or SIGTERM to stop; the bag is
finalised either way and per-topic counts are logged).

Parameters:

- ``output`` (string, default ``""`` = ``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the working directory): the
  bag directory. An existing path is refused (exit code 2, message naming it) unless ``overwrite``.
- ``overwrite`` (bool, false): replace an existing *bag* directory (never any other directory).
- ``storage`` (``mcap`` | ``sqlite3``, default ``mcap``).
- ``pipeline_topics`` (bool, true): record the pipeline's topics (``bag_io.DEFAULT_TOPICS``:
  /speech/syllables, /gesture/horizon, /joint_trajectory, /joint_states, /clock, /audio).
- ``topics`` (string list, ``[]``): more topics to record (relative names resolve in the node's namespace).
- ``all_topics`` (bool, false): record every topic that appears in the graph.
- ``exclude_topics`` (string list, ``[/rosout, /parameter_events]``): never recorded.
- ``discovery_period_s`` (float, 1.0): how often the graph is polled for new publishers.
- ``qos_depth`` (int, 1000): subscription history depth (deep, so bursts are not dropped).

Subscriptions start when a topic first has a publisher (its type is then known). Each is raw
(serialized bytes, no deserialisation) with rosbag2's adapted QoS: reliable only if every
publisher offers reliable, transient-local only if every publisher offers it (so latched
messages published before the recorder started are recorded too). The publishers' offered
profiles are stored per topic (``offered_qos_profiles``) for the player.

Timestamps are the node clock at reception (with ``use_sim_time`` the /clock time). Under sim time,
messages that arrive before the first /clock are held and written with the first clock reading (a 0
stamp would make the bag start at the epoch); graph discovery runs on the steady clock either way.

Stopping (the recorder once hung for 10 min ignoring SIGINT and SIGTERM, leaving a 0-byte MCAP):

- The executor spins in a worker thread; its callbacks only queue what they receive. The main
  thread owns the bag (it opened it, and sqlite3 connections are bound to their thread): it writes
  the queue, flushes, and watches a stop flag that ``main``'s own SIGINT/SIGTERM handlers set
  (rclpy's are off). It holds no ROS call, so it sees the flag within 0.1 s however busy or blocked
  the callbacks are; it then writes what is queued, closes the bag, shuts rclpy down and joins the
  worker for at most ``STOP_TIMEOUT_S``; a worker still stuck in a callback is left behind and the
  process exits (``os._exit``) with the bag closed. A second signal exits at once
  (``os._exit``), and a ``faulthandler`` watchdog armed at the stop request dumps every thread's
  stack and exits if the shutdown itself hangs for ``2 x STOP_TIMEOUT_S`` (so a hang names its cause).
- A killed recorder (SIGKILL, power loss) keeps what it flushed: every ``FLUSH_PERIOD_S`` the open
  MCAP chunk is closed and written to the file (rosbags' writer otherwise keeps up to 1 MiB in
  memory and writes only on close), sqlite3 commits. The MCAP then lacks its summary and the bag its
  metadata.yaml, so rosbags cannot open it, but the chunks are complete records: the ``mcap``
  library's ``StreamReader`` (or ``mcap recover`` / ``ros2 bag reindex``) reads every flushed
  message. rosbags' Writer has no public flush, so :meth:`BagRecorder.flush` uses its storage
  objects (checked with ``hasattr``; without them it does nothing).
"""

from __future__ import annotations

import faulthandler
import os
import queue
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import Qos

from gesture_bag.bag_io import DEFAULT_TOPICS, STORAGES, BagError, BagWriter, MessageTypes, adapt_qos
from gesture_bag.ros_conversions import (
    NodeParameterError,
    declare_string_list,
    message_class,
    qos_record,
    rclpy_qos,
)

#: how often buffered messages go to the file (what a SIGKILL can lose at most)
FLUSH_PERIOD_S = 1.0
#: how long the executor thread may take to stop after the bag is closed
STOP_TIMEOUT_S = 3.0


def default_output_name(now: float | None = None) -> str:
    """rosbag2's default bag name: ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S", time.localtime(now))


class BagRecorder(Node):
    """Graph discovery + raw subscriptions -> BagWriter. See the module docstring."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("bag_recorder", **node_kwargs)
        self.params = self._read_parameters()
        self.wanted_topics = self._named_topics()
        self.excluded_topics = {self.resolve_topic_name(t) for t in self.params["exclude_topics"]}
        self.types = MessageTypes()
        self.writer = BagWriter(self.params["output"], self.params["storage"],
                                overwrite=self.params["overwrite"], types=self.types)
        self._recorded: dict[str, Any] = {}  # topic -> raw subscription
        self._offers: dict[str, list[Qos]] = {}
        self._skipped: set[str] = set()  # topics that cannot be recorded (warned once)
        self._warned_qos: set[str] = set()
        self._held: list[tuple[str, bytes]] = []  # received before the (sim) clock started
        # callbacks (executor thread) queue ("topic", name, (type, offers)) and ("message", name, (stamp, bytes));
        # the thread that opened the bag writes them (write_pending)
        self._pending: queue.SimpleQueue[tuple[str, str, Any]] = queue.SimpleQueue()
        self._closing = False
        self._failed_topics: set[str] = set()  # add_topic failed in the writer: their messages are dropped
        self.writer.open()  # BagError (exists, cannot create) stops the node before anything runs
        self.get_logger().info(
            f"recording to {self.writer.path} ({self.params['storage']}): "
            + ("all topics" if self.params["all_topics"] else ", ".join(sorted(self.wanted_topics)))
        )
        try:
            self.discover()
        except BaseException:
            self.writer.close()  # the bag stays valid whatever stopped the start
            raise
        # discovery runs on the steady clock: under use_sim_time a node-clock timer would wait for /clock,
        # which a bag player only publishes once its subscribers (this recorder among them) are there
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.params["discovery_period_s"], self.discover, clock=steady)

    # ----- parameters -------------------------------------------------------------------------
    def _read_parameters(self) -> dict[str, Any]:
        p: dict[str, Any] = {
            "output": self.declare_parameter("output", "").value,
            "overwrite": self.declare_parameter("overwrite", False).value,
            "storage": self.declare_parameter("storage", "mcap").value,
            "pipeline_topics": self.declare_parameter("pipeline_topics", True).value,
            "topics": declare_string_list(self, "topics", []),
            "all_topics": self.declare_parameter("all_topics", False).value,
            "exclude_topics": declare_string_list(self, "exclude_topics", ["/rosout", "/parameter_events"]),
            "discovery_period_s": float(self.declare_parameter(
                "discovery_period_s", 1.0, ParameterDescriptor(dynamic_typing=True)).value),
            "qos_depth": self.declare_parameter("qos_depth", 1000).value,
        }
        if p["storage"] not in STORAGES:
            raise NodeParameterError(f"parameter 'storage': expected {' | '.join(STORAGES)}, got {p['storage']!r}")
        if not 0.05 <= p["discovery_period_s"] <= 60.0:
            raise NodeParameterError(
                f"parameter 'discovery_period_s': expected 0.05..60 s, got {p['discovery_period_s']!r}")
        if p["qos_depth"] < 1:
            raise NodeParameterError(f"parameter 'qos_depth': expected >= 1, got {p['qos_depth']!r}")
        if not p["output"].strip():
            p["output"] = default_output_name()
        p["output"] = str(Path(p["output"]).expanduser())
        return p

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
            if self._closing:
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
        self._pending.put(("topic", topic, (msgtype, offers)))
        self._offers[topic] = offers
        qos = rclpy_qos(adapt_qos(offers, self.params["qos_depth"]))

        def on_message(data: bytes, topic: str = topic) -> None:
            self.record(topic, data, self.get_clock().now().nanoseconds)

        self._recorded[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.get_logger().info(f"recording {topic} [{msgtype}] "
                               f"{qos.reliability.name.lower()}/{qos.durability.name.lower()}")

    def record(self, topic: str, data: bytes, now_ns: int) -> None:
        """Queue one message received at ``now_ns`` for :meth:`write_pending` (any thread)."""
        if not self._closing:
            self._pending.put(("message", topic, (now_ns, data)))

    def write_pending(self, timeout_s: float = 0.0) -> int:
        """Write every queued topic and message (waiting up to ``timeout_s`` for the first); returns the count.

        Call from the thread that opened the bag. Under sim time, messages stamped 0 (before the first
        /clock) are held and written with the first valid clock reading, in order: a 0 timestamp
        would put the bag's start at the epoch and make a replay wait decades for the second message.
        """
        written = 0
        try:
            item = self._pending.get(timeout=timeout_s) if timeout_s > 0 else self._pending.get_nowait()
            while True:
                kind, topic, payload = item
                if kind == "topic":
                    self._add_topic(topic, *payload)
                elif topic not in self._failed_topics:
                    self._write_message(topic, *payload)
                    written += 1
                item = self._pending.get_nowait()
        except queue.Empty:
            return written

    def _add_topic(self, topic: str, msgtype: str, offers: list[Qos]) -> None:
        try:
            self.writer.add_topic(topic, msgtype, offers)
        except BagError as error:
            self._failed_topics.add(topic)
            self.get_logger().error(f"not recording {topic}: {error}")

    def _write_message(self, topic: str, now_ns: int, data: bytes) -> None:
        if now_ns <= 0:
            self._held.append((topic, data))
            return
        for held_topic, held_data in self._held:
            self.writer.write(held_topic, now_ns, held_data)
        self._held.clear()
        self.writer.write(topic, now_ns, data)

    def flush(self) -> None:
        """Put everything written so far into the file, so a killed recorder leaves it readable.

        MCAP: close the pending chunk (rosbags starts a new one) and flush the file buffer; sqlite3:
        commit. Uses the storage objects of rosbags' Writer (it has no public flush); call from the
        thread that opened the bag.
        """
        storage = getattr(getattr(self.writer, "_writer", None), "storage", None)
        if storage is None:
            return
        if hasattr(storage, "close_chunk") and hasattr(storage, "bio") and hasattr(storage, "chunk"):
            if storage.chunk.bio.tell() > 0:
                storage.close_chunk()
            storage.bio.flush()
        elif hasattr(storage, "conn"):
            storage.conn.commit()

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

    def close(self) -> dict[str, int]:
        """Write what is queued, finalise the bag (safe to call twice) and log the message count per topic.

        Messages that arrive from here on are dropped. Call from the thread that opened the bag.
        """
        self._closing = True
        if not self.writer.is_open:
            return dict(self.writer.counts)
        self.write_pending()
        if self._held:  # the clock never started: keep the messages, at time 0
            self.get_logger().warning(f"{len(self._held)} messages received before any /clock are stored at time 0")
            for topic, data in self._held:
                self.writer.write(topic, 0, data)
            self._held.clear()
        self.writer.close()
        counts = dict(self.writer.counts)
        summary = ", ".join(f"{topic}: {count}" for topic, count in sorted(counts.items())) or "no topics"
        line = f"bag {self.writer.path} closed, {sum(counts.values())} messages ({summary})"
        if self.context.ok():
            self.get_logger().info(line)
        else:  # after Ctrl-C the context is gone and /rosout cannot take the line
            print(f"[bag_recorder] {line}", file=sys.stderr)
        return counts


def install_stop_handlers(stop: threading.Event) -> None:
    """SIGINT/SIGTERM set ``stop``; a second one exits at once (the first one's shutdown is stuck)."""

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        if stop.is_set():
            os._exit(128 + signum)
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)


def _spin(executor: SingleThreadedExecutor, stop: threading.Event, errors: list[BaseException]) -> None:
    """The executor loop of the worker thread: until ``stop`` or rclpy shutdown; errors go to ``errors``."""
    try:
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except BaseException as error:  # reported by the main thread, which also closes the bag
        if executor.context.ok():
            errors.append(error)
    finally:
        stop.set()


def main(args: list[str] | None = None) -> int:
    # rclpy's handlers would shut the context down from its signal thread and raise KeyboardInterrupt
    # wherever the main thread is; ours only set a flag that the (otherwise idle) main thread acts on
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    install_stop_handlers(stop)
    try:
        node = BagRecorder()
    except (NodeParameterError, BagError) as error:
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
        next_flush = time.monotonic() + FLUSH_PERIOD_S
        while not stop.is_set():
            node.write_pending(timeout_s=0.1)  # a signal's handler runs during this wait
            if time.monotonic() >= next_flush:
                node.flush()
                next_flush = time.monotonic() + FLUSH_PERIOD_S
    finally:
        faulthandler.dump_traceback_later(2 * STOP_TIMEOUT_S, exit=True)  # a hung shutdown names its cause
        stop.set()
        node.close()
        rclpy.try_shutdown()  # wakes the worker out of its wait
        worker.join(STOP_TIMEOUT_S)
        if worker.is_alive():
            print(f"[bag_recorder] executor still busy {STOP_TIMEOUT_S:g} s after the stop; bag closed, exiting",
                  file=sys.stderr, flush=True)
            sys.stdout.flush()
            os._exit(0)  # the interpreter's exit would wait on (and tear down rclpy under) the busy callback
        else:
            executor.shutdown(timeout_sec=STOP_TIMEOUT_S)
            node.destroy_node()
        faulthandler.cancel_dump_traceback_later()
    if errors:
        print(f"bag_recorder: {type(errors[0]).__name__}: {errors[0]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
