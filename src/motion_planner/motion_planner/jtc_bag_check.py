"""Every ``/joint_trajectory`` message of a recorded bag through the JTC conformance checker, ROS-free.

Each message is checked by :func:`motion_planner.jtc_conformance.check` with the recorder's receive
time as "now" (what a joint_trajectory_controller subscribed beside the recorder would have seen);
the bag is read with :mod:`gesture_bag.bag_io` (rosbags, no rclpy). Used by ``scripts/demo.py`` and the
fault benchmark; on the command line::

    jtc-check-bag output/demo/bag [--controllers config/controllers/gesture_arm_controllers.yaml]
                                  [--joint-map character] [--topic /joint_trajectory]

prints ``checked N messages, rejected K`` with the count per broken rule, and the first reasons; exit
status 0 when none was rejected, 1 when some were, 2 when the bag cannot be read or holds no such topic.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

from motion_planner.jtc_conformance import JtcParameters, check, trajectory_from_message

TRAJECTORY_TOPIC = "/joint_trajectory"
NS_PER_S = 1_000_000_000


@dataclass
class BagCheck:
    """Messages checked and rejected; ``by_rule``: messages breaking each rule; ``first_reasons`` of the
    first ``keep`` rejected messages."""

    topic: str
    checked: int = 0
    rejected: int = 0
    by_rule: dict[str, int] = field(default_factory=dict)
    first_reasons: list[str] = field(default_factory=list)

    def summary(self) -> str:
        rules = ", ".join(f"{rule} {count}" for rule, count in sorted(self.by_rule.items()))
        lines = [f"{self.topic}: checked {self.checked} messages, rejected {self.rejected}"
                 + (f" ({rules})" if rules else "")]
        lines += [f"  {reason}" for reason in self.first_reasons]
        return "\n".join(lines)


def check_bag(bag: str | Path, parameters: JtcParameters, topic: str = TRAJECTORY_TOPIC,
              keep: int = 5) -> BagCheck:
    """Check every message of ``topic`` (BagError naming the bag when it cannot be read; ValueError
    when the bag has no such topic)."""
    from gesture_bag.bag_io import BagReader, MessageTypes

    result = BagCheck(topic)
    types = MessageTypes()
    with BagReader(bag) as reader:
        if topic not in reader.topics:
            raise ValueError(f"bag {bag}: no topic {topic} (topics: {sorted(reader.topics)})")
        msgtype = reader.topics[topic].msgtype
        types.ensure(msgtype)
        start_ns = reader.start_time_ns
        for message in reader.messages([topic]):
            problems = check(trajectory_from_message(types.typestore.deserialize_cdr(message.data, msgtype)),
                             message.timestamp_ns, parameters)
            result.checked += 1
            if problems:
                result.rejected += 1
                for rule in {p.split(":", 1)[0] for p in problems}:
                    result.by_rule[rule] = result.by_rule.get(rule, 0) + 1
                if len(result.first_reasons) < keep:
                    at = (message.timestamp_ns - start_ns) / NS_PER_S
                    more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
                    result.first_reasons.append(f"message {result.checked - 1} at {at:.3f} s: {problems[0]}{more}")
    return result


def parameters_for(controllers: Path | None, controller: str | None, joint_map: str) -> JtcParameters:
    """From a controller_manager YAML if given, else JTC's defaults for the joint map's joints."""
    if controllers is not None:
        return JtcParameters.from_controller_yaml(controllers, controller)
    from motion_planner.joint_map import load_joint_map

    return JtcParameters(joints=tuple(load_joint_map(joint_map).joint_names))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="jtc-check-bag", description=__doc__.split("\n")[0])
    parser.add_argument("bag", type=Path, help="rosbag2 directory or .mcap file")
    parser.add_argument("--controllers", type=Path, help="controller_manager YAML with the JTC's parameters")
    parser.add_argument("--controller", help="controller name in that YAML (default: its only JTC)")
    parser.add_argument("--joint-map", default="character",
                        help="without --controllers: the controller's joints are this joint map's (default character)")
    parser.add_argument("--topic", default=TRAJECTORY_TOPIC)
    parser.add_argument("--keep", type=int, default=5, help="rejected messages whose reasons are printed")
    args = parser.parse_args(argv)
    from gesture_bag.bag_io import BagError

    try:
        parameters = parameters_for(args.controllers, args.controller, args.joint_map)
        result = check_bag(args.bag, parameters, args.topic, args.keep)
    except (BagError, ValueError, OSError) as error:
        print(f"jtc-check-bag: {error}", file=sys.stderr)
        return 2
    print(result.summary())
    return 1 if result.rejected else 0


if __name__ == "__main__":
    sys.exit(main())
