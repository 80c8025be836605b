"""Benchmark of rosbag2 record and replay (issue 7, gesture_bag): throughput and replay timing.

Prints, in one run:
1. writer throughput (messages/s) of ``gesture_bag.bag_io.BagWriter`` alone, MCAP and sqlite3, for
   serialized JointState messages (the largest steady pipeline topic: 23 joints at 100 Hz);
2. recorder throughput over DDS: this process publishes JointState messages at paced rates (reliable,
   depth 1000), the ``bag_recorder`` node (its own process) records them; share recorded and messages/s;
3. replay timing at rate 1: a bag of 100 Hz messages played by the ``bag_player`` process; the player's
   own lateness against its schedule (published - due) and, at a subscriber in this process, the arrival
   jitter (arrival - first arrival - recorded offset), each as p50/p99/max in ms.

Run: source scripts/env.sh && python bench/bench_bag.py [--replay-seconds 5] [--record-rates 1000 3000 ...]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from gesture_bag.bag_io import STORAGES, BagReader, BagWriter, make_qos

JOINT_STATE = "sensor_msgs/msg/JointState"
N_JOINTS = 23


def joint_state(k: int) -> JointState:
    message = JointState(name=[f"joint_{j}" for j in range(N_JOINTS)])
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(k * 10_000_000, 1_000_000_000)
    message.position = [0.01 * k + j for j in range(N_JOINTS)]
    message.velocity = [0.0] * N_JOINTS
    message.effort = [0.0] * N_JOINTS
    return message


def percentiles(values_s: np.ndarray) -> str:
    ms = np.asarray(values_s) * 1e3
    p50, p99 = np.percentile(ms, [50, 99])
    return f"p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {ms.max():.3f} ms (n={ms.size})"


def bench_writer(folder: Path, n_messages: int) -> None:
    data = serialize_message(joint_state(1))
    for storage in STORAGES:
        start = time.perf_counter()
        with BagWriter(folder / f"writer_{storage}", storage) as bag:
            bag.add_topic("/joint_states", JOINT_STATE, [make_qos()])
            for k in range(n_messages):
                bag.write("/joint_states", k * 10_000_000, data)
        elapsed = time.perf_counter() - start
        print(f"  BagWriter {storage:7s}: {n_messages / elapsed:10.0f} msgs/s "
              f"({n_messages} x {len(data)} B in {elapsed:.2f} s, close included)")


def spin_for(node: Node, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)


def start_node(module: str, *parameters: str) -> subprocess.Popen[str]:
    arguments = [sys.executable, "-m", f"gesture_bag.{module}", "--ros-args"]
    for parameter in parameters:
        arguments += ["-p", parameter]
    return subprocess.Popen(arguments, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def stop_node(process: subprocess.Popen[str]) -> str:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=30)
    return output


def publish_paced(node: Node, publisher: object, payload: list[bytes], rate_hz: float) -> float:
    """Publish ``payload`` at ``rate_hz`` (batches every millisecond); returns the achieved rate."""
    start = time.perf_counter()
    for k, data in enumerate(payload):
        due = start + k / rate_hz
        while time.perf_counter() < due:
            time.sleep(0.0005)
        publisher.publish(data)  # type: ignore[attr-defined]
    return len(payload) / (time.perf_counter() - start)


def bench_recorder(node: Node, folder: Path, rates_hz: list[float], seconds: float) -> None:
    """Recorder (its own process) fed at increasing paced rates, one bag per rate."""
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    for rate_hz in rates_hz:
        bag = folder / f"recorded_{rate_hz:g}"
        publisher = node.create_publisher(JointState, "/joint_states", reliable)
        recorder = start_node("recorder_node", f"output:={bag}", "discovery_period_s:=0.2",
                              "pipeline_topics:=false", "topics:=['/joint_states']")
        deadline = time.monotonic() + 20
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            spin_for(node, 0.05)
        n = round(rate_hz * seconds)
        payload = [serialize_message(joint_state(k)) for k in range(n)]
        achieved = publish_paced(node, publisher, payload, rate_hz)
        spin_for(node, 1.0)  # let the recorder drain its queue
        stop_node(recorder)
        node.destroy_publisher(publisher)
        with BagReader(bag) as reader:
            stamps = np.array([m.timestamp_ns for m in reader.messages()]) * 1e-9
        span = stamps[-1] - stamps[0] if stamps.size > 1 else float("nan")
        print(f"  offered {achieved:8.0f} msgs/s for {seconds:g} s: recorded {stamps.size}/{n} "
              f"({100 * stamps.size / n:5.1f} %), {stamps.size / span:8.0f} msgs/s over the recorded span")


def bench_replay(node: Node, folder: Path, seconds: float) -> None:
    bag = folder / "replay"
    n = round(seconds * 100)
    offsets_ns = np.arange(n) * 10_000_000
    with BagWriter(bag) as writer:
        writer.add_topic("/joint_states", JOINT_STATE, [make_qos("reliable", "volatile", 100)])
        for k, offset in enumerate(offsets_ns):
            writer.write("/joint_states", 5_000_000_000 + int(offset), serialize_message(joint_state(k)))
    arrivals: list[float] = []
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    subscription = node.create_subscription(JointState, "/joint_states", lambda _: arrivals.append(time.monotonic()),
                                            reliable, raw=True)
    player = start_node("player_node", f"bag:={bag}", "rate:=1.0", "wait_for_subscribers:=1", "start_delay_s:=0.3")
    deadline = time.monotonic() + seconds + 30
    while player.poll() is None and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.001)
    spin_for(node, 0.3)
    output = stop_node(player)
    node.destroy_subscription(subscription)
    match = re.search(r"timing error over (\d+) messages: p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", output)
    if match:
        print(f"  player lateness vs schedule: p50 {match[2]} ms, p99 {match[3]} ms, max {match[4]} ms "
              f"(n={match[1]})")
    else:
        print(f"  player printed no timing line:\n{output}")
    if len(arrivals) != n:
        print(f"  subscriber received {len(arrivals)}/{n} messages")
        return
    deviation = np.array(arrivals) - arrivals[0] - offsets_ns * 1e-9
    deviation -= np.median(deviation)  # the constant part is transport latency, not jitter
    print(f"  subscriber arrival jitter |arrival - schedule|: {percentiles(np.abs(deviation))}")
    span = arrivals[-1] - arrivals[0]
    print(f"  replayed span {span:.4f} s for {offsets_ns[-1] * 1e-9:.4f} s recorded "
          f"(rate error {(span / (offsets_ns[-1] * 1e-9) - 1) * 100:+.3f} %)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--writer-messages", type=int, default=50_000)
    parser.add_argument("--record-rates", type=float, nargs="+", default=[1000.0, 3000.0, 6000.0, 12000.0])
    parser.add_argument("--record-seconds", type=float, default=2.0)
    parser.add_argument("--replay-seconds", type=float, default=5.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_bag_") as tmp:
        folder = Path(tmp)
        print("1. writer throughput (serialized JointState, 23 joints)")
        bench_writer(folder, args.writer_messages)
        rclpy.init()
        node = Node("bench_bag")
        try:
            print("2. recorder over DDS (bag_recorder process, MCAP)")
            bench_recorder(node, folder, args.record_rates, args.record_seconds)
            print(f"3. replay at rate 1 (bag_player process, {args.replay_seconds:g} s of 100 Hz JointState)")
            bench_replay(node, folder, args.replay_seconds)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()


if __name__ == "__main__":
    main()
