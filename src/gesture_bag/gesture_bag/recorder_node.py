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

The recorder runs as two processes, so that stopping never depends on ROS: this module's
``main`` is the bag process (:mod:`gesture_bag.recorder_process`, which explains why); it starts this
module again as the ROS process (:class:`BagRecorder`, :func:`run_ros_process`), whose callbacks only
queue frames that its main thread sends down a pipe.
"""

from __future__ import annotations

import os
import queue
import sys
import time
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rosbags.interfaces import Qos

from gesture_bag.bag_io import DEFAULT_TOPICS, STORAGES, BagError, MessageTypes, adapt_qos
from gesture_bag.recorder_process import record_bag
from gesture_bag.recorder_ros_process import run_ros_process
from gesture_bag.recording import (
    encode_message,
    encode_open,
    encode_topic,
)
from gesture_bag.ros_conversions import message_class, qos_record, rclpy_qos
from gesture_ros.main import help_requested
from gesture_ros.parameters import Param, ParameterNode, ParameterTable

#: environment variable that makes this module the ROS process: "<pipe fd>:<bag process pid>"
CHANNEL_ENV = "GESTURE_BAG_RECORDER_CHANNEL"
#: how ``sys.executable`` runs the ROS process (its arguments follow); the module itself by default
ROS_PROCESS = ["-m", "gesture_bag.recorder_node"]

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


def main(args: list[str] | None = None) -> int:
    if help_requested(args):  # before anything starts: no ROS process, no bag
        print(PARAMETERS.help_text("bag_recorder", __doc__ or ""))
        return 0
    channel = os.environ.pop(CHANNEL_ENV, None)
    if channel is not None:
        channel_fd, parent_pid = (int(part) for part in channel.split(":"))
        return run_ros_process(channel_fd, parent_pid, args, BagRecorder)
    return record_bag(args, ROS_PROCESS, CHANNEL_ENV)


if __name__ == "__main__":
    sys.exit(main())
