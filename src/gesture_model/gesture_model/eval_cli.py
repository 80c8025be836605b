"""``gesture-eval``: train every model of chapter 5 on a corpus and write Tables 6.1-6.3 of Levine (2009).

Usage::

    gesture-eval CORPUS [-o output/eval/results] [--shuffled-corpus PATH] [--reading magnitude|printed]
                        [--features speaker_normalized|raw] [--no-compare-readings] [--err-units mm|cm]
                        [--require-floors] [--quick] [--jobs 2] [--seed 0] [--fresh] [--quiet]

``CORPUS`` is a corpus cache (with ``corpus.json``) or a corpus directory of WAV+BVH pairs (its cache is
built first, see :mod:`gesture_model.corpus`). Every model is trained on the training split and
synthesises the test split; the scores are those of section 6.1 (:mod:`gesture_model.evaluation`, with
Err in millimetre-based units by default, see there why). Written to the output directory:

* ``table_6_1.{md,csv}``, ``table_6_2.{md,csv}``, ``table_6_3.{md,csv}`` in the report's layout, and
  ``comparison_6_{1,2,3}.md`` with the report's own numbers beside ours (``ours / report``);
* ``controls.{md,csv}``: the constant-mean predictor and the models on shuffled speech-motion pairs;
* ``readings.{md,csv}``: the printed and the magnitude reading of the section-3.3 parameters compared;
* ``online_outputs.{md,csv}``: each online prediction read as the selected state's mean (the report's) and as
  the expectation over states (the horizon's default), side by side;
* ``floors.json`` (every evaluation floor with its value, threshold and pass/fail, and the overall verdict),
  ``results.json`` (every score, timing and setting), ``summary.md`` (all of it);
* ``plots/*.png``: synthesised against ground-truth series of the best model and of the remapped HMM with
  online alpha_t, and CrossCorr bars of models and controls.

Controls. ``--shuffled-corpus`` names the shuffled-pair corpus (for the synthetic corpus:
``gesture-corpus synth OUT --shuffle-pairs``); without it, the pairs of CORPUS itself are shuffled
(:func:`gesture_model.evaluation.shuffled_pairs`: each sequence's prosody with another sequence's motion).

``--quick``: c_x in {1, 3}, small models (12 continuous states, 8 discrete states, 8/16 clusters), the
shuffled control for the two continuous HMMs only. Numbers from a quick run are not comparable with the
report's.

Fits are isolated and kept: each finished fit is stored in ``OUTPUT/fits/`` (JSON scores and an npz of the
synthesised test sequences, :class:`gesture_model.evaluation.FitStore`) as soon as it is done, and a later run
with the same corpus, options and seed loads it instead of refitting (``--fresh`` refits everything). A fit
that fails is named with its model, modes, c_x, dataset, the stage (training, with the training steps that
stand out, or the test sequence being synthesised) and the cause, in ``failures.md``, ``summary.md``,
``results.json`` and under each table, whose cells for it read ``failed``; the other fits' tables are
written as usual. Progress: a bar per fit with k/N and ETA on a terminal (``--quiet``: none).

Exit status: 0 when the tables were written (whether or not the floors are met; see ``floors.json``), 2 when
the corpus or the options are bad. With ``--require-floors``: 1 when the floors were not met (or could not be
checked), so a script or CI job can use the exit status as the check. 3 when the tables were written but a
fit failed (``failures.md`` names it).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gesture_model.corpus import DEFAULT_FEATURES, DEFAULT_READING, FEATURES, Corpus, CorpusError
from gesture_model.eval_plots import plot_cross_corr_bars, plot_series
from gesture_model.evaluation import (
    CONSTANT_MEAN,
    CONTROL_CONTEXT,
    DEFAULT_ERR_UNITS,
    ERR_UNITS_PER_METRE,
    FLOOR_PARAMETERS,
    MODEL_SPECS,
    NEAR_ZERO_SUM,
    QUICK_SIZES,
    REPORT_SIZES,
    SPECS_BY_KEY,
    Dataset,
    FitResult,
    FitStore,
    FloorCheck,
    best_model,
    check_floors,
    controls_table,
    err_units_note,
    online_outputs_table,
    plan_tasks,
    readings_table,
    run_tasks,
    shuffled_pairs,
    table_6_1,
    table_6_2,
    table_6_3,
)
from gesture_model.progress import progress_bar, say
from gesture_model.report_tables import (
    PARAMETERS,
    REPORT_CITATION,
    REPORT_TABLE_6_1,
    REPORT_TABLE_6_2,
    REPORT_TABLE_6_3,
    ResultTable,
    comparison_markdown,
    to_csv,
    to_markdown,
)
from gesture_model.train_cli import resolve_corpus
from gesture_motion.skeleton import SkeletonMapError

READINGS = ("printed", "magnitude")
FULL_CONTEXTS = (1, 2, 3, 4, 5)
QUICK_CONTEXTS = (1, 3)
DEFAULT_OUTPUT = Path("output/eval/results")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gesture-eval", description=__doc__.split("\n\n")[0])
    parser.add_argument("corpus", type=Path, help="corpus cache (corpus.json) or corpus directory")
    parser.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT, help=f"default {DEFAULT_OUTPUT}")
    parser.add_argument("--shuffled-corpus", type=Path, default=None,
                        help="shuffled-pair control corpus (default: shuffle the pairs of CORPUS)")
    parser.add_argument("--reading", choices=READINGS, default=DEFAULT_READING,
                        help=f"reading of the section-3.3 parameters for Tables 6.1-6.3 (default {DEFAULT_READING})")
    parser.add_argument("--features", choices=FEATURES, default=DEFAULT_FEATURES,
                        help="prosody x: raw (Hz, Hz/s, dB) or speaker_normalized (per-speaker z-scores)")
    parser.add_argument("--no-compare-readings", action="store_true",
                        help="skip the comparison with the other reading")
    parser.add_argument("--err-units", choices=sorted(ERR_UNITS_PER_METRE), default=DEFAULT_ERR_UNITS,
                        help=f"length unit Err is computed in (default {DEFAULT_ERR_UNITS}; CrossCorr does not depend "
                             f"on it)")
    parser.add_argument("--require-floors", action="store_true",
                        help="exit with status 1 when the evaluation floors are not met (default: 0 once written)")
    parser.add_argument("--quick", action="store_true", help="small models and c_x in {1, 3} (smoke runs)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="model initialisation and pair shuffling seed")
    parser.add_argument("--fresh", action="store_true", help="refit everything (default: reuse OUTPUT/fits)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no per-fit lines")
    return parser


def corpus_dataset(corpus: Corpus, name: str) -> Dataset:
    """The train and test splits of a loaded corpus as a :class:`Dataset`."""
    test = corpus.test or corpus.val  # GENEA-style corpora may withhold the test motion: score on val then
    if not corpus.train or not test:
        raise CorpusError(f"{corpus.cache_dir}: the corpus needs a train and a test (or val) split, got "
                          f"{len(corpus.train)} train, {len(corpus.val)} val and {len(corpus.test)} test sequences")
    return Dataset(
        name=name,
        train_x=tuple(np.asarray(s.x, dtype=float) for s in corpus.train),
        train_y=tuple(np.asarray(s.y, dtype=float) for s in corpus.train),
        test_x=tuple(np.asarray(s.x, dtype=float) for s in test),
        test_y=tuple(np.asarray(s.y, dtype=float) for s in test),
        test_names=tuple(s.name for s in test),
        train_names=tuple(s.name for s in corpus.train),
    )


def generator_settings(corpus: Corpus) -> dict[str, Any] | None:
    """The synthetic generator's settings from the source manifest, if the corpus was generated and it exists."""
    source = corpus.manifest.get("source_manifest")
    if not source or not Path(source).is_file():
        return None
    try:
        data = yaml.safe_load(Path(source).read_text(encoding="utf-8"))
    except (yaml.YAMLError, OSError, UnicodeDecodeError):
        return None
    block = data.get("generator") if isinstance(data, dict) else None
    return dict(block) if isinstance(block, dict) else None


def _write_table(table: ResultTable, out: Path, stem: str) -> str:
    markdown = to_markdown(table)
    (out / f"{stem}.md").write_text(markdown, encoding="utf-8")
    (out / f"{stem}.csv").write_text(to_csv(table), encoding="utf-8")
    return markdown


def _scores_json(result: FitResult) -> dict[str, Any]:
    return {
        "dataset": result.task.dataset, "model": result.task.model, "context": result.task.context,
        "fit_seconds": result.fit_seconds, "failure": result.failure, "resumed": result.resumed,
        "modes": {mode: {
            "cross_corr": scores.cross_corr.tolist(), "cross_corr_dtw": scores.cross_corr_dtw.tolist(),
            "err": scores.err.tolist(), "err_dtw": scores.err_dtw.tolist(),
            "near_zero_steps": result.near_zero[mode].tolist(), "predict_seconds": result.predict_seconds[mode],
        } for mode, scores in result.scores.items()},
    }


def _floors_text(floors: FloorCheck | None, applies: bool) -> str:
    if floors is None:
        return "Floors: not checked (no remapped HMM alpha_t fit on both the corpus and its shuffled control).\n"
    head = "" if applies else " (reported for reference: the floors are defined for the synthetic corpus " \
                              "at its default coupling 0.8)"
    lines = [f"Evaluation floors{head}: continuous remapped HMM, online alpha_t, CrossCorr without DTW "
             f">= {floors.min_cross_corr} on each of V, D, A, C and >= {floors.min_margin} above the shuffled "
             f"control.", "", "| | " + " | ".join(FLOOR_PARAMETERS) + " |", "|---|" + "---|" * len(FLOOR_PARAMETERS)]
    lines.append("| remapped HMM, α_t | " + " | ".join(f"{floors.model[p]:.3f}" for p in FLOOR_PARAMETERS) + " |")
    lines.append("| shuffled control, α_t | " + " | ".join(f"{floors.control[p]:.3f}" for p in FLOOR_PARAMETERS)
                 + " |")
    lines.append("| margin | " + " | ".join(f"{floors.model[p] - floors.control[p]:.3f}" for p in FLOOR_PARAMETERS)
                 + " |")
    lines += ["", "**Floors met.**" if floors.passed else "**Floors NOT met:** " + "; ".join(floors.failures) + "."]
    return "\n".join(lines) + "\n"


def _floors_json(floors: FloorCheck | None, applies: bool) -> dict[str, Any]:
    """``floors.json``: each evaluation floor with its measured value, threshold and pass/fail."""
    model = "continuous remapped HMM, c_x = 3, online alpha_t; CrossCorr without DTW on the test split"
    if floors is None:
        return {"checked": False, "passed": False, "applies_to_this_corpus": applies, "model": model,
                "reason": "no remapped HMM alpha_t fit on both the corpus and its shuffled control", "floors": []}
    return {
        "checked": True, "passed": floors.passed, "applies_to_this_corpus": applies, "model": model,
        "floors": [{"parameter": f.parameter, "check": f.check, "value": f.value, "threshold": f.threshold,
                    "passed": f.passed} for f in floors.floors],
        "failures": floors.failures,
        "remapped_alpha_cross_corr": floors.model, "shuffled_control_alpha_cross_corr": floors.control,
        "min_cross_corr": floors.min_cross_corr, "min_margin": floors.min_margin,
    }


def _reading_verdict(results: Mapping[tuple[str, str, int], FitResult], readings: Sequence[tuple[str, str, str]]
                     ) -> str:
    """Which reading prosody predicts better: remapped HMM (alpha_t and Viterbi), mean CrossCorr over V, D, A, C
    and its margin over the shuffled control."""
    columns = [PARAMETERS.index(p) for p in FLOOR_PARAMETERS]
    lines = []
    best: tuple[float, str] | None = None
    for reading, dataset, shuffled in readings:
        model = results.get((dataset, "remapped", CONTROL_CONTEXT))
        control = results.get((shuffled, "remapped", CONTROL_CONTEXT))
        if model is None or control is None or model.failed or control.failed:
            continue
        parts = []
        for mode in ("viterbi", "alpha"):
            ours = float(np.mean(model.scores[mode].cross_corr[columns]))
            chance = float(np.mean(control.scores[mode].cross_corr[columns]))
            parts.append(f"{mode}: {ours:.3f} (shuffled {chance:.3f}, margin {ours - chance:.3f})")
            if mode == "alpha" and (best is None or ours - chance > best[0]):
                best = (ours - chance, reading)
        lines.append(f"- {reading}: mean CrossCorr over V, D, A, C of the continuous remapped HMM, " + "; ".join(parts))
    if best is not None and len(lines) > 1:
        lines.append(f"- Prosody predicts the **{best[1]}** reading better (larger margin over its shuffled control "
                     f"with online α_t).")
    return "\n".join(lines) + "\n"


def _near_zero_text(results: Mapping[tuple[str, str, int], FitResult], units: str) -> str:
    worst = np.zeros(len(PARAMETERS), dtype=np.int64)
    where = ["-"] * len(PARAMETERS)
    for result in results.values():
        for mode, counts in result.near_zero.items():
            for p in range(len(PARAMETERS)):
                if counts[p] > worst[p]:
                    worst[p] = counts[p]
                    where[p] = f"{result.task.dataset} {result.task.model} c_x={result.task.context} {mode}"
    cells = ", ".join(f"{PARAMETERS[p]} {worst[p]}" + (f" ({where[p]})" if worst[p] else "")
                      for p in range(len(PARAMETERS)))
    return (f"Steps with |g + s| < {NEAR_ZERO_SUM} in {units}-based units (Err's denominator near zero), "
            f"largest count over every fit and mode: {cells}.\n")


def _plots(results: Mapping[tuple[str, str, int], FitResult], dataset: Dataset, key: str, shuffled: str | None,
           steps_per_second: float, out: Path) -> list[Path]:
    written = []
    constant = results.get((key, CONSTANT_MEAN, 0))
    baseline = constant.predictions["constant"][0] if constant is not None and not constant.failed else None
    chosen: list[tuple[FitResult, str, str]] = []
    best = best_model(results, key)
    if best is not None:
        chosen.append((best[0], best[1], "best"))
    remapped = results.get((key, "remapped", CONTROL_CONTEXT))
    if remapped is not None and "alpha" in remapped.predictions:
        chosen.append((remapped, "alpha", "remapped_alpha"))
    for result, mode, stem in chosen:
        label = SPECS_BY_KEY[result.task.model].label
        name = dataset.test_names[0] if dataset.test_names else "test sequence 0"
        written.append(plot_series(
            dataset.test_y[0], result.predictions[mode][0], out / f"series_{stem}.png",
            f"{label}, {mode}, c_x={result.task.context}: test sequence {name} ({dataset.name})",
            steps_per_second, baseline, cross_corr=result.scores[mode].cross_corr.tolist()))
    bars: dict[str, list[float]] = {}
    for spec in MODEL_SPECS:
        fitted = results.get((key, spec.key, CONTROL_CONTEXT))
        if fitted is not None and "viterbi" in fitted.scores:
            bars[f"{spec.label}, Viterbi"] = fitted.scores["viterbi"].cross_corr.tolist()
    if remapped is not None and "alpha" in remapped.scores:
        bars["Continuous Remapped HMM, α_t"] = remapped.scores["alpha"].cross_corr.tolist()
    control = results.get((shuffled, "remapped", CONTROL_CONTEXT)) if shuffled is not None else None
    if control is not None and "alpha" in control.scores:
        bars["shuffled control: Remapped HMM, α_t"] = control.scores["alpha"].cross_corr.tolist()
    if bars:
        written.append(plot_cross_corr_bars(bars, out / "cross_corr_bars.png",
                                            f"CrossCorr without DTW on the test split ({dataset.name})"))
    return written


def run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    start = time.perf_counter()
    out: Path = args.output
    out.mkdir(parents=True, exist_ok=True)
    readings = [args.reading] + ([] if args.no_compare_readings else [r for r in READINGS if r != args.reading])
    datasets: dict[str, Dataset] = {}
    reading_sets: list[tuple[str, str, str]] = []
    corpus_info: dict[str, Any] = {}
    primary_corpus: Corpus | None = None
    for reading in readings:
        corpus = resolve_corpus(args.corpus, reading, args.features, quiet=args.quiet, prog="gesture-eval")
        primary_corpus = primary_corpus or corpus
        key, control = f"corpus/{reading}", f"shuffled/{reading}"
        datasets[key] = corpus_dataset(corpus, f"{args.corpus} ({reading})")
        if args.shuffled_corpus is not None:
            shuffled_corpus = resolve_corpus(args.shuffled_corpus, reading, args.features, quiet=args.quiet,
                                             prog="gesture-eval")
            datasets[control] = corpus_dataset(shuffled_corpus, f"{args.shuffled_corpus} ({reading})")
            shuffled_generator = generator_settings(shuffled_corpus)
            corpus_info["shuffled_generator"] = shuffled_generator
            if shuffled_generator is not None and not shuffled_generator.get("shuffle_pairs", False):
                print(f"gesture-eval: warning: {args.shuffled_corpus} was generated without --shuffle-pairs; "
                      f"it is not a shuffled-pair control", file=sys.stderr)
        else:
            datasets[control] = shuffled_pairs(datasets[key], args.seed)
        reading_sets.append((reading, key, control))
    assert primary_corpus is not None
    generator = generator_settings(primary_corpus)
    corpus_info.update({"path": str(args.corpus), "cache": str(primary_corpus.cache_dir),
                        "synthetic": primary_corpus.synthetic, "generator": generator,
                        "shuffled": str(args.shuffled_corpus) if args.shuffled_corpus else
                        "pairs of CORPUS shuffled (evaluation.shuffled_pairs)",
                        "steps_per_second": primary_corpus.steps_per_second})
    primary, primary_control = reading_sets[0][1], reading_sets[0][2]
    sizes = QUICK_SIZES if args.quick else REPORT_SIZES
    contexts = QUICK_CONTEXTS if args.quick else FULL_CONTEXTS
    tasks = plan_tasks(primary, primary_control, contexts,
                       secondary=[(d, c) for _, d, c in reading_sets[1:]],
                       shuffled_models=("remapped", "joint") if args.quick else None)
    data = datasets[primary]
    print(f"gesture-eval: {len(tasks)} fits on {data.n_train_steps} training / {data.n_test_steps} test steps "
          f"({'SYNTHETIC' if primary_corpus.synthetic else 'recorded'} corpus), {args.jobs} process(es)", flush=True)

    bar = progress_bar(len(tasks), "gesture-eval fits", args.quiet, unit="fit")

    def progress(result: FitResult) -> None:
        t = result.task
        bar.update(1)
        if result.failed:
            print(f"gesture-eval: FAILED {result.failure}", file=sys.stderr, flush=True)
            return
        cc = result.scores[t.modes[0]].cross_corr
        say(bar, f"  {t.dataset:18s} {t.model:18s} c_x={t.context} "
                 + ("resumed     " if result.resumed else f"fit {result.fit_seconds:5.1f} s  ")
                 + f"CrossCorr({t.modes[0]}) " + " ".join(f"{v:+.2f}" for v in cc), args.quiet)

    fit_start = time.perf_counter()
    store = FitStore(out / "fits")
    if args.fresh:
        for stale in store.directory.glob("*"):
            stale.unlink()
    with bar:
        results = run_tasks(tasks, datasets, sizes, args.seed, args.jobs, progress=progress,
                            err_units=args.err_units, store=store)
    fit_wall = time.perf_counter() - fit_start
    failures = [r for r in results.values() if r.failed]
    resumed = sum(r.resumed for r in results.values())

    tables = {
        "table_6_1": table_6_1(results, primary, contexts),
        "table_6_2": table_6_2(results, primary, primary_control),
        "table_6_3": table_6_3(results, primary, primary_control),
        "controls": controls_table(results, primary, primary_control),
        "readings": readings_table(results, reading_sets),
        "online_outputs": online_outputs_table(results, primary, primary_control),
    }
    sections = [_write_table(table, out, stem) for stem, table in tables.items()]
    comparisons = []
    for stem, reference in (("6_1", REPORT_TABLE_6_1), ("6_2", REPORT_TABLE_6_2), ("6_3", REPORT_TABLE_6_3)):
        text = comparison_markdown(tables[f"table_{stem}"], reference)
        (out / f"comparison_{stem}.md").write_text(text, encoding="utf-8")
        comparisons.append(text)
    floors = check_floors(results, primary, primary_control)
    applies = bool(primary_corpus.synthetic and generator is not None and generator.get("coupling") == 0.8
                   and not generator.get("shuffle_pairs", False) and not args.quick)
    plots = _plots(results, data, primary, primary_control, primary_corpus.steps_per_second, out / "plots")
    total = time.perf_counter() - start
    fit_cpu = sum(r.fit_seconds for r in results.values())

    command = "gesture-eval " + " ".join(shlex.quote(a) for a in argv)
    kind = ("SYNTHETIC: the numbers say how well the models recover the generator's coupling, not how people "
            "gesture" if primary_corpus.synthetic else "recorded")
    header = [
        "# gesture-eval results", "",
        f"Command: `{command}`", "",
        f"Corpus: `{args.corpus}` ({kind}); "
        f"{data.n_train_steps} training and {data.n_test_steps} test steps at {primary_corpus.steps_per_second:g} "
        f"steps/s; reading of Tables 6.1-6.3: {args.reading}; prosody features: {args.features}; "
        f"shuffled control: {corpus_info['shuffled']}; "
        f"models: {'QUICK sizes (not comparable with the report)' if args.quick else 'report sizes'}.",
        "", f"Generator settings: {json.dumps(generator)}" if generator else "",
        "", f"Runtime: {total:.1f} s wall in total, {fit_wall:.1f} s wall for {len(tasks)} fits on {args.jobs} "
        f"process(es) ({fit_cpu:.1f} s of fitting summed over the fits).", "",
        err_units_note(args.err_units), "", _near_zero_text(results, args.err_units), "",
    ]
    failures_text = _failures_text(failures, resumed, len(tasks))
    (out / "failures.md").write_text(failures_text, encoding="utf-8")
    summary = "\n".join([*header, failures_text, _floors_text(floors, applies), "## Readings", "",
                         _reading_verdict(results, reading_sets), "## Tables", "", *sections,
                         f"## Beside the report ({REPORT_CITATION})", "", *comparisons,
                         "## Plots", "", *(f"- `{p}`" for p in plots), ""])
    (out / "summary.md").write_text(summary, encoding="utf-8")
    (out / "floors.json").write_text(json.dumps(_floors_json(floors, applies), indent=2), encoding="utf-8")
    (out / "results.json").write_text(json.dumps({
        "command": command, "corpus": corpus_info, "reading": args.reading, "features": args.features,
        "quick": args.quick,
        "sizes": vars(sizes), "contexts": list(contexts), "seed": args.seed, "jobs": args.jobs,
        "err_units": args.err_units, "err_units_note": err_units_note(args.err_units),
        "runtime_seconds": total, "fit_wall_seconds": fit_wall,
        "fits": [_scores_json(r) for r in results.values()],
        "failures": [r.failure for r in failures], "resumed_fits": resumed,
    }, indent=1), encoding="utf-8")
    print(_floors_text(floors, applies))
    print(_reading_verdict(results, reading_sets))
    print(_near_zero_text(results, args.err_units))
    print(f"gesture-eval: wrote {out}/summary.md, tables (md, csv), comparisons, results.json and {len(plots)} "
          f"plot(s) in {total:.1f} s")
    if args.require_floors and (floors is None or not floors.passed):
        print("gesture-eval: --require-floors: the evaluation floors are not met (floors.json)", file=sys.stderr)
        return 1
    if failures:
        print(f"gesture-eval: {len(failures)} of {len(tasks)} fits failed (their cells read 'failed'; causes in "
              f"{out}/failures.md); a rerun refits only those", file=sys.stderr)
        return 3
    return 0


def _failures_text(failures: Sequence[FitResult], resumed: int, total: int) -> str:
    head = f"## Fits\n\n{total} fits: {total - len(failures)} finished ({resumed} resumed from a previous run), " \
           f"{len(failures)} failed.\n"
    if not failures:
        return head
    return head + "\nFailed fits (their table cells read 'failed'):\n\n" + "".join(
        f"- {result.failure}\n" for result in failures)


def main(argv: Sequence[str] | None = None) -> int:
    arguments = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(arguments)
    if args.jobs < 1:
        print(f"gesture-eval: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    try:
        return run(args, arguments)
    except (CorpusError, SkeletonMapError, ValueError, FileNotFoundError) as error:
        print(f"gesture-eval: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
