"""Time to generate the SYNTHETIC co-speech corpus at the report's sizes, and its prosody-motion coupling.

Run:  .venv/bin/python bench/bench_synthetic_corpus.py [--seed 0] [--jobs 2] [--out output/bench_synthetic]
                                                        [--sweep]

Measures (issue 4: 12 training + 7 test minutes in <= 3 minutes on this 2-core machine):

* wall time of ``generate_corpus`` (espeak-ng + per-phrase prosody analysis + BVH) for 12 + 7 minutes;
* wall time of ``build_corpus`` on the result (the ``gesture-corpus build`` ingestion), and of a second,
  cached build;
* the Pearson correlation, over all grid steps (3 per second) of both splits, of the per-step intensity I
  (x_t column 3) with each motion parameter (y_t = T, V, D, A, C), for both readings of section 3.3.

With ``--sweep`` the corpus is generated and ingested again for coupling 0, 0.5, 1 and for shuffled pairs
(coupling 1), so the correlation's dependence on the coupling can be read off. Exits 1 if generation takes
longer than 180 s. The corpus is SYNTHETIC: the correlations describe this generator, not people.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from gesture_model.corpus import Features, build_corpus, load_corpus
from gesture_model.synthetic.generator import SynthesisConfig, generate_corpus
from gesture_motion.motion_parameters import Reading

BUDGET_S = 180.0
#: (label, y reading, x features) of the correlations printed
CASES: tuple[tuple[str, Reading, Features], ...] = (
    ("printed", "printed", "raw"), ("magnitude", "magnitude", "raw"),
    ("magnitude, z(I)", "magnitude", "speaker_normalized"),
)


def correlations(cache: Path) -> dict[str, list[float]]:
    """r(I, y_k) over all steps, per reading (raw I in dB) and for per-speaker z-scored I (magnitude)."""
    out = {}
    for label, reading, features in CASES:
        corpus = load_corpus(cache, reading=reading, features=features)
        x = np.concatenate([s.x for s in corpus.sequences])
        y = np.concatenate([s.y for s in corpus.sequences])
        out[label] = [float(np.corrcoef(x[:, 2], y[:, k])[0, 1]) for k in range(5)]
    return out


def run(out: Path, config: SynthesisConfig, jobs: int, label: str) -> float:
    if out.exists():
        shutil.rmtree(out)
    start = time.perf_counter()
    result = generate_corpus(out, config, jobs=jobs)
    generate_s = time.perf_counter() - start
    start = time.perf_counter()
    build_corpus(out, out / "corpus_cache", jobs=jobs)
    build_s = time.perf_counter() - start
    start = time.perf_counter()
    again = build_corpus(out, out / "corpus_cache", jobs=jobs)
    cached_s = time.perf_counter() - start
    r = correlations(out / "corpus_cache")
    print(f"[{label}] coupling {config.coupling:g}, shuffled {config.shuffle_pairs}: "
          f"{len(result.files)} files, {result.total_seconds / 60:.2f} min; generate {generate_s:.1f} s, "
          f"build {build_s:.1f} s, cached rebuild {cached_s:.2f} s ({len(again.reused)} reused)")
    for reading, values in r.items():
        print(f"    r(I, T V D A C) {reading:15s}: " + " ".join(f"{v:+.3f}" for v in values))
    return generate_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--coupling", type=float, default=0.8)
    parser.add_argument("--out", type=Path, default=Path("output/bench_synthetic"))
    parser.add_argument("--sweep", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"jobs {args.jobs}")
    base = SynthesisConfig(seed=args.seed, train_minutes=12.0, test_minutes=7.0, coupling=args.coupling)
    generate_s = run(args.out / "default", base, args.jobs, "default")
    if args.sweep:
        for label, changes in (("coupling 0", {"coupling": 0.0}), ("coupling 0.5", {"coupling": 0.5}),
                               ("coupling 1", {"coupling": 1.0}),
                               ("shuffled", {"coupling": 1.0, "shuffle_pairs": True})):
            run(args.out / label.replace(" ", "_"), SynthesisConfig(**{**base.__dict__, **changes}), args.jobs, label)
    ok = generate_s <= BUDGET_S
    print(f"generation of 12 + 7 minutes: {generate_s:.1f} s (budget {BUDGET_S:.0f} s): {'OK' if ok else 'TOO SLOW'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
