"""A starved receiver against the planner, ROS-free: what a stock joint_trajectory_controller executes.

    source scripts/env.sh && python bench/bench_starved_receiver.py [--seconds 6] [--fault-at-s 2]

The planner node's session (default parameters, the default motion library, horizons asking for its
liveliest motion: the 95th percentile of every parameter) streams to :class:`motion_planner.stock_jtc.StockJtc`
(a stock JTC, position interface, ideal servo, 100 Hz) for ``--seconds``; at ``--fault-at-s`` one fault:

- ``starved S``: the receiver's executor does not run for S s (no message processed, they queue keep-last 10;
  no joint state), its control loop does; then it processes the queue;
- ``joint_states lost S``: only its joint states are lost for S s (it runs every message);
- ``late S``: every message sent in S s reaches it after its end (dropped); it runs and publishes.

Each fault once with the default parameters (the closed loop and its hold for silent joint_states) and once
with ``replan_tolerance_rad`` 0 (no closed loop: what the planner streamed before the hold, whatever the
closed loop). Printed per run, from the receiver's command (= its executed motion, ``executed_motion``):
the largest step any accepted message's first command takes from the command before it (rad, and in
periods of motion at the velocity limit; 1 is what the stream itself may do), the peak executed velocity and
acceleration as multiples of the URDF limits, messages dropped, holds for silent joint_states, closed-loop
re-plans and the largest step of a re-plan's first point from the arm (periods).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import numpy as np

from motion_planner.default_library import load_default_library
from motion_planner.joint_map import load_joint_map
from motion_planner.stock_jtc import ReceiverRun, StockJtc, planner_session

DT = 0.01


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--fault-at-s", type=float, default=2.0)
    args = parser.parse_args(argv)
    library = load_default_library()
    joint_map = load_joint_map("character")
    limits = joint_map.limits
    means = np.tile(np.quantile(library.parameters, 0.95, axis=0), (9, 1))
    at = args.fault_at_s

    def window(length: float) -> Callable[[float], bool]:
        return lambda t: at <= t < at + length - 1e-9

    faults: list[tuple[str, dict[str, Callable[[float], bool]]]] = [
        *[(f"starved {s:g} s", {"starved": window(s)}) for s in (0.15, 0.4, 1.5)],
        ("joint_states lost 0.4 s", {"unheard": window(0.4)}),
        ("late 0.5 s", {"late": window(0.5)}),
    ]
    print(f"default library ({library.n_segments} segments), 95th-percentile horizons, fault at {at:g} s of "
          f"{args.seconds:g} s; steps in periods of motion at the velocity limit ({DT * 1e3:g} ms)")
    print(f"{'fault':24s} {'planner':22s} {'max step':>16s} {'v/lim':>6s} {'a/lim':>7s} {'dropped':>7s} "
          f"{'holds':>5s} {'replans':>7s} {'re-plan step':>12s}")
    for name, fault in faults:
        for label, parameters in (("hold (default)", {}), ("no closed loop", {"replan_tolerance_rad": 0.0})):
            run = ReceiverRun(planner_session(library, joint_map, **parameters),
                              StockJtc(joint_map.rest_pose, limits, DT), means)
            run.run(0.0, args.seconds, **fault)
            receiver = run.receiver
            motion = receiver.motion()
            steps = np.abs(np.diff(motion.positions, axis=0))
            accepted_at = {round(a.time / DT) for a in receiver.accepted}
            step_rad = max((float(steps[k - 1].max()) for k in accepted_at if k >= 1), default=0.0)
            worst = max(a.step_periods for a in receiver.accepted)
            one_period = limits.velocity * DT
            replan = max((float(np.max(np.abs(first - arm) / one_period)) for _, first, arm in run.restarts),
                         default=0.0)
            loop = run.session.closed_loop
            print(f"{name:24s} {label:22s} {step_rad:7.3f} rad {worst:5.2f} {motion.velocity_ratios().max():6.2f} "
                  f"{motion.acceleration_ratios().max():7.2f} {receiver.rejected:7d} {loop.silent_holds:5d} "
                  f"{loop.replans:7d} {replan:12.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
