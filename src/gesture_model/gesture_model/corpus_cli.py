"""``gesture-corpus``: build a corpus cache from WAV+BVH pairs, generate the synthetic corpus, or summarise a cache.

Usage::

    gesture-corpus build DIR [-o CACHE] [--skeleton NAME|PATH] [--steps-per-second 3] [--test-fraction F]
                             [--duration-tolerance S] [--jobs N] [--quiet]
    gesture-corpus synth OUT_DIR [--seed 0] [--train-minutes 12] [--test-minutes 7] [--coupling 0.8]
                                 [--shuffle-pairs] [--file-seconds 60] [--jobs 2] [--build]
    gesture-corpus info CACHE
    gesture-corpus inspect DIR [--skeleton NAME|PATH]

Exit status: 0 on success, 2 when the input is bad (every problem is printed, naming its file).
See :mod:`gesture_model.corpus` and :mod:`gesture_model.synthetic`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from gesture_model.corpus import (
    DEFAULT_TEST_FRACTION,
    SPLITS,
    BuildSettings,
    CorpusBuildError,
    CorpusError,
    build_corpus,
    discover_pairs,
    load_corpus,
)
from gesture_model.corpus_layouts import consistency_warnings, inspect_pairs
from gesture_model.synthetic.speech import SpeechSynthesisError
from gesture_model.time_grid import DEFAULT_STEPS_PER_SECOND
from gesture_motion.skeleton import SkeletonMapError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gesture-corpus", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    build = commands.add_parser("build", help="ingest a directory of WAV+BVH pairs into a cache")
    build.add_argument("directory", type=Path)
    build.add_argument("-o", "--output", type=Path, default=None, help="cache directory (default DIR/corpus_cache)")
    build.add_argument("--skeleton", default=None, help="skeleton map name or YAML path for every pair "
                                                        "(default: manifest, else detected per file)")
    build.add_argument("--steps-per-second", type=float, default=DEFAULT_STEPS_PER_SECOND)
    build.add_argument("--test-fraction", type=float, default=DEFAULT_TEST_FRACTION,
                       help="share of sequences without a manifest split that go to test (default 7/19)")
    build.add_argument("--duration-tolerance", type=float, default=0.5, help="seconds (default 0.5)")
    build.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    build.add_argument("--quiet", action="store_true", help="no progress bar or per-pair lines (warnings stay)")

    synth = commands.add_parser("synth", help="generate the SYNTHETIC co-speech corpus (espeak-ng + character BVH)")
    synth.add_argument("output", type=Path)
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--train-minutes", type=float, default=12.0)
    synth.add_argument("--test-minutes", type=float, default=7.0)
    synth.add_argument("--coupling", type=float, default=0.8, help="0: motion independent of the discourse state "
                                                                   "of the speech; 1: fully driven by it")
    synth.add_argument("--shuffle-pairs", action="store_true",
                       help="control: pair each WAV with the motion generated for another file's speech")
    synth.add_argument("--file-seconds", type=float, default=60.0, help="length of each WAV+BVH pair")
    synth.add_argument("--jobs", type=int, default=2)
    synth.add_argument("--build", action="store_true", help="also build the cache (OUT_DIR/corpus_cache)")

    info = commands.add_parser("info", help="summarise a cache")
    info.add_argument("cache", type=Path)

    inspect = commands.add_parser("inspect", help="what a corpus directory holds (layout, splits, speakers, pairs, "
                                                  "durations, skeletons, sample rates), without building it")
    inspect.add_argument("directory", type=Path)
    inspect.add_argument("--skeleton", default=None, help="skeleton map name or YAML path to check every pair against")
    return parser


def _inspect(args: argparse.Namespace) -> int:
    source = discover_pairs(args.directory)
    facts = inspect_pairs(source, args.skeleton)
    print(f"{args.directory}: layout {source.layout}, {len(facts)} pairs")
    for split in SPLITS:
        members = [f for f in facts if f.pair.split == split]
        if members:
            print(f"split {split}: {len(members)} pairs, {sum(f.motion_s for f in members) / 60:.2f} min of motion")
    unassigned = [f for f in facts if f.pair.split is None]
    if unassigned:
        print(f"no split from the layout: {len(unassigned)} pairs, {sum(f.motion_s for f in unassigned) / 60:.2f} min "
              f"(the build assigns test by name hash, --test-fraction)")
    speakers = Counter(f.pair.speaker for f in facts if f.pair.speaker)
    print("speakers: " + (", ".join(f"{name} ({n} pairs)" for name, n in sorted(speakers.items())) if speakers else
                          "none named (prosody is normalised per recording)")
          + (f"; {sum(1 for f in facts if not f.pair.speaker)} pairs without a speaker" if speakers and
             any(not f.pair.speaker for f in facts) else ""))
    roles = Counter(f.pair.role for f in facts if f.pair.role)
    if roles:
        print("roles: " + ", ".join(f"{role} ({n} pairs)" for role, n in sorted(roles.items())))
    print("skeletons: " + ", ".join(f"{name} ({n} pairs)" for name, n in Counter(f.skeleton for f in facts).items()))
    print("sample rates: " + ", ".join(f"{rate} Hz ({n} pairs)" for rate, n in
                                       sorted(Counter(f.sample_rate for f in facts).items())))
    print("pairs:")
    for f in facts:
        print(f"  {f.pair.name}: split {f.pair.split or '-'}, speaker {f.pair.speaker or '-'}"
              + (f", role {f.pair.role}" if f.pair.role else "")
              + f"; audio {f.audio_s:.2f} s, {f.sample_rate} Hz, {f.channels} ch; motion {f.motion_s:.2f} s at "
              f"{f.fps:.4g} fps; skeleton {f.skeleton}")
    warnings = [*source.skipped, *consistency_warnings([(f.pair.name, f.skeleton, f.sample_rate, f.channels)
                                                        for f in facts])]
    for warning in warnings:
        print(f"warning: {warning}")
    return 0


def _build(args: argparse.Namespace) -> int:
    settings = BuildSettings(steps_per_second=args.steps_per_second, test_fraction=args.test_fraction,
                             duration_tolerance_s=args.duration_tolerance, skeleton=args.skeleton)
    start = time.perf_counter()
    def progress(message: str) -> None:
        if not args.quiet or message.startswith("warning:"):
            print(message, flush=True)

    report = build_corpus(args.directory, args.output, settings, jobs=args.jobs, progress=progress,
                          show_bar=not args.quiet)
    print(f"{report.manifest_path}: layout {report.layout}, {len(report.built)} built, {len(report.reused)} reused"
          + (f", {len(report.removed)} stale removed" if report.removed else "")
          + f" in {time.perf_counter() - start:.1f} s")
    return _info(report.cache_dir)


def _synth(args: argparse.Namespace) -> int:
    from gesture_model.synthetic.generator import SynthesisConfig, generate_corpus

    config = SynthesisConfig(seed=args.seed, train_minutes=args.train_minutes, test_minutes=args.test_minutes,
                             coupling=args.coupling, shuffle_pairs=args.shuffle_pairs,
                             file_seconds=args.file_seconds)
    start = time.perf_counter()
    result = generate_corpus(args.output, config, jobs=args.jobs, progress=print)
    print(f"{result.directory}: SYNTHETIC corpus, {len(result.files)} pairs, "
          f"{result.total_seconds / 60:.1f} min of speech+motion in {time.perf_counter() - start:.1f} s")
    if args.build:
        report = build_corpus(args.output, None, BuildSettings(), jobs=args.jobs, progress=print)
        return _info(report.cache_dir)
    return 0


def _info(cache: Path) -> int:
    corpus = load_corpus(cache)
    kind = "SYNTHETIC" if corpus.synthetic else "recorded"
    rate = corpus.steps_per_second
    for split, sequences in (("train", corpus.train), ("val", corpus.val), ("test", corpus.test)):
        if split == "val" and not sequences:
            continue
        steps = sum(s.n_steps for s in sequences)
        print(f"{split}: {len(sequences)} sequences, {steps} steps ({steps / rate / 60:.2f} min at {rate:g} steps/s)")
    print(f"{kind} corpus, cache {cache}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "build":
            return _build(args)
        if args.command == "synth":
            return _synth(args)
        if args.command == "inspect":
            return _inspect(args)
        return _info(args.cache)
    except CorpusBuildError as error:
        print(f"gesture-corpus: {len(error.problems)} problem(s):", file=sys.stderr)
        for problem in error.problems:
            print(f"  {problem}", file=sys.stderr)
        return 2
    except (CorpusError, SkeletonMapError, ValueError, FileNotFoundError, SpeechSynthesisError) as error:
        print(f"gesture-corpus: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
