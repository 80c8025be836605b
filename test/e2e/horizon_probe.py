"""Helper process of test_netns.py: waits for horizons (and trajectories) that answer heard syllables.

    python test/e2e/horizon_probe.py --min-seq 3 [--trajectory] [--timeout 40]

Subscribes /gesture/horizon (and /joint_trajectory) and exits 0 as soon as a horizon with
``last_syllable_seq >= --min-seq`` has arrived (plus one trajectory message when ``--trajectory``), 1 on
timeout. Prints one JSON line with what it received either way.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from gesture_interfaces.msg import MotionHorizon


class HorizonProbe(Node):
    def __init__(self) -> None:
        super().__init__("horizon_probe")
        self.horizons = 0
        self.max_seq = -1
        self.trajectories = 0
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(MotionHorizon, "/gesture/horizon", self.on_horizon, qos)
        self.create_subscription(JointTrajectory, "/joint_trajectory", self.on_trajectory, qos)

    def on_horizon(self, message: MotionHorizon) -> None:
        self.horizons += 1
        if not message.in_silence or message.last_syllable_seq > 0:
            self.max_seq = max(self.max_seq, int(message.last_syllable_seq))

    def on_trajectory(self, message: JointTrajectory) -> None:
        self.trajectories += 1


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--min-seq", type=int, default=3)
    parser.add_argument("--trajectory", action="store_true")
    parser.add_argument("--timeout", type=float, default=40.0)
    args = parser.parse_args()
    rclpy.init()
    node = HorizonProbe()
    deadline = time.monotonic() + args.timeout
    ok = False
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            ok = node.max_seq >= args.min_seq and (node.trajectories > 0 or not args.trajectory)
            if ok:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps({"horizons": node.horizons, "max_syllable_seq": node.max_seq,
                      "trajectories": node.trajectories}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
