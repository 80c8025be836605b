"""ROS 2 node ``bag_player``: replays a rosbag2 bag (MCAP or sqlite3) with its original timing, or faster.

Messages are read by :class:`gesture_bag.bag_io.BagReader` and published as the recorded
serialized bytes (no decoding); the schedule is :class:`gesture_bag.replay.ReplaySchedule`.
Parameters: ``config/bag_player.yaml``.

Start: ``bag_player --ros-args -p bag:=output/run1 -p rate:=4.0 -p publish_clock:=true``

Parameters: the table ``PARAMETERS`` (``bag_player --help`` prints it). ``publish_clock`` publishes
rosgraph_msgs/Clock on /clock with the replayed bag time, so nodes started with ``use_sim_time:=true`` run
on the bag's time axis at any rate (needed whenever ``rate != 1``); the clock goes out before every
message (never behind a message already out) and at ``clock_rate_hz`` in between, and the bag's own
/clock topic is then not replayed. ``loop`` shifts each pass by the bag's duration plus one mean
message interval, so replayed time keeps increasing. ``~/pause`` and ``~/resume`` (std_srvs/Trigger)
work at any time. ``start_delay_s`` covers DDS discovery (subscribers not matched yet miss volatile
messages); ``wait_for_subscribers`` waits for that many subscribers on every replayed topic, at most
``wait_timeout_s``, then starts anyway with a warning.

Topics whose message package is not installed are skipped with a warning (an error if named in
``topics``). QoS: each topic is offered with the reliability and durability every recorded publisher offered
(reliable / transient-local only if all were; ``bag_io.adapt_qos``), KEEP_LAST depth >= 10.

Timing: a monotonic clock; each message's lateness (published - due) is recorded and its p50/p99/max
logged at the end (``timing_errors_s``). Header stamps inside messages are not rewritten.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from collections.abc import Iterator
from typing import Any

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from gesture_bag.bag_io import BagError, BagMessage, BagReader, adapt_qos
from gesture_bag.player_parameters import PARAMETERS
from gesture_bag.replay import ReplaySchedule, parse_remaps, timing_summary
from gesture_bag.ros_conversions import message_class, rclpy_qos
from gesture_ros.main import run_node
from gesture_ros.parameters import ParameterError, ParameterNode
from gesture_ros.stamps import ns_to_time

CLOCK_TOPIC = "/clock"
# As fast as possible, one step publishes at most this many messages before serving the executor.
_BATCH = 200


class BagPlayer(ParameterNode):
    """Timed publication of a bag's serialized messages. See the module docstring."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("bag_player", PARAMETERS, **node_kwargs)
        self.remaps = parse_remaps(self.params["remap"])
        if self.params["rate"] != 1.0 and not self.params["publish_clock"]:
            self.get_logger().warning(
                f"rate {self.params['rate']:g} without publish_clock: downstream nodes on wall time see the bag's "
                f"messages on a different time axis than their stamps; set publish_clock:=true and "
                f"use_sim_time:=true downstream")
        self.reader = BagReader(self.params["bag"])  # BagError names the path
        self.replayed_topics = self._select_topics()
        self._publishers_by_topic: dict[str, Any] = {}
        for topic in list(self.replayed_topics):
            info = self.reader.topics[topic]
            try:
                cls = message_class(info.msgtype)
            except BagError as error:
                if topic in self.params["topics"]:
                    raise  # asked for by name: cannot do what was asked
                self.get_logger().warning(f"not replaying {topic}: {error}")
                self.replayed_topics.remove(topic)
                continue
            qos = rclpy_qos(adapt_qos(info.offered_qos_profiles))
            self._publishers_by_topic[topic] = self.create_publisher(cls, self.remaps.get(topic, topic), qos)
        self.clock_publisher = None
        if self.params["publish_clock"]:
            self.clock_publisher = self.create_publisher(
                Clock, CLOCK_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)

        self.published: Counter[str] = Counter()
        self.timing_errors_s: list[float] = []
        self.finished = False
        self.passes = 0
        counts = [self.reader.topics[t].message_count for t in self.replayed_topics]
        total = sum(counts)
        mean_gap = self.reader.duration_ns // max(self.reader.message_count - 1, 1)
        self._pass_period_ns = max(self.reader.duration_ns + mean_gap, 1_000_000)
        self._messages: Iterator[BagMessage] = iter(())
        self._next: BagMessage | None = None
        self._schedule: ReplaySchedule | None = None
        self._paused = bool(self.params["start_paused"])
        self._created_s = time.monotonic()
        self._last_clock_ns = -1
        self._next_clock_tick_s = 0.0
        self.get_logger().info(
            f"bag {self.reader.path}: {total} messages on {len(self.replayed_topics)} topics, "
            f"{self.reader.duration_ns * 1e-9:.3f} s, rate {self.params['rate']:g}"
            + (", publishing /clock" if self.clock_publisher else "")
            + (" (paused: call ~/resume)" if self._paused else ""))
        if total == 0:
            self.get_logger().warning(f"bag {self.reader.path}: nothing to replay")

    # ----- topics -------------------------------------------------------------------------------
    def _select_topics(self) -> list[str]:
        recorded = sorted(self.reader.topics)
        wanted = self.params["topics"]
        missing = [t for t in wanted if t not in self.reader.topics]
        if missing:
            raise ParameterError(
                f"parameter 'topics': {missing} not in bag {self.reader.path} (it has {recorded})")
        selected = wanted or recorded
        unknown_remaps = sorted(set(self.remaps) - set(recorded))
        if unknown_remaps:
            self.get_logger().warning(f"remap sources {unknown_remaps} are not topics of the bag")
        if self.params["publish_clock"] and CLOCK_TOPIC in selected:
            self.get_logger().info("publish_clock: the bag's own /clock messages are not replayed")
            selected = [t for t in selected if t != CLOCK_TOPIC]
        return selected

    # ----- services ---------------------------------------------------------------------------
    def _on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._paused = True
        if self._schedule is not None:
            self._schedule.pause(time.monotonic())
        response.success, response.message = True, "paused"
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._paused = False
        if self._schedule is not None:
            self._schedule.resume(time.monotonic())
        response.success, response.message = True, "resumed"
        return response

    # ----- playback ---------------------------------------------------------------------------
    def _ready_to_start(self, now_s: float) -> bool:
        if self._paused or now_s - self._created_s < self.params["start_delay_s"]:
            return False
        needed = self.params["wait_for_subscribers"]
        if needed <= 0:
            return True
        short = [t for t, pub in self._publishers_by_topic.items() if pub.get_subscription_count() < needed]
        if not short:
            return True
        if now_s - self._created_s >= self.params["start_delay_s"] + self.params["wait_timeout_s"]:
            self.get_logger().warning(f"starting without {needed} subscriber(s) on {short} "
                                      f"after {self.params['wait_timeout_s']:g} s")
            return True
        return False

    def _start_pass(self) -> None:
        self._messages = self.reader.messages(self.replayed_topics)
        self._next = next(self._messages, None)

    def _replay_time_ns(self, message: BagMessage) -> int:
        return message.timestamp_ns + self.passes * self._pass_period_ns

    def _publish_clock(self, replay_time_ns: int) -> None:
        if self.clock_publisher is not None and replay_time_ns > self._last_clock_ns:
            self.clock_publisher.publish(Clock(clock=ns_to_time(replay_time_ns)))
            self._last_clock_ns = replay_time_ns

    def step(self, now_s: float) -> float:
        """Publish what is due at wall time ``now_s``; returns the seconds until the next event."""
        if self.finished:
            return math.inf
        if self._schedule is None:
            if not self._ready_to_start(now_s):
                return 0.01
            self._start_pass()
            start_ns = self._next.timestamp_ns if self._next is not None else 0
            self._schedule = ReplaySchedule(start_ns, self.params["rate"], now_s)
            counts = ", ".join(f"{t}: {pub.get_subscription_count()}" for t, pub in self._publishers_by_topic.items())
            self.get_logger().info(f"replay starts {now_s - self._created_s:.2f} s after start-up "
                                   f"(subscribers {counts})")
        schedule = self._schedule
        if self._paused:
            return 0.01
        published = 0
        while self._next is not None and published < _BATCH:
            replay_ns = self._replay_time_ns(self._next)
            due_s = schedule.due_s(replay_ns)
            if due_s > now_s:
                break
            self._publish_clock(replay_ns)
            self._publishers_by_topic[self._next.topic].publish(self._next.data)
            if not schedule.as_fast_as_possible:
                self.timing_errors_s.append(time.monotonic() - due_s)
            self.published[self._next.topic] += 1
            published += 1
            self._next = next(self._messages, None)
            if self._next is None and self.params["loop"] and sum(self.published.values()):
                self.passes += 1
                self._start_pass()
            now_s = time.monotonic()
        if self._next is None:
            self._finish()
            return math.inf
        if schedule.as_fast_as_possible:
            return 0.0
        next_due_s = schedule.due_s(self._replay_time_ns(self._next))
        if self.clock_publisher is not None:
            if now_s >= self._next_clock_tick_s:
                # between messages: never ahead of the next message still to go out
                self._publish_clock(min(schedule.bag_time_ns(now_s), self._replay_time_ns(self._next)))
                self._next_clock_tick_s = now_s + 1.0 / self.params["clock_rate_hz"]
            return max(0.0, min(next_due_s, self._next_clock_tick_s) - now_s)
        return max(0.0, next_due_s - now_s)

    def _finish(self) -> None:
        self.finished = True
        counts = ", ".join(f"{t}: {n}" for t, n in sorted(self.published.items())) or "none"
        self.get_logger().info(f"replay done: {sum(self.published.values())} messages ({counts}); "
                               f"{timing_summary(self.timing_errors_s)}")

    def run(self) -> None:
        """Play until done (with ``exit_when_done``) or shutdown; the executor is served between messages."""
        while rclpy.ok():
            wait_s = self.step(time.monotonic())
            if self.finished and self.params["exit_when_done"]:
                return
            if wait_s > 0.002 or self.finished or self._paused:
                rclpy.spin_once(self, timeout_sec=0.0)
                wait_s = self.step(time.monotonic())
            elif wait_s == 0.0:
                rclpy.spin_once(self, timeout_sec=0.0)
            if wait_s > 0:
                time.sleep(min(wait_s, 0.05))


def main(args: list[str] | None = None) -> int:
    return run_node(BagPlayer, args, name="bag_player", description=__doc__ or "", parameters=PARAMETERS,
                    spin=lambda node: node.run(), exit_codes={BagError: 2}, on_exit=lambda node: node.reader.close())


if __name__ == "__main__":
    sys.exit(main())
