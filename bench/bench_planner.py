"""Benchmark of the motion planner (issue 6): selection time per decision with a 10,000-segment library,
blending time per frame, and the whole AnimationStream cost per streamed point. Prints measured numbers.

The 10,000-segment library is synthesised by replicating the real GENEA 2023 segments (both shared
samples, about 60 segments) and perturbing each copy's five parameters with Gaussian noise of 0.1
library standard deviations; copies share frames, and copy c of a take links to copy c of its
neighbours. Selection cost depends only on the number of segments, not on their values, so this measures
what a real 10,000-segment library would cost. Without the shared data the script uses a synthetic
library (smooth random motion) instead and says so.

Run:  python bench/bench_planner.py [--segments 10000] [--decisions 2000]
"""

from __future__ import annotations

import argparse
import gc
import os
import time
from pathlib import Path

import numpy as np

from motion_planner.blending import blend_step
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_distance import SegmentDistance
from motion_planner.segment_library import SegmentLibrary, build_library_from_bvh
from motion_planner.selection import Horizon, SegmentSelector, single_threaded_blas

SHARED = Path(os.environ.get("GESTURE_SHARED_DIR", Path(__file__).resolve().parents[2] / "shared"))


def base_library() -> tuple[SegmentLibrary, str]:
    paths = [SHARED / "data" / "mocap" / f"genea2023_sample{i}.bvh" for i in (1, 2)]
    if all(p.is_file() for p in paths):
        return build_library_from_bvh(paths, skeleton="genea2023"), "GENEA 2023 samples 1+2"
    from motion_planner.default_library import load_default_library

    return load_default_library(), "the default library, synthetic character motion (shared data absent)"


def replicate(lib: SegmentLibrary, n_segments: int, seed: int = 0) -> SegmentLibrary:
    copies = int(np.ceil(n_segments / lib.n_segments))
    rng = np.random.default_rng(seed)
    n = lib.n_segments
    index = np.tile(np.arange(n), copies)[:n_segments]
    block = np.repeat(np.arange(copies), n)[:n_segments] * n

    def relink(links: np.ndarray) -> np.ndarray:
        linked = links[index] + block
        return np.where((links[index] >= 0) & (linked < n_segments), linked, -1)

    noise = rng.normal(scale=0.1, size=(n_segments, 5)) * lib.parameters.std(axis=0)
    return SegmentLibrary(
        lib.joint_names, lib.joint_parents, lib.joint_weights, lib.frame_time, lib.local_rotations,
        lib.world_rotations, lib.hand_positions, lib.frame_start[index], lib.frame_count[index],
        lib.parameters[index] + noise, relink(lib.preceding), relink(lib.following), lib.take_index[index],
        lib.source_start_s[index], lib.take_names,
    )


def percentiles(samples_ms: list[float]) -> str:
    a = np.array(samples_ms)
    return f"p50 {np.percentile(a, 50):.3f} ms, p99 {np.percentile(a, 99):.3f} ms, max {a.max():.3f} ms"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=10_000)
    parser.add_argument("--decisions", type=int, default=2000)
    args = parser.parse_args()

    lib, origin = base_library()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (timings grow with load)")
    print(f"base library: {lib.n_segments} segments from {origin}")
    t0 = time.perf_counter()
    big = replicate(lib, args.segments)
    distance = SegmentDistance(big)
    print(f"library of {big.n_segments} segments (replicated + perturbed); summaries and distance "
          f"calibration: {time.perf_counter() - t0:.2f} s")

    rng = np.random.default_rng(1)
    horizons = [Horizon(big.parameters[rng.integers(big.n_segments, size=9)] + rng.normal(size=(9, 5)) * 0.2,
                        np.abs(rng.normal(size=(9, 5))) * 0.5, 0.0, 1 / 3) for _ in range(32)]
    # as motion_planner.planner_node does after its start-up: the objects made so far (library, scipy, numpy)
    # leave the collector's scans; without it a full collection inside a decision took 13-18 ms here
    gc.freeze()
    for label, stochastic in (("greedy", False), ("stochastic k=8", True)):
        selector = SegmentSelector(big, distance, stochastic=stochastic, seed=0)
        selector.select(0, horizons[0], 0.1)  # warm-up
        samples, cpu = [], []
        for k in range(args.decisions):
            current = int(rng.integers(big.n_segments))
            start, start_cpu = time.perf_counter(), time.thread_time()
            selector.select(current, horizons[k % len(horizons)], float(rng.uniform(0, 1)))
            samples.append((time.perf_counter() - start) * 1e3)
            cpu.append((time.thread_time() - start_cpu) * 1e3)
        # wall time is what the node waits; CPU time of this thread is the decision's own cost (on a shared
        # machine the wall-time tail also holds other processes' time slices)
        print(f"selection ({label}), {big.n_segments} segments, {args.decisions} decisions: wall "
              f"{percentiles(samples)}; CPU {percentiles(cpu)}")

    # could a cheap prefilter on the parameter cost alone (then successor costs of the survivors) keep the
    # greedy argmin? Successor costs are only known to be >= 0, so every segment whose weighted parameter
    # cost is below the chosen total could still win: that many successor costs an exact prefilter needs
    selector = SegmentSelector(big, distance, seed=0)
    fractions = []
    for k in range(200):
        total, param, _ = selector.costs(int(rng.integers(big.n_segments)), horizons[k % len(horizons)],
                                         float(rng.uniform(0, 1)))
        fractions.append(float(np.mean(selector.parameter_weight * param < total.min())))
    share = np.array(fractions) * 100
    print(f"exact parameter-first prefilter: segments still to score (parameter cost < chosen total), 200 "
          f"decisions: p50 {np.median(share):.0f}%, p90 {np.percentile(share, 90):.0f}%, max {share.max():.0f}%")

    samples = []
    for _ in range(200):
        i = int(rng.integers(big.n_segments))
        start = time.perf_counter()
        with single_threaded_blas():
            distance.successor_row(i)
        samples.append((time.perf_counter() - start) * 1e3)
    print(f"successor row S[i, :] ({big.n_segments} entries): {percentiles(samples)}")

    k = len(lib.joint_names)
    frames = lib.world_rotations[:400]
    current = lib.world_rotations[500]
    samples = []
    for f in range(1, len(frames)):
        start = time.perf_counter()
        current = blend_step(current, frames[f], frames[f - 1])
        samples.append((time.perf_counter() - start) * 1e3)
    print(f"velocity blending (section 7.4), {k} joints: {percentiles(samples)} per frame")

    stream = AnimationStream(lib, load_joint_map("character"), config=PlannerConfig(seed=0))
    stream.update_horizon(horizons[0].means, horizons[0].stddevs, 0.0, 1 / 3)
    samples = []
    now = 0.0
    for _ in range(1000):
        start = time.perf_counter()
        times, _, _ = stream.next_points(now, 10)
        samples.append((time.perf_counter() - start) * 1e3)
        now = float(times[0]) + stream.config.point_period
    print(f"AnimationStream.next_points(now, 10) at 100 points/s (one new point per call: selection, blend, "
          f"map to {len(stream.joint_names)} joints, limits): {percentiles(samples)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
