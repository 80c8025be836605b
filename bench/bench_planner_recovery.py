"""Benchmark of the planner node's stall recovery (issue 6): how long ``SafeStream.recover_if_stalled``
takes after the node missed a whole look-ahead, with the node's default library and joint map.

* ``restart``: the current recovery, :meth:`AnimationStream.restart` on the existing stream;
* ``rebuild``: what the recovery did before (a new :class:`AnimationStream` from ``make_stream``, which
  recomputes the selector's segment summaries and distance calibration), for comparison.

Each repetition plays 0.5 s, then skips 0.5 s of ticks (a stall) and times the recovery. Prints p50/max.

Run:  python bench/bench_planner_recovery.py [--repeats 20]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from motion_planner.default_library import load_default_library
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.trajectory_stream import SafeStream
from motion_planner.watchdog import SafetyMode

DT = 0.01


def rebuild_recovery(safe: SafeStream, now: float) -> None:
    """The recovery as it was before AnimationStream.restart: a fresh stream from make_stream."""
    while len(safe._chain) > 1 and safe._chain[-1][0] > safe._last_sent_time + 1e-9:
        safe._chain.pop()
    q_last = safe._chain[-1][1]
    start = now - safe.point_period
    safe.stream = safe.make_stream(start, q_last)
    safe.stream.stop(start)
    safe.stream.next_points(now, 1)
    safe.stream.resume(now)
    safe._chain.append((start, q_last, np.zeros_like(q_last)))
    safe._last_sent_time = start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    library = load_default_library()
    joint_map = load_joint_map("character")
    config = PlannerConfig(point_period=DT, seed=0)
    rng = np.random.default_rng(0)
    means = library.parameters[rng.integers(library.n_segments, size=400)]

    def make(start_time: float, positions: np.ndarray) -> AnimationStream:
        return AnimationStream(library, joint_map, None, config, start_time, positions)

    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; default library "
          f"{library.n_segments} segments, joint map {joint_map.name}")
    for label in ("restart", "rebuild"):
        safe = SafeStream(make, joint_map.limits, DT, 11, 0.0, joint_map.rest_pose)
        safe.update_horizon(means, np.zeros_like(means), 0.0, 1 / 3)
        samples = []
        now = 0.0
        for _ in range(args.repeats):
            for _ in range(50):
                now += DT
                safe.set_mode(SafetyMode.RUNNING, now)
                safe.next_chunk(now)
                safe.prepare(now)
            now += 0.5  # the stall: no tick for half a second
            assert safe.stalled(now)
            start = time.perf_counter()
            if label == "restart":
                safe.recover_if_stalled(now)
            else:
                rebuild_recovery(safe, now)
            samples.append((time.perf_counter() - start) * 1e3)
            assert safe.next_chunk(now) is not None
        a = np.array(samples)
        print(f"stall recovery ({label}), {args.repeats} stalls: p50 {np.median(a):.3f} ms, max {a.max():.3f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
