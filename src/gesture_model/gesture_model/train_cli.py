"""``gesture-train``: train one gesture model on a corpus and write it as a model file (Levine 2009, ch. 5).

Usage::

    gesture-train CORPUS -o model.npz [--model remapped] [--states 48] [--context 3] [--seed 0]
                         [--reading printed|magnitude] [--features raw|speaker_normalized] [--quiet]
                         [--online-output posterior_mean|state_mean]

``CORPUS`` is a corpus cache (a directory with ``corpus.json``, from ``gesture-corpus build``) or a corpus
directory of WAV+BVH pairs, which is built into ``CORPUS/corpus_cache`` first (unchanged pairs are
reused; see :mod:`gesture_model.corpus`). The model is fitted on the training split and saved with
:func:`gesture_model.model_io.save_model`: npz arrays plus JSON metadata holding the feature
normalisation, the hyper-parameters, the corpus hash (:func:`corpus_hash`) and these ``settings``::

    steps_per_second   the grid the model was trained on (the node refuses another)
    prosody_features   which x: "raw" (Hz, Hz/s, dB) or "speaker_normalized" (per-speaker z-scores, the
                       prosody node's normalized_* fields); the model standardises it itself
    silence_floor   median silence floor of the training recordings in those units (the online grid
                       fills silence with it; read from the fully silent steps, where x's I is the floor)
    reading            which reading of the section-3.3 parameters y is
    online_output      how online predictions and horizons are read: "posterior_mean" (the expectation
                       over states under alpha_t, the default, chosen on a validation split:
                       docs/evaluation.md) or "state_mean" (the selected state's mean, the report's)
    model              the --model choice; corpus_synthetic, n_train_steps, fit_seconds
    parameter_quantiles  the distribution of y on the training split: {"training": quantiles of the
                       targets, "predicted": of the online predictions (the horizons the planner will get)},
                       each {"levels": [...], parameter: [...]} (gesture_motion.parameter_distribution), so
                       the planner can check the model against its library's scale (motion_planner.scale_matching)

``--library OUT.npz`` also builds the planner's motion library from the corpus's training BVH files,
retargeted onto the character (``python -m motion_planner.corpus_library``, which needs the motion_planner
package), so model and library come from the same motion.

At the end it prints CrossCorr and Err per parameter (section 6.1) on the train and test splits, offline
(Viterbi) and online (argmax alpha_t, section 5.5; HMMs only — the CRFs have no online mode), Err in the
millimetre-based log units ``gesture-eval`` uses. A training split with fewer steps than the model has states
is an error, one with fewer than 10 steps per state a warning; both name the files and their step counts.

Model choices (report sizes: 48 states for continuous HMMs, 32 states and 32/64 clusters for discrete ones;
``--states`` overrides the number of hidden states of the HMMs and is ignored by the CRFs):

=====================  ==========================================  =======
--model                class                                        section
=====================  ==========================================  =======
remapped               RemappedGaussianHMM                          5.2
joint                  JointGaussianHMM                             5.2
discrete-remapped      DiscreteRemappedHMM                          5.2
discrete-joint         DiscreteJointHMM                             5.2
crf-discrete           DiscreteCRF                                  5.3
crf-continuous         ContinuousCRF                                5.3
entropic-remapped      RemappedGaussianHMM(entropic_prior=True)     5.4
entropic-joint         JointGaussianHMM(entropic_prior=True)        5.4
=====================  ==========================================  =======

Exit status: 0 on success, 2 when the corpus, the options or the output path are bad (message on stderr).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from gesture_model import evaluation
from gesture_model.corpus import (
    CACHE_MANIFEST_NAME,
    DEFAULT_FEATURES,
    DEFAULT_READING,
    MIN_STEPS_PER_STATE,
    Corpus,
    CorpusError,
    Features,
    build_corpus,
    load_corpus,
)
from gesture_model.evaluation import MODEL_SPECS, REPORT_SIZES
from gesture_model.inference import DEFAULT_ONLINE_OUTPUT, OUTPUTS
from gesture_model.metrics import SeriesScores
from gesture_model.model_io import save_model
from gesture_model.models import OUTPUT_FEATURES, GestureModel, LatentStateModel
from gesture_model.models.hmm_backends import em_progress
from gesture_model.progress import progress_bar
from gesture_motion.motion_parameters import Reading
from gesture_motion.parameter_distribution import parameter_quantiles
from gesture_motion.skeleton import SkeletonMapError

#: the ``--model`` choices: gesture_model.evaluation's model keys (the report's eight variants)
MODEL_CHOICES: tuple[str, ...] = tuple(spec.key for spec in MODEL_SPECS)
#: the x a model can be trained on (gesture_model.corpus.FEATURES; see gesture_model.online_grid)
PROSODY_FEATURES: tuple[str, ...] = ("raw", "speaker_normalized")


def make_model(choice: str, states: int | None = None, context: int = 3, seed: int = 0) -> GestureModel:
    """An unfitted model for a ``--model`` choice; ``states`` None keeps the report's size (the CRFs have none)."""
    sizes = REPORT_SIZES if states is None else replace(REPORT_SIZES, continuous_states=states,
                                                          discrete_states=states)
    return evaluation.make_model(choice, context, sizes, seed)


def resolve_corpus(path: Path, reading: Reading = DEFAULT_READING, features: Features = DEFAULT_FEATURES,
                   jobs: int = 2, quiet: bool = False, prog: str = "gesture-train") -> Corpus:
    """Load a cache, or build the cache of a corpus directory first (``PATH/corpus_cache``, ``jobs`` processes);
    the build's lines start with ``prog``."""
    if not path.exists():
        raise CorpusError(f"{path}: no such corpus cache or directory")
    if (path / CACHE_MANIFEST_NAME).is_file():
        return load_corpus(path, reading, features)
    if not path.is_dir():
        raise CorpusError(f"{path}: expected a corpus cache (with {CACHE_MANIFEST_NAME}) or a corpus directory")
    def say(message: str) -> None:
        if not quiet or message.startswith("warning:"):
            print(f"{prog}: {message}", flush=True)

    report = build_corpus(path, jobs=jobs, progress=say, show_bar=not quiet)
    return load_corpus(report.cache_dir, reading, features)


def corpus_hash(corpus: Corpus) -> str:
    """sha256 over each sequence's name, split and array-file hash, and the y reading: the training data."""
    content = sorted((str(s.info.get("name", s.name)), s.split, str(s.info.get("npz_sha256", ""))) for s in
                     corpus.sequences)
    return hashlib.sha256(json.dumps({"reading": corpus.reading, "features": corpus.features,
                                      "sequences": content}).encode()).hexdigest()


def silence_floor(corpus: Corpus) -> float:
    """Median silence floor of the training recordings in the units of the corpus's x.

    time_grid fills the silent part of a step at the recording's floor, so a step no syllable touches has
    I = floor exactly; recordings without such a step do not count.
    """
    floors = [float(s.x[s.speech_fraction == 0, 2][0]) for s in corpus.train if np.any(s.speech_fraction == 0)]
    if not floors:
        raise CorpusError(f"{corpus.cache_dir}: no training sequence has a silent step, so the silence floor "
                          "of its features is unknown")
    return float(statistics.median(floors))


def check_training_size(corpus: Corpus, n_states: int | None) -> None:
    """CorpusError when the training split has fewer steps than the model has states, a warning on stderr when
    it has fewer than :data:`gesture_model.corpus.MIN_STEPS_PER_STATE` per state; both name the files."""
    steps = sum(s.n_steps for s in corpus.train)
    files = ", ".join(f"{Path(str(s.info['wav']['path'])).name} ({s.n_steps} steps)" for s in corpus.train[:6])
    files += " ..." if len(corpus.train) > 6 else ""
    minutes = steps / corpus.steps_per_second / 60
    if n_states is not None and steps < n_states:
        raise CorpusError(f"{corpus.cache_dir}: the training split has {steps} steps ({minutes:.2f} min) in "
                          f"{len(corpus.train)} sequence(s) ({files}), fewer than the model's {n_states} states: "
                          f"an HMM needs at least one step per state; pass "
                          f"--states {max(steps // MIN_STEPS_PER_STATE, 1)} or add recordings")
    if n_states is not None and steps < MIN_STEPS_PER_STATE * n_states:
        print(f"gesture-train: warning: the training split has {steps} steps ({minutes:.2f} min; {files}), below "
              f"{MIN_STEPS_PER_STATE} steps per state for {n_states} states ({MIN_STEPS_PER_STATE * n_states} "
              f"steps): expect degenerate states and weak predictions", file=sys.stderr)


def train(corpus: Corpus, choice: str, states: int | None = None, context: int = 3,
          seed: int = 0, quiet: bool = True, online_output: str = DEFAULT_ONLINE_OUTPUT,
          ) -> tuple[GestureModel, dict[str, Any]]:
    """Fit a model on the training split; returns it and the settings to store in its file. Unless ``quiet``,
    a terminal shows a bar per EM iteration with its log-likelihood."""
    if not corpus.train:
        raise CorpusError(f"{corpus.cache_dir}: the corpus has no training sequences")
    model = make_model(choice, states, context, seed)
    X, Y = corpus.xy("train")
    check_training_size(corpus, getattr(model, "n_states", None))
    start = time.perf_counter()
    bar = progress_bar(getattr(model, "n_iter", None), f"gesture-train {choice} EM", quiet, unit="iter")

    def iteration(k: int, log_likelihood: float) -> None:
        bar.update(1)
        bar.set_postfix_str(f"log-likelihood {log_likelihood:.1f}")

    with bar, em_progress(iteration):
        model.fit(X, Y)
    fit_seconds = time.perf_counter() - start
    # the horizons the planner will get: online alpha_t for the HMMs, the CRFs' offline decoding
    latent = isinstance(model, LatentStateModel)
    predicted = np.concatenate([model.predict(x, mode="alpha" if latent else "viterbi",
                                              output=online_output if latent else "state_mean") for x in X])
    settings = {
        "steps_per_second": corpus.steps_per_second,
        "prosody_features": corpus.features,
        "silence_floor": silence_floor(corpus),
        "reading": corpus.reading,
        "model": choice,
        "online_output": online_output,
        "corpus_synthetic": corpus.synthetic,
        "n_train_steps": int(sum(x.shape[0] for x in X)),
        "fit_seconds": round(fit_seconds, 3),
        "parameter_quantiles": {"training": parameter_quantiles(np.concatenate(Y)),
                                "predicted": parameter_quantiles(predicted)},
    }
    return model, settings


def evaluate(model: GestureModel, corpus: Corpus) -> dict[tuple[str, str], SeriesScores]:
    """Section 6.1 scores per (split, mode): Viterbi offline and, for HMMs, online alpha_t read as the selected
    state's mean (``alpha``) and as the expectation over states (``alpha_weighted``); Err in the units of
    ``gesture-eval`` (:func:`gesture_model.evaluation.score`, millimetre-based logs)."""
    readings = [("viterbi", "viterbi", "state_mean")]
    if isinstance(model, LatentStateModel):
        readings += [("alpha", "alpha", "state_mean"), (evaluation.weighted_mode("alpha"), "alpha", "posterior_mean")]
    scores = {}
    for split in ("train", "test"):
        X, Y = corpus.xy(split)
        if not X:
            continue
        for key, mode, output in readings:
            synthesized = [model.predict(x, mode=mode, output=output) for x in X]
            scores[(split, key)] = evaluation.score(Y, synthesized)
    return scores


def format_scores(scores: dict[tuple[str, str], SeriesScores]) -> str:
    """A plain table: one row per split, mode and metric, one column per parameter."""
    header = f"{'split':<6} {'mode':<14} {'metric':<9} " + " ".join(f"{name:>6}" for name in OUTPUT_FEATURES)
    lines = [evaluation.err_units_note(), header]
    for (split, mode), score in scores.items():
        for metric, values in (("CrossCorr", score.cross_corr), ("Err", score.err)):
            lines.append(f"{split:<6} {mode:<14} {metric:<9} " + " ".join(f"{v:6.3f}" for v in np.asarray(values)))
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gesture-train", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("corpus", type=Path, help="corpus cache (with corpus.json) or corpus directory")
    parser.add_argument("-o", "--output", type=Path, required=True, help="model file to write (.npz)")
    parser.add_argument("--model", choices=MODEL_CHOICES, default="remapped")
    parser.add_argument("--states", type=int, default=None,
                        help="hidden states of an HMM (default: 48 continuous, 32 discrete)")
    parser.add_argument("--context", type=int, default=3, help="input context c_x in steps, 1..5 (default 3)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reading", choices=("printed", "magnitude"), default=DEFAULT_READING,
                        help=f"reading of the section-3.3 parameters used as y (default {DEFAULT_READING})")
    parser.add_argument("--features", choices=PROSODY_FEATURES, default=DEFAULT_FEATURES,
                        help=f"prosody x: raw Hz/Hz/s/dB or per-speaker z-scores (default {DEFAULT_FEATURES})")
    parser.add_argument("--online-output", choices=OUTPUTS, default=DEFAULT_ONLINE_OUTPUT,
                        help="how online predictions are read, stored in the model file (default "
                             f"{DEFAULT_ONLINE_OUTPUT}: the expectation over states; state_mean: the report's)")
    parser.add_argument("--library", type=Path, default=None, metavar="OUT.npz",
                        help="also build the motion library from the training split's BVH files, retargeted onto "
                             "the character (motion_planner.corpus_library)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars (they show only on a terminal)")
    return parser


def emit_library(corpus: Corpus, output: Path, reading: str) -> None:
    """Build the planner's library from the training split's BVH files with the motion_planner command
    (``python -m motion_planner.corpus_library``, retargeted onto the character): a command, not an import,
    because motion_planner's own tools depend on this package. CorpusError when it fails or is missing."""
    import subprocess

    files = training_bvh_files(corpus)
    skeletons = {skeleton for _, skeleton in files}
    command = [sys.executable, "-m", "motion_planner.corpus_library", *(str(path) for path, _ in files),
               "-o", str(output), "--reading", reading, "--corpus-hash", corpus_hash(corpus)]
    if len(skeletons) == 1 and None not in skeletons:
        command += ["--skeleton", str(skeletons.pop())]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise CorpusError(f"--library {output}: building the library failed ({' '.join(command[1:3])}): "
                          f"{(result.stderr or result.stdout).strip().splitlines()[-1:] or ['no output']}")
    print(f"gesture-train: library written to {output}\n{result.stdout.strip()}", flush=True)


def training_bvh_files(corpus: Corpus) -> list[tuple[Path, str | None]]:
    """(BVH path, skeleton map name or None) of every training sequence, as the corpus cache recorded them."""
    files = []
    for sequence in corpus.train:
        bvh = sequence.info.get("bvh") or {}
        if not isinstance(bvh, dict) or not bvh.get("path"):
            raise CorpusError(f"{corpus.cache_dir}: sequence {sequence.name!r} records no BVH path")
        path = Path(str(bvh["path"]))
        if not path.is_file():
            raise CorpusError(f"{corpus.cache_dir}: sequence {sequence.name!r}: BVH {path} is gone; rebuild the cache")
        reference = sequence.info.get("skeleton_ref")
        files.append((path, str(reference) if reference else None))
    return files


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.states is not None and args.states < 1:
        print(f"gesture-train: --states must be >= 1, got {args.states}", file=sys.stderr)
        return 2
    try:
        corpus = resolve_corpus(args.corpus, args.reading, args.features, quiet=args.quiet)
        print(f"gesture-train: {len(corpus.train)} training and {len(corpus.test)} test sequences from "
              f"{corpus.cache_dir}{' (SYNTHETIC corpus)' if corpus.synthetic else ''}", flush=True)
        model, settings = train(corpus, args.model, args.states, args.context, args.seed, args.quiet,
                                args.online_output)
        path = save_model(model, args.output, corpus_hash=corpus_hash(corpus), settings=settings)
        if args.library is not None:
            emit_library(corpus, args.library, args.reading)
    except (CorpusError, SkeletonMapError, ValueError, OSError) as error:
        print(f"gesture-train: {error}", file=sys.stderr)
        return 2
    print(f"gesture-train: {type(model).__name__} fitted on {settings['n_train_steps']} steps in "
          f"{settings['fit_seconds']:.1f} s, written to {path} ({path.stat().st_size / 1024:.0f} KiB)")
    print(format_scores(evaluate(model, corpus)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
