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
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosbags.interfaces import Qos

from gesture_bag.bag_io import DEFAULT_TOPICS, STORAGES, BagError, BagWriter, MessageTypes, adapt_qos
from gesture_bag.ros_conversions import (
    NodeParameterError,
    declare_string_list,
    message_class,
    qos_record,
    rclpy_qos,
)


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
        self.writer.add_topic(topic, msgtype, offers)
        self._offers[topic] = offers
        qos = rclpy_qos(adapt_qos(offers, self.params["qos_depth"]))

        def on_message(data: bytes, topic: str = topic) -> None:
            self.record(topic, data, self.get_clock().now().nanoseconds)

        self._recorded[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.get_logger().info(f"recording {topic} [{msgtype}] "
                               f"{qos.reliability.name.lower()}/{qos.durability.name.lower()}")

    def record(self, topic: str, data: bytes, now_ns: int) -> None:
        """Write one message at ``now_ns``; under sim time before the first /clock, hold it until there is one.

        A 0 timestamp would put the bag's start at the epoch and make a replay wait decades for the
        second message, so held messages are written with the first valid clock reading, in order.
        """
        if now_ns <= 0:
            self._held.append((topic, data))
            return
        for held_topic, held_data in self._held:
            self.writer.write(held_topic, now_ns, held_data)
        self._held.clear()
        self.writer.write(topic, now_ns, data)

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
        """Finalise the bag (safe to call twice) and log the message count per topic."""
        if not self.writer.is_open:
            return dict(self.writer.counts)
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


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node: BagRecorder | None = None
    try:
        node = BagRecorder()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (NodeParameterError, BagError) as error:
        print(f"bag_recorder: {error}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
