"""How much the synthetic corpus's controls move between seeds, against how much the pitch search moves them.

Usage:  python bench/synthetic_controls.py [--seeds 0-11] [--full-rate-search]

For each seed, the corpus of test/gesture_model/test_synthetic.py (1 min, two 30 s files) is generated coupled,
independent (coupling 0) and with shuffled pairs, built, and the per-step correlation of intensity I with log
velocity V is printed, as in that test.  --full-rate-search makes prosody_audio's default the candidate search
on the full-rate signal (decimate_pitch_search false) for the generator (which places its beats on the
syllables of `analyze` with the default settings) and for the corpus build alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

from prosody_audio import config as prosody_config


def full_rate_search_by_default() -> None:
    """The generator calls analyze() without settings: change the dataclass's default for this process."""
    names = [f.name for f in dataclasses.fields(prosody_config.ProsodyConfig)]
    defaults = list(prosody_config.ProsodyConfig.__init__.__defaults__ or ())
    defaults[names.index("decimate_pitch_search")] = False
    prosody_config.ProsodyConfig.__init__.__defaults__ = tuple(defaults)
    assert not prosody_config.ProsodyConfig().decimate_pitch_search


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0-11", help="first-last (inclusive) or a comma-separated list")
    parser.add_argument("--full-rate-search", action="store_true")
    args = parser.parse_args()
    if "-" in args.seeds:
        first, last = (int(s) for s in args.seeds.split("-"))
        seeds = list(range(first, last + 1))
    else:
        seeds = [int(s) for s in args.seeds.split(",")]
    if args.full_rate_search:
        full_rate_search_by_default()
    from gesture_model.corpus import build_corpus, load_corpus
    from gesture_model.synthetic.generator import SynthesisConfig, generate_corpus

    search = "full-rate" if args.full_rate_search else "decimated"
    results: dict[str, list[float]] = {"coupled": [], "independent": [], "shuffled": []}
    for seed in seeds:
        base = {**SynthesisConfig().__dict__, "train_minutes": 1.0, "test_minutes": 0.0, "file_seconds": 30.0,
                "seed": seed}
        row = {}
        with tempfile.TemporaryDirectory() as tmp:
            for label, changes in (("coupled", {"coupling": 1.0}), ("independent", {"coupling": 0.0}),
                                   ("shuffled", {"coupling": 1.0, "shuffle_pairs": True})):
                out = Path(tmp) / label
                generate_corpus(out, SynthesisConfig(**{**base, **changes}), jobs=1)
                build_corpus(out, Path(tmp) / f"{label}_cache")
                sequences = load_corpus(Path(tmp) / f"{label}_cache", reading="magnitude", features="raw").sequences
                x = np.concatenate([s.x for s in sequences])
                y = np.concatenate([s.y for s in sequences])
                row[label] = float(np.corrcoef(x[:, 2], y[:, 1])[0, 1])
                results[label].append(row[label])
        print(f"seed {seed:2d} ({search} search): coupled {row['coupled']:.3f}, independent {row['independent']:.3f}, "
              f"shuffled {row['shuffled']:.3f} ({x.shape[0]} steps)", flush=True)
    for label, values in results.items():
        spread = statistics.stdev(values) if len(values) > 1 else 0.0
        print(f"{label}: mean {statistics.mean(values):.3f}, sd {spread:.3f}, "
              f"range {min(values):.3f}..{max(values):.3f} over {len(values)} seeds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
