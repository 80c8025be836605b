"""Plot the motion energy z of a BVH file with its gesture-phase boundaries (report section 2.2).

Usage::

    python bench/plot_segmentation.py FILE.bvh -o output/segmentation.png [--skeleton NAME|PATH]
        [--threshold 1.0] [--min-length 0.3] [--min-integral 1.0] [--max-length 1.5] [--smoothing 0.05]
        [--start 0] [--duration 0]
    python bench/plot_segmentation.py FILE.bvh [FILE.bvh ...] --sweep

``--sweep`` prints, for a grid of hyper-parameters, the segment count and the share of segments
lasting 0.3-1.5 s (the usual length of a gesture phase) in each file; it is how the defaults of
``GesturePhaseSegmenter`` were chosen.

Top panel: z (log scale) raw and smoothed, the threshold, and the segment boundaries. Bottom panel:
speed of both hands (m/s) with the same boundaries, so a person can check that boundaries fall in the
dips between strokes. Prints the number of segments, their length distribution and the quartiles of
the five motion parameters of section 3.3 (T, V, D, A, C) in both readings.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from gesture_motion.bvh import read_bvh
from gesture_motion.kinematics import forward_kinematics, hand_positions, report_angular_velocities
from gesture_motion.motion_parameters import segment_parameters
from gesture_motion.segmentation import GesturePhaseSegmenter, motion_energy, motion_energy_of
from gesture_motion.skeleton import detect_skeleton_map, load_skeleton_map


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bvh", type=Path, nargs="+")
    parser.add_argument("-o", "--output", type=Path, help="PNG to write (plot of the first file)")
    parser.add_argument("--sweep", action="store_true", help="print a hyper-parameter sweep instead")
    parser.add_argument("--skeleton", default=None, help="skeleton map name or YAML path (default: detect)")
    defaults = GesturePhaseSegmenter()
    parser.add_argument("--threshold", type=float, default=defaults.threshold)
    parser.add_argument("--min-length", type=float, default=defaults.min_length_s)
    parser.add_argument("--min-integral", type=float, default=defaults.min_integral)
    parser.add_argument("--max-length", type=float, default=defaults.max_length_s)
    parser.add_argument("--smoothing", type=float, default=defaults.smoothing_s)
    parser.add_argument("--start", type=float, default=0.0, help="first second to plot")
    parser.add_argument("--duration", type=float, default=0.0, help="seconds to plot (0: all)")
    args = parser.parse_args()
    if args.sweep:
        sweep(args.bvh, args.skeleton)
        return
    if args.output is None:
        parser.error("-o/--output is required unless --sweep is given")
    args.bvh = args.bvh[0]

    motion = read_bvh(args.bvh)
    skeleton = load_skeleton_map(args.skeleton) if args.skeleton else detect_skeleton_map(motion)
    resolved = skeleton.resolve(motion)
    pose = forward_kinematics(motion, skeleton.scale_to_metres)
    _, omega = report_angular_velocities(motion, resolved, pose)
    z = motion_energy(omega, resolved.weights)
    segmenter = GesturePhaseSegmenter(
        threshold=args.threshold,
        min_length_s=args.min_length,
        min_integral=args.min_integral,
        max_length_s=args.max_length,
        smoothing_s=args.smoothing,
    )
    segments = segmenter.segment(z, motion.frame_time)
    unbounded = GesturePhaseSegmenter(args.threshold, args.min_length, args.min_integral, 1e9, args.smoothing)
    forced_splits = len(segments) - len(unbounded.segment(z, motion.frame_time))
    level = segmenter.threshold * segmenter.reference_for(z)

    hands = hand_positions(motion, resolved, pose)
    speed = np.zeros((motion.n_frames, 2))
    speed[1:, 0] = np.linalg.norm(np.diff(hands[:, :3], axis=0), axis=1) / motion.frame_time
    speed[1:, 1] = np.linalg.norm(np.diff(hands[:, 3:], axis=0), axis=1) / motion.frame_time

    durations = np.array([s.duration_s for s in segments])
    in_range = np.mean((durations >= 0.3 - 1e-3) & (durations <= 1.5 + 1e-3))
    print(f"{args.bvh.name}: skeleton {skeleton.name}, {motion.n_frames} frames, {motion.duration_s:.1f} s")
    print(f"  z median {np.median(z):.4g} (rad/s)^2, threshold {level:.4g}")
    print(f"  {len(segments)} segments; length s: min {durations.min():.2f}, q25 {np.quantile(durations, 0.25):.2f}, "
          f"median {np.median(durations):.2f}, mean {durations.mean():.2f}, q75 {np.quantile(durations, 0.75):.2f}, "
          f"max {durations.max():.2f}; {100 * in_range:.0f}% within 0.3-1.5 s; "
          f"{forced_splits} boundaries from max-length splits, the others are threshold crossings")

    for reading in ("printed", "magnitude"):
        values = np.stack([p.as_array() for p in segment_parameters(hands, segments, reading)])
        q25, q50, q75 = np.quantile(values, [0.25, 0.5, 0.75], axis=0)
        cells = ", ".join(
            f"{name} {a:.2f}/{b:.2f}/{c:.2f}" for name, a, b, c in zip("TVDAC", q25, q50, q75, strict=True)
        )
        print(f"  parameters ({reading}), quartiles q25/median/q75: {cells}")

    t = np.arange(motion.n_frames) * motion.frame_time
    start = args.start
    stop = t[-1] if args.duration <= 0 else min(t[-1], start + args.duration)
    window = (t >= start) & (t <= stop)
    fig, (ax_z, ax_v) = plt.subplots(2, 1, figsize=(max(8.0, (stop - start) * 0.6), 6), sharex=True)
    floor = max(float(np.quantile(z, 0.01)), 1e-6)
    ax_z.semilogy(t[window], np.maximum(z[window], floor), color="0.6", lw=0.8, label="z (raw)")
    ax_z.semilogy(t[window], np.maximum(segmenter.smooth(z, motion.frame_time)[window], floor), color="C0",
                  lw=1.5, label=f"z smoothed ({args.smoothing:.2f} s)")
    ax_z.axhline(level, color="C3", ls="--", lw=1, label=f"threshold {level:.3g}")
    ax_v.plot(t[window], speed[window, 0], color="C2", lw=1.2, label="left hand")
    ax_v.plot(t[window], speed[window, 1], color="C1", lw=1.2, label="right hand")
    for seg in segments:
        if start <= seg.start_s <= stop:
            for ax in (ax_z, ax_v):
                ax.axvline(seg.start_s, color="k", lw=0.7, alpha=0.6)
    ax_z.set_ylabel("z = Σ u_j |ω_j|² [(rad/s)²]")
    ax_z.set_title(f"{args.bvh.name}: {len(segments)} gesture-phase segments, median length "
                   f"{np.median(durations):.2f} s (black lines = boundaries)")
    ax_z.legend(loc="upper right", fontsize=8)
    ax_v.set_ylabel("hand speed [m/s]")
    ax_v.set_xlabel("time [s]")
    ax_v.legend(loc="upper right", fontsize=8)
    ax_v.set_xlim(start, stop)
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    print(f"  wrote {args.output}")


def sweep(paths: list[Path], skeleton_name: str | None) -> None:
    series = []
    for path in paths:
        motion = read_bvh(path)
        skeleton = load_skeleton_map(skeleton_name) if skeleton_name else detect_skeleton_map(motion)
        series.append((path.name, motion_energy_of(motion, skeleton), motion.frame_time))
    header = "thr  minlen minint maxlen smooth | " + " | ".join(f"{n[:18]:>18s} n  in%  med" for n, _, _ in series)
    print(header)
    for threshold, min_length, min_integral, max_length, smoothing in itertools.product(
        (0.5, 1.0, 2.0), (0.2, 0.3, 0.4), (0.5, 1.0, 2.0), (1.5, 2.0), (0.05, 0.1)
    ):
        segmenter = GesturePhaseSegmenter(threshold, min_length, min_integral, max_length, smoothing)
        cells = []
        for _, z, frame_time in series:
            d = np.array([s.duration_s for s in segmenter.segment(z, frame_time)])
            share = np.mean((d >= 0.3 - 1e-3) & (d <= 1.5 + 1e-3))
            cells.append(f"{len(d):20d} {100 * share:4.0f} {np.median(d):4.2f}")
        print(f"{threshold:3.1f} {min_length:6.1f} {min_integral:6.1f} {max_length:6.1f} {smoothing:6.2f} | "
              + " | ".join(cells))


if __name__ == "__main__":
    main()
