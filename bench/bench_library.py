"""Benchmark of the motion libraries: how long the default library takes to build (uncached), what it holds
(segments, kinds, collision counts), the same for a library built from the shared GENEA samples
retargeted onto the character, and each library's parameter quantiles beside the default model's
predicted ones with the planner's start-up scale check. Prints measured numbers.

Run:  python bench/bench_library.py [--minutes 4] [--model .cache/models/default.npz] [--mocap DIR]
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter
from pathlib import Path

from motion_planner.corpus_library import build_corpus_library, summary_lines
from motion_planner.default_library import build_synthetic_library
from motion_planner.scale_matching import check_scale, describe, read_model_distribution
from motion_planner.segment_library import SegmentLibrary


def report(name: str, library: SegmentLibrary, seconds: float, model: Path | None) -> None:
    print(f"== {name}: built in {seconds:.1f} s (load average {os.getloadavg()[0]:.1f})")
    print("\n".join(summary_lines(library)))
    if library.segment_kinds is not None:
        print("kinds: " + ", ".join(f"{k} {n}" for k, n in Counter(library.segment_kinds).most_common()))
    if model is not None and model.is_file():
        check = check_scale(library, model)
        print("\n".join(check.warnings + check.info) or "model and library overlap on every parameter")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=4.0, help="default library length (default 4)")
    root = Path(os.environ.get("GESTURE_ROOT", "."))
    parser.add_argument("--model", type=Path, default=root / ".cache" / "models" / "default.npz")
    parser.add_argument("--mocap", type=Path, default=root.parent / "shared" / "data" / "mocap")
    args = parser.parse_args()
    if args.model.is_file():
        distribution = read_model_distribution(args.model)
        print(f"== model {args.model}, online predictions on its training split:")
        print(describe(distribution) if distribution is not None else "(stores no distribution)")
    started = time.perf_counter()
    library = build_synthetic_library(minutes=args.minutes)
    report(f"default library ({args.minutes:g} min, seed 0)", library, time.perf_counter() - started, args.model)
    files = sorted(args.mocap.glob("genea2023_sample*.bvh"))
    if not files:
        print(f"== no GENEA samples in {args.mocap}: corpus library skipped")
        return
    started = time.perf_counter()
    genea = build_corpus_library(files)
    report(f"GENEA samples retargeted ({len(files)} files)", genea, time.perf_counter() - started, args.model)


if __name__ == "__main__":
    main()
