"""``gesture-bag-eval BAG --model MODEL.npz [--mode alpha] [--seed 0] [-o results.json]``

Replays a bag's speech (``/speech/syllables`` or ``/audio``) through a gesture model and prints the
metrics of Levine (2009), section 6.1 — CrossCorr and Err per motion parameter (T, V, D, A, C), with and
without DTW — against the bag's ground truth (``/gesture/ground_truth``). The conventions and the
replay are described in :mod:`gesture_bag.evaluation`: decoding runs in-process, deterministically (no
DDS), with the bag's timestamps as the clock.

Determinism: the inference of every HMM-family model is deterministic; ``--seed`` seeds NumPy's global
generator before the replay (so a model that draws would be reproducible too) and is recorded in the
output. The same bag, model, options and seed give byte-identical stdout and JSON.

Exit status: 0 on success, 2 for a bag, model or option that cannot be used (one line naming it).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gesture_bag.bag_io import BagError, BagReader
from gesture_bag.evaluation import GRIDS, GROUND_TRUTH_TOPIC, EvaluationError, evaluate_bag
from gesture_model.inference import MODES
from gesture_model.model_io import ModelFileError, load_model, read_metadata
from gesture_model.models import LatentStateModel


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gesture-bag-eval",
        description="Score a gesture model on a bag of speech + ground-truth motion parameters "
                    "(CrossCorr and Err with and without DTW, Levine 2009 section 6.1).")
    parser.add_argument("bag", type=Path, help="rosbag2 directory (or .mcap/.db3 file)")
    parser.add_argument("--model", type=Path, required=True, help="model file (.npz, gesture-train)")
    parser.add_argument("--mode", default="alpha", choices=MODES,
                        help="inference: online alpha/gamma/alpha_gamma (as the node) or offline viterbi")
    parser.add_argument("--seed", type=int, default=0, help="seeds NumPy's global generator; recorded")
    parser.add_argument("--grid", default="online", choices=GRIDS,
                        help="x_t as the live node builds it (online) or the corpus' offline rule")
    parser.add_argument("--lateness-s", type=float, default=0.8,
                        help="online grid lateness allowance, as the model node's lateness_s")
    parser.add_argument("--silence-floor-db", type=float, default=None,
                        help="override the model file's settings.silence_floor_db")
    parser.add_argument("--ground-truth-topic", default=GROUND_TRUTH_TOPIC)
    parser.add_argument("-o", "--output", type=Path, help="write the full report (scores and series) as JSON")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        metadata = read_metadata(args.model)
        model = load_model(args.model)
        if not isinstance(model, LatentStateModel):
            raise ModelFileError(args.model, f"holds a {metadata.model_class}, which has no hidden states; "
                                 "replay evaluation uses the online inference of section 5.5 (HMM family)")
        # the HMM inference draws nothing; seeding the legacy global generator (what hmmlearn and
        # scikit-learn fall back to) keeps any model that does draw reproducible
        np.random.seed(args.seed)  # noqa: NPY002
        with BagReader(args.bag) as reader:
            result = evaluate_bag(reader, model, metadata.settings, mode=args.mode, grid=args.grid,
                                  lateness_s=args.lateness_s, silence_floor_db=args.silence_floor_db,
                                  ground_truth_topic=args.ground_truth_topic)
    except (BagError, EvaluationError, ModelFileError) as error:
        print(f"gesture-bag-eval: {error}", file=sys.stderr)
        return 2
    print(f"bag {args.bag}: {result.n_syllables} syllables from {result.source} "
          f"({result.n_syllables_dropped} dropped by the online grid), {result.ground_truth.steps.size} "
          f"ground-truth steps at {result.steps_per_second:g}/s")
    print(f"model {args.model} ({metadata.model_class}), mode {args.mode}, grid {args.grid}, seed {args.seed}")
    print(result.table())
    if args.output is not None:
        extra = {"bag": str(args.bag), "model": str(args.model), "model_class": metadata.model_class,
                 "seed": args.seed, "lateness_s": args.lateness_s}
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(result.as_json(extra), encoding="utf-8")
        print(f"report written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
