"""Benchmark of the running motion_planner node: streaming jitter at 100 Hz and horizon-to-stream latency.

Starts ``motion_planner_node`` as its own process (``publish_timing:=true``), publishes horizons at 3 Hz
like the gesture_model node, and measures for ``--seconds``:

* jitter of the stream: inter-arrival times of /joint_trajectory at a subscriber in this process, and
  the node's own timer-callback start intervals (from ``~/timing``), as |interval - period| p50/p99;
* the timer callback's duration p50/p99;
* latency from a horizon's arrival in the node to the first published point planned after it
  (``~/timing``), p50/p99.

Floors (issue 6): jitter p99 <= 5 ms, horizon latency p99 <= 50 ms. Prints the numbers and whether
each floor holds. Usage::

    python bench/bench_planner_node.py [--seconds 20] [--library PATH.npz] [--rate 100] [--profile OUT.prof]

``--profile`` runs the node under cProfile (slower: its timings then say where time goes, not how much).

Without ``--library`` the node uses its default (the synthetic library, built on first use).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from gesture_interfaces.msg import MotionHorizon, MotionParameters

PARAMETERS = ("temporal_extent_s", "log_velocity", "log_displacement", "log_acceleration", "log_curvature")


class Probe(Node):
    def __init__(self) -> None:
        super().__init__("planner_bench_probe")
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.arrivals: list[float] = []
        self.timing: list[list[float]] = []
        self.create_subscription(JointTrajectory, "/bench/joint_trajectory",
                                 lambda _m: self.arrivals.append(time.monotonic()), reliable)
        self.create_subscription(Float64MultiArray, "/motion_planner/timing",
                                 lambda m: self.timing.append(list(m.data)), reliable)
        self.publisher = self.create_publisher(MotionHorizon, "/bench/horizon", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.rng = np.random.default_rng(0)
        self.create_timer(1.0 / 3.0, self.publish_horizon)

    def publish_horizon(self) -> None:
        message = MotionHorizon()
        now_ns = self.get_clock().now().nanoseconds
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
        message.first_step_stamp = message.header.stamp
        message.step_period.nanosec = 333_333_333
        # varied predictions (T around 0.6 s, log parameters spread), as a model would send
        for _ in range(9):
            values = [float(self.rng.uniform(0.3, 1.0))] + [float(v) for v in self.rng.normal(-0.5, 1.0, 4)]
            message.mean.append(MotionParameters(**dict(zip(PARAMETERS, values, strict=True))))
            message.stddev.append(MotionParameters(**dict.fromkeys(PARAMETERS, 0.2)))
        self.publisher.publish(message)


def percentiles(values: np.ndarray) -> str:
    return f"p50 {np.percentile(values, 50):7.3f}  p99 {np.percentile(values, 99):7.3f}  max {values.max():7.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--library", default="", help="library .npz (default: the node's default library)")
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--warmup", type=float, default=3.0, help="seconds ignored after the stream starts")
    parser.add_argument("--profile", default="", help="run the node under cProfile, writing its stats here")
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    profiler = ["-m", "cProfile", "-o", args.profile] if args.profile else []
    command = [sys.executable, *profiler, "-m", "motion_planner.planner_node", "--ros-args",
               "-p", "publish_timing:=true", "-p", f"stream_rate_hz:={args.rate}", "-p", "initial_state_timeout_s:=0.0",
               "-r", "horizon:=/bench/horizon", "-r", "joint_trajectory:=/bench/joint_trajectory"]
    if args.library:
        command += ["-p", f"library_path:={args.library}"]
    node_process = subprocess.Popen(command, env=os.environ.copy(), stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    probe = Probe()
    try:
        deadline = time.monotonic() + 60.0
        while not probe.arrivals and time.monotonic() < deadline and node_process.poll() is None:
            rclpy.spin_once(probe, timeout_sec=0.01)
        if not probe.arrivals:
            print("no stream from the node", file=sys.stderr)
            return 1
        start = time.monotonic() + args.warmup
        while time.monotonic() < start + args.seconds:
            rclpy.spin_once(probe, timeout_sec=0.01)
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
        node_process.send_signal(signal.SIGINT)
        output, _ = node_process.communicate(timeout=15)
    period_ms = 1e3 / args.rate
    arrivals = np.array([t for t in probe.arrivals if t >= start])
    timing = np.array([row for row in probe.timing if row[0] >= start])
    arrival_jitter = np.abs(np.diff(arrivals) * 1e3 - period_ms)
    timer_jitter = np.abs(np.diff(timing[:, 0]) * 1e3 - period_ms)
    duration_ms = timing[:, 1] * 1e3
    latency_ms = timing[~np.isnan(timing[:, 2]), 2] * 1e3
    load = os.getloadavg()
    print(f"motion_planner node at {args.rate:g} Hz for {args.seconds:g} s (load average {load[0]:.2f}, "
          f"{os.cpu_count()} CPUs); ms")
    print(f"  /joint_trajectory arrival interval  {len(arrivals):5d} msgs  mean {np.diff(arrivals).mean() * 1e3:.3f}")
    print(f"  arrival jitter |dt - {period_ms:g}|        {percentiles(arrival_jitter)}")
    print(f"  timer-callback start jitter         {percentiles(timer_jitter)}")
    print(f"  timer-callback duration             {percentiles(duration_ms)}")
    print(f"  horizon -> first point planned with it ({len(latency_ms)} horizons)  {percentiles(latency_ms)}")
    floors = {"arrival jitter p99 <= 5 ms": np.percentile(arrival_jitter, 99) <= 5.0,
              "timer jitter p99 <= 5 ms": np.percentile(timer_jitter, 99) <= 5.0,
              "horizon latency p99 <= 50 ms": latency_ms.size > 0 and np.percentile(latency_ms, 99) <= 50.0}
    for name, ok in floors.items():
        print(f"  floor {name}: {'PASS' if ok else 'FAIL'}")
    warnings = [line for line in output.splitlines() if "WARN" in line or "ERROR" in line]
    if warnings:
        print("node warnings:\n  " + "\n  ".join(warnings[:5]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
