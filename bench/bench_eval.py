"""How much of the chapter-6 scores the SYNTHETIC corpus can support: discourse-state oracles and fit times.

Run:  .venv/bin/python bench/bench_eval.py [CORPUS_DIR] [--fits] [--online]

``CORPUS_DIR`` is a generated synthetic corpus (``gesture-corpus synth OUT --build``; default
``output/eval/synthetic_seed0``): it needs ``corpus_cache/`` and the generator's ground truth ``truth/*.json``.
For both readings of section 3.3 it prints CrossCorr (no DTW, test split, T V D A C) of two oracle predictors
that are told what no model sees, fitted on the training split:

* **state oracle**: y_t = training mean of y over the steps with the same hidden discourse state of the
  speech phrase sounding at step t (calm / emphatic / resting, or silence between phrases);
* **speech/silence oracle**: the same with only two labels, a phrase sounds or not.

A model that maps prosody to a discourse state cannot be expected to beat the state oracle by much (it can
only add the timing of the beats to stressed syllables), so the oracle says whether a floor such as issue 5's
CrossCorr >= 0.3 is within reach of this generator at all. With ``--fits`` it also times one fit of each of
the eight models at the report's sizes (c_x = 3) on the training split, one process.

With ``--normalisation`` it compares the default model's x as per-speaker z-scores over all of a named
speaker's recordings and as each recording's running z-scores (validation split, then test split).

With ``--online`` it measures the two readings of the default model's online predictions (continuous remapped
HMM, 48 states, c_x = 3, online alpha_t): the selected state's output mean (the report's choice) and the
alpha-weighted expectation over states (``output="posterior_mean"``). First on a validation split (every
fourth training sequence in name order held out, the model fitted on the rest), which chooses between them;
then fitted on the whole training split and scored on the test split, beside the shuffled-pair control of the
same corpus (:func:`gesture_model.evaluation.shuffled_pairs`) and as a fraction of the state oracle. The corpus
is SYNTHETIC: these numbers describe the generator, not people.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from gesture_model.corpus import CorpusSequence, load_corpus
from gesture_model.eval_cli import corpus_dataset
from gesture_model.evaluation import FLOOR_PARAMETERS, MODEL_SPECS, Dataset, make_model, shuffled_pairs
from gesture_model.inference import OUTPUTS
from gesture_model.metrics import cross_correlation
from gesture_motion.motion_parameters import Reading

SILENCE = "silence"


def discourse_labels(sequence: CorpusSequence, truth_dir: Path, two_labels: bool = False) -> np.ndarray:
    """Per step, the discourse state of the speech phrase sounding at the step's centre (or "silence")."""
    truth = json.loads((truth_dir / f"{sequence.name}.json").read_text(encoding="utf-8"))
    step = 1.0 / 3.0 if sequence.times_s.size < 2 else float(np.median(np.diff(sequence.times_s)))
    centres = sequence.times_s + step / 2
    labels = np.full(centres.shape, SILENCE, dtype=object)
    for phrase in truth["speech_phrases"]:
        inside = (centres >= phrase["start_s"]) & (centres < phrase["end_s"])
        labels[inside] = "speech" if two_labels else phrase["state"]
    return labels


def oracle_cross_corr(root: Path, reading: Reading, two_labels: bool) -> np.ndarray:
    corpus = load_corpus(root / "corpus_cache", reading)
    truth = root / "truth"
    train_y = np.concatenate([s.y for s in corpus.train])
    train_labels = np.concatenate([discourse_labels(s, truth, two_labels) for s in corpus.train])
    overall = train_y.mean(axis=0)
    means = {label: train_y[train_labels == label].mean(axis=0) for label in set(train_labels)}
    test_y = np.concatenate([s.y for s in corpus.test])
    predicted = np.concatenate([[means.get(label, overall) for label in discourse_labels(s, truth, two_labels)]
                                for s in corpus.test])
    return np.asarray(cross_correlation(test_y, predicted))


def _alpha_cross_corr(train: Dataset | tuple[list[np.ndarray], list[np.ndarray]], test_x: list[np.ndarray],
                      test_y: list[np.ndarray], seed: int) -> dict[str, np.ndarray]:
    xs, ys = (list(train.train_x), list(train.train_y)) if isinstance(train, Dataset) else train
    model = make_model("remapped", 3, seed=seed).fit(xs, ys)
    truth = np.concatenate(test_y)
    return {output: np.asarray(cross_correlation(truth, np.concatenate(
        [model.predict(x, mode="alpha", output=output) for x in test_x]))) for output in OUTPUTS}


def online_outputs(root: Path, seed: int = 0) -> None:
    corpus = load_corpus(root / "corpus_cache")
    columns = ["TVDAC".index(p) for p in FLOOR_PARAMETERS]
    held = corpus.train[::4]
    rest = [s for s in corpus.train if s not in held]
    start = time.perf_counter()
    validation = _alpha_cross_corr(([s.x for s in rest], [s.y for s in rest]), [s.x for s in held],
                                   [s.y for s in held], seed)
    means = {output: float(np.mean(values[columns])) for output, values in validation.items()}
    chosen = max(means, key=lambda output: means[output])
    print(f"validation split ({len(rest)} sequences fitted, {len(held)} held out), remapped HMM alpha_t, "
          f"CrossCorr T V D A C (mean over V D A C):")
    for output, values in validation.items():
        print(f"  {output:15s} " + " ".join(f"{v:+.3f}" for v in values) + f"  ({means[output]:+.3f})")
    print(f"  chosen: {chosen}")
    dataset = corpus_dataset(corpus, str(root))
    test = _alpha_cross_corr(dataset, list(dataset.test_x), list(dataset.test_y), seed)
    control_data = shuffled_pairs(dataset, seed)
    control = _alpha_cross_corr(control_data, list(control_data.test_x), list(control_data.test_y), seed)
    oracle = oracle_cross_corr(root, "magnitude", two_labels=False)
    print("test split, fitted on the whole training split, CrossCorr T V D A C; fraction of the state oracle on "
          "V D A C:")
    print(f"  {'state oracle':28s} " + " ".join(f"{v:+.3f}" for v in oracle))
    for output, values in test.items():
        fractions = " ".join(f"{values[k] / oracle[k]:.0%}" for k in columns)
        print(f"  {output:28s} " + " ".join(f"{v:+.3f}" for v in values) + f"  ({fractions})")
    for output, values in control.items():
        print(f"  {'shuffled control, ' + output:28s} " + " ".join(f"{v:+.3f}" for v in values))
    print(f"  ({time.perf_counter() - start:.0f} s for three fits)")


def normalisations(root: Path, seed: int = 0) -> None:
    """Per-speaker z-scores over all the speaker's recordings against each recording's running z-scores, as
    the x of the default model (alpha_t, expectation over states): validation split, then the test split."""
    corpus = load_corpus(root / "corpus_cache")
    if not any(s.speaker for s in corpus.sequences):
        print("no speakers named: nothing to compare")
        return
    columns = ["TVDAC".index(p) for p in FLOOR_PARAMETERS]
    held = corpus.train[::4]
    rest = [s for s in corpus.train if s not in held]
    oracle = oracle_cross_corr(root, "magnitude", two_labels=False)
    print("x normalisation, remapped HMM alpha_t read as the expectation over states, CrossCorr T V D A C:")
    for name in ("speaker_normalized", "recording_normalized"):
        def x(sequence: CorpusSequence, name: str = name) -> np.ndarray:
            return sequence.x_speaker_normalized if name == "speaker_normalized" else sequence.x_recording_normalized

        val = _alpha_cross_corr(([x(s) for s in rest], [s.y for s in rest]), [x(s) for s in held],
                                [s.y for s in held], seed)["posterior_mean"]
        test = _alpha_cross_corr(([x(s) for s in corpus.train], [s.y for s in corpus.train]),
                                 [x(s) for s in corpus.test], [s.y for s in corpus.test], seed)["posterior_mean"]
        print(f"  {name:21s} validation " + " ".join(f"{v:+.3f}" for v in val)
              + f" ({float(np.mean(val[columns])):+.3f}); test " + " ".join(f"{v:+.3f}" for v in test)
              + " (" + " ".join(f"{test[k] / oracle[k]:.0%}" for k in columns) + " of the oracle)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("corpus", type=Path, nargs="?", default=Path("output/eval/synthetic_seed0"))
    parser.add_argument("--fits", action="store_true", help="also time one fit per model at the report's sizes")
    parser.add_argument("--online", action="store_true",
                        help="the default model's two online readings: validation choice, test split, control")
    parser.add_argument("--normalisation", action="store_true",
                        help="per-speaker against per-recording z-scores as the default model's x")
    args = parser.parse_args()
    root: Path = args.corpus
    if not (root / "truth").is_dir() or not (root / "corpus_cache").is_dir():
        parser.error(f"{root}: expected a generated synthetic corpus with truth/ and corpus_cache/")
    print(f"SYNTHETIC corpus {root}: oracle CrossCorr on the test split (no DTW), columns T V D A C")
    for reading in ("printed", "magnitude"):
        for two_labels, name in ((False, "state oracle"), (True, "speech/silence oracle")):
            values = oracle_cross_corr(root, reading, two_labels)
            print(f"  {reading:9s} {name:22s} " + " ".join(f"{v:+.3f}" for v in values))
    if args.online:
        online_outputs(root)
    if args.normalisation:
        normalisations(root)
    if args.fits:
        corpus = load_corpus(root / "corpus_cache")
        xs, ys = corpus.xy("train")
        print(f"fit time, one process, c_x = 3, report sizes, {sum(x.shape[0] for x in xs)} training steps:")
        total = 0.0
        for spec in MODEL_SPECS:
            start = time.perf_counter()
            make_model(spec.key, 3).fit(xs, ys)
            elapsed = time.perf_counter() - start
            total += elapsed
            print(f"  {spec.label:30s} {elapsed:6.1f} s")
        print(f"  {'all eight':30s} {total:6.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
