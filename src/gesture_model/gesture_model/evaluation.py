"""The evaluation of Levine (2009), chapter 6: train every model, synthesise the test split, score, tabulate.

What one evaluation run does (the ``gesture-eval`` command, :mod:`gesture_model.eval_cli`):

1. **Fits** (:class:`FitTask`): each model of chapter 5 is trained on the training split of a
   :class:`Dataset` and synthesises every test sequence in the requested inference modes (Viterbi and the
   online selections alpha_t, gamma_t, alpha_t x gamma_t of section 5.5). :func:`plan_tasks` lists the fits
   behind Tables 6.1 (c_x = 1..5 for the remapped HMM, the joint HMM and the discrete CRF), 6.2 (the eight
   models at c_x = 3) and 6.3 (the online heuristics of the two continuous HMMs), the controls and the
   comparison of the two readings of the section-3.3 parameters. :func:`run_tasks` spreads them over
   worker processes.
2. **Scores** (:func:`score`): CrossCorr and Err with and without DTW limited to +-3 steps (section 6.1,
   :func:`gesture_model.metrics.evaluate_sequences`), per parameter T, V, D, A, C.
3. **Tables** (:func:`table_6_1`, :func:`table_6_2`, :func:`table_6_3`, :func:`controls_table`,
   :func:`readings_table`) in the layout of :mod:`gesture_model.report_tables`, and the project's evaluation
   floors (:func:`check_floors`).

Units of Err (a decision of this project, stated in every caption). The report's per-parameter
``Err_t = (g_t - s_t)^2 / (g_t + s_t)^2`` is not translation invariant: it explodes where g + s crosses
zero, and the report does not state its units. This project's V, D, A, C are natural logs of SI quantities
(m, m/s, m/s^2, m^2/s^3), which cross zero everywhere. Both series are therefore scored in millimetre-based
units, ``log(x[mm units]) = log(x[SI]) + k ln(1000)`` with k = 1 for V, D and A and k = 2 for C
(|v x a| is m^2/s^3 = 10^6 mm^2/s^3), T in seconds unchanged (:func:`to_err_units`). Why millimetres and
not the centimetres of BVH: Err is only meaningful where the sums stay away from zero, and in centimetres
they do not on D: a hand at rest (tremor only) moves under 1 cm in a step, log(cm) < 0 while most steps
are positive, and on the synthetic corpus single steps with ``|g + s|`` near 0 lifted a fit's mean Err on D
by orders of magnitude. In millimetres the corpus's ground truth stays well above zero on V, D, A and C
(docs/evaluation.md has the counts of both). The price: the shift adds 2 k ln 10 to every ``g + s`` and
nothing to ``g - s``, so wherever g + s is already positive in centimetres (nearly every step here) Err is
smaller in millimetres on V, D, A and C; Err values are only comparable between runs scored in the same
units (``gesture-eval --err-units cm`` reproduces the centimetre scoring). CrossCorr is invariant to the
shift. The DTW alignment uses Err as its cost (section 6.1), so the "with DTW" columns depend on the units
a little. :func:`near_zero_steps` counts the steps where ``|g + s|`` is still small after the conversion, so
a reader can check that Err is not dominated by them.

Controls, reported beside the models with and without DTW:

* **shuffled pairs**: the models trained and tested on a corpus whose speech and motion come from different
  utterances — the ``--shuffle-pairs`` synthetic corpus, or for any corpus :func:`shuffled_pairs`, which
  pairs each sequence's prosody with another sequence's motion. What a model scores here is chance (and
  the DTW lift of chance).
* **constant mean**: :class:`ConstantMeanPredictor` predicts the training-set mean of y at every step
  (CrossCorr 0 by definition; its Err is the bias-free baseline).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator
from threadpoolctl import threadpool_limits

from gesture_model.metrics import DEFAULT_BAND, SeriesScores, evaluate_sequences
from gesture_model.models import (
    OUTPUT_FEATURES,
    ContinuousCRF,
    DiscreteCRF,
    DiscreteJointHMM,
    DiscreteRemappedHMM,
    GestureModel,
    JointGaussianHMM,
    RemappedGaussianHMM,
)
from gesture_model.models.base import check_sequence, check_training_pairs
from gesture_model.report_tables import (
    CAPTION_6_1,
    CAPTION_6_2,
    CAPTION_6_3,
    METRIC_GROUPS,
    PARAMETERS,
    ResultTable,
    TableRow,
)

FloatArray = NDArray[np.float64]

# ------------------------------------------------------------------------------------------- Err units
#: k per parameter (T, V, D, A, C): the power of length in its unit (m/s, m, m/s^2 -> 1; m^2/s^3 -> 2; s -> 0)
LENGTH_POWERS: FloatArray = np.array([0.0, 1.0, 1.0, 1.0, 2.0])
#: units of length per metre of the Err units on offer: log(x[units]) = log(x[SI]) + k ln(units per metre)
ERR_UNITS_PER_METRE: dict[str, float] = {"mm": 1000.0, "cm": 100.0}
#: millimetres keep g + s away from zero on every parameter (module docstring)
DEFAULT_ERR_UNITS = "mm"
_UNIT_NAMES = {"mm": "millimetre", "cm": "centimetre"}
#: |g + s| below this (in the Err units) counts as "near zero" for Err's denominator
NEAR_ZERO_SUM = 0.1


def _check_units(units: str) -> float:
    if units not in ERR_UNITS_PER_METRE:
        raise ValueError(f"Err units must be one of {sorted(ERR_UNITS_PER_METRE)}, got {units!r}")
    return ERR_UNITS_PER_METRE[units]


def err_units_note(units: str = DEFAULT_ERR_UNITS) -> str:
    """The sentence every table caption and summary carries about the units Err was computed in."""
    per_metre = _check_units(units)
    return (f"Err (both columns) is computed on V, D, A, C in {_UNIT_NAMES[units]}-based log units, "
            f"log(x[{units}]) = log(x[SI]) + k ln {per_metre:g} with k = 1 for V, D, A and k = 2 for C, "
            f"T in seconds (the report does not state its units; Err is not translation invariant, so its "
            f"values depend on this choice). CrossCorr is unaffected.")


ERR_UNITS_NOTE = err_units_note()


def to_err_units(y: ArrayLike, units: str = DEFAULT_ERR_UNITS) -> FloatArray:
    """Motion parameters (T, 5) from natural logs of SI units to natural logs of ``units``-based units.

    With millimetres: ``V = log(m/s) -> log(mm/s)``, ``D = log(m) -> log(mm)``, ``A = log(m/s^2) -> log(mm/s^2)``
    add ln 1000; ``C = log(m^2/s^3) -> log(mm^2/s^3)`` adds 2 ln 1000; ``T`` (seconds) is unchanged.
    """
    shift = LENGTH_POWERS * math.log(_check_units(units))
    array = np.asarray(y, dtype=float)
    if array.ndim != 2 or array.shape[1] != len(OUTPUT_FEATURES):
        raise ValueError(f"motion parameters must have shape (T, {len(OUTPUT_FEATURES)}) with columns "
                         f"{OUTPUT_FEATURES}, got {array.shape}")
    return np.asarray(array + shift, dtype=float)


def score(ground_truth: Sequence[ArrayLike], synthesized: Sequence[ArrayLike],
          band: int = DEFAULT_BAND, units: str = DEFAULT_ERR_UNITS) -> SeriesScores:
    """The four scores of Tables 6.1-6.3 per parameter over all test sequences, Err in ``units``-based units.

    DTW (limited to ``band`` steps) runs within each sequence; the metrics are taken over all steps.
    """
    return evaluate_sequences([to_err_units(g, units) for g in ground_truth],
                              [to_err_units(s, units) for s in synthesized], band)


def near_zero_steps(ground_truth: Sequence[ArrayLike], synthesized: Sequence[ArrayLike],
                    threshold: float = NEAR_ZERO_SUM, units: str = DEFAULT_ERR_UNITS) -> NDArray[np.int64]:
    """Per parameter (5,), the number of steps with ``|g_t + s_t| < threshold`` in ``units``-based units."""
    counts = np.zeros(len(OUTPUT_FEATURES), dtype=np.int64)
    for g, s in zip(ground_truth, synthesized, strict=True):
        total = to_err_units(g, units) + to_err_units(s, units)
        counts += (np.abs(total) < threshold).sum(axis=0)
    return counts


def scores_matrix(scores: SeriesScores) -> FloatArray:
    """(4, 5) array in the order of :data:`gesture_model.report_tables.METRIC_GROUPS`."""
    return np.stack([scores.cross_corr, scores.cross_corr_dtw, scores.err, scores.err_dtw]).astype(float)


# ------------------------------------------------------------------------------------------- data
@dataclass(frozen=True)
class Dataset:
    """Training and test sequences: prosody x (T, 3) and motion parameters y (T, 5) per sequence."""

    name: str
    train_x: tuple[FloatArray, ...]
    train_y: tuple[FloatArray, ...]
    test_x: tuple[FloatArray, ...]
    test_y: tuple[FloatArray, ...]
    test_names: tuple[str, ...] = ()
    train_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for split, xs, ys in (("train", self.train_x, self.train_y), ("test", self.test_x, self.test_y)):
            if not xs:
                raise ValueError(f"dataset {self.name!r}: the {split} split has no sequences")
            check_training_pairs(list(xs), list(ys))

    @property
    def n_train_steps(self) -> int:
        return sum(x.shape[0] for x in self.train_x)

    @property
    def n_test_steps(self) -> int:
        return sum(x.shape[0] for x in self.test_x)

    def fingerprint(self) -> str:
        """sha256 of every array (and its shape) of both splits: what a stored fit was computed from."""
        digest = hashlib.sha256()
        for arrays in (self.train_x, self.train_y, self.test_x, self.test_y):
            for array in arrays:
                contiguous = np.ascontiguousarray(array, dtype=np.float64)
                digest.update(str(contiguous.shape).encode())
                digest.update(contiguous.tobytes())
        return digest.hexdigest()


def shuffled_pairs(dataset: Dataset, seed: int = 0) -> Dataset:
    """The shuffled-pair control of any corpus: each sequence's prosody with another sequence's motion.

    All sequences (train and test) are put in a seeded random order and sequence ``order[i]`` gets the motion
    of ``order[i + 1]`` (cyclically), so no sequence keeps its own motion; it keeps its split. Each new pair is
    cut to the shorter of the two lengths. A test prosody may get a training sequence's motion: that motion was
    recorded with other speech, so it carries no coupling to this prosody either. Needs >= 2 sequences.
    """
    xs = [*dataset.train_x, *dataset.test_x]
    ys = [*dataset.train_y, *dataset.test_y]
    n = len(xs)  # >= 2: a Dataset has at least one sequence per split
    order = np.random.default_rng(seed).permutation(n)
    partner = np.empty(n, dtype=np.int64)
    partner[order] = np.roll(order, -1)
    pairs = []
    for k in range(n):
        length = min(xs[k].shape[0], ys[partner[k]].shape[0])
        pairs.append((xs[k][:length], ys[partner[k]][:length]))
    n_train = len(dataset.train_x)
    names = dataset.test_names or tuple(f"test_{k}" for k in range(len(dataset.test_x)))
    return Dataset(
        name=f"{dataset.name} (shuffled pairs)",
        train_x=tuple(x for x, _ in pairs[:n_train]), train_y=tuple(y for _, y in pairs[:n_train]),
        test_x=tuple(x for x, _ in pairs[n_train:]), test_y=tuple(y for _, y in pairs[n_train:]),
        test_names=tuple(f"{name} (motion of another sequence)" for name in names),
    )


class ConstantMeanPredictor(BaseEstimator):
    """Control: predicts the training-set mean of y (``mean_``, (5,)) at every step, whatever the speech."""

    def fit(self, X: Sequence[ArrayLike], Y: Sequence[ArrayLike]) -> ConstantMeanPredictor:
        _, ys = check_training_pairs(X, Y)
        self.mean_ = np.concatenate(ys).mean(axis=0)
        return self

    def predict(self, X: ArrayLike) -> FloatArray:
        if not hasattr(self, "mean_"):
            raise RuntimeError("ConstantMeanPredictor is not fitted: call fit() first")
        x = check_sequence(X, "X", ("F0", "dF0_dt", "intensity"))
        return np.asarray(np.broadcast_to(self.mean_, (x.shape[0], self.mean_.shape[0])).copy(), dtype=float)


# ------------------------------------------------------------------------------------------- models
@dataclass(frozen=True)
class ModelSpec:
    """A model of chapter 5 as the tables name it; ``online``: it has the online modes of section 5.5."""

    key: str
    label: str
    online: bool


#: the eight models of Table 6.2, in the report's row order
MODEL_SPECS: tuple[ModelSpec, ...] = (
    ModelSpec("discrete-joint", "Discrete Joint HMM", True),
    ModelSpec("discrete-remapped", "Discrete Remapped HMM", True),
    ModelSpec("crf-discrete", "CRF with Discrete Features", False),
    ModelSpec("joint", "Continuous Joint HMM", True),
    ModelSpec("entropic-joint", "Cont. Entropic Joint HMM", True),
    ModelSpec("remapped", "Continuous Remapped HMM", True),
    ModelSpec("entropic-remapped", "Cont. Entropic Remapped HMM", True),
    ModelSpec("crf-continuous", "CRF with Continuous Features", False),
)
SPECS_BY_KEY: dict[str, ModelSpec] = {spec.key: spec for spec in MODEL_SPECS}
#: Table 6.1's row groups
TABLE_6_1_MODELS: tuple[tuple[str, str], ...] = (("remapped", "Remapped"), ("joint", "Joint"),
                                                 ("crf-discrete", "Discrete CRF"))
#: Table 6.3's models and selection heuristics (mode, row group as the report prints it)
TABLE_6_3_MODELS: tuple[str, ...] = ("joint", "remapped")
TABLE_6_3_MODES: tuple[tuple[str, str], ...] = (("viterbi", "Viterbi"), ("alpha", "α_t"), ("gamma", "γ_t"),
                                                ("alpha_gamma", "α_t × γ_t"))
ONLINE_MODES: tuple[str, ...] = ("alpha", "gamma", "alpha_gamma")
#: suffix of the scores of an online mode read as the α-weighted (selection-weighted) expectation over states
WEIGHTED_SUFFIX = "_weighted"


def weighted_mode(mode: str) -> str:
    """The score key of online ``mode`` with ``output="posterior_mean"`` (the selected state's mean is ``mode``)."""
    return mode + WEIGHTED_SUFFIX
CONSTANT_MEAN = "constant-mean"
CONTROL_CONTEXT = 3


@dataclass(frozen=True)
class ModelSizes:
    """Model sizes: the report's (section 6.2/6.3) by default; ``None`` iterations keep the model's default."""

    continuous_states: int = 48
    discrete_states: int = 32
    output_clusters: int = 32
    input_clusters: int = 64
    hmm_iterations: int | None = None
    crf_iterations: int | None = None


REPORT_SIZES = ModelSizes()
#: ``--quick``: small models for smoke runs and tests (numbers not comparable with the report's)
QUICK_SIZES = ModelSizes(continuous_states=12, discrete_states=8, output_clusters=8, input_clusters=16,
                         hmm_iterations=15, crf_iterations=40)


def make_model(key: str, context: int, sizes: ModelSizes = REPORT_SIZES, seed: int = 0) -> GestureModel:
    """An unfitted model of :data:`MODEL_SPECS` with input window ``context`` (c_x) and the given sizes."""
    common: dict[str, Any] = {"input_context": context, "random_state": seed}
    hmm_iter = {} if sizes.hmm_iterations is None else {"n_iter": sizes.hmm_iterations}
    crf_iter = {} if sizes.crf_iterations is None else {"max_iterations": sizes.crf_iterations}
    discrete = {"n_states": sizes.discrete_states, "n_output_clusters": sizes.output_clusters,
                "n_input_clusters": sizes.input_clusters, **hmm_iter, **common}
    continuous = {"n_states": sizes.continuous_states, **hmm_iter, **common}
    if key == "remapped":
        return RemappedGaussianHMM(**continuous)
    if key == "entropic-remapped":
        return RemappedGaussianHMM(**continuous, entropic_prior=True)
    if key == "joint":
        return JointGaussianHMM(**continuous)
    if key == "entropic-joint":
        return JointGaussianHMM(**continuous, entropic_prior=True)
    if key == "discrete-remapped":
        return DiscreteRemappedHMM(**discrete)
    if key == "discrete-joint":
        return DiscreteJointHMM(**discrete)
    if key == "crf-discrete":
        return DiscreteCRF(n_output_clusters=sizes.output_clusters, n_input_clusters=sizes.input_clusters,
                           **crf_iter, **common)
    if key == "crf-continuous":
        return ContinuousCRF(n_output_clusters=sizes.output_clusters, **crf_iter, **common)
    raise ValueError(f"unknown model {key!r}; expected one of {[s.key for s in MODEL_SPECS]}")


# ------------------------------------------------------------------------------------------- fits
@dataclass(frozen=True)
class FitTask:
    """Train ``model`` with window ``context`` on dataset ``dataset`` and synthesise its test split in ``modes``."""

    dataset: str
    model: str
    context: int
    modes: tuple[str, ...]

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.dataset, self.model, self.context)


@dataclass(frozen=True)
class FitResult:
    """Scores (Err in ``err_units``), synthesised test sequences and timings of one :class:`FitTask`."""

    task: FitTask
    scores: Mapping[str, SeriesScores]
    predictions: Mapping[str, tuple[FloatArray, ...]]
    near_zero: Mapping[str, NDArray[np.int64]]
    fit_seconds: float
    predict_seconds: Mapping[str, float]
    err_units: str = DEFAULT_ERR_UNITS
    #: why the fit failed (model, modes, c_x, dataset, the stage with its file or step, and the cause); its
    #: scores are then empty and the tables mark its cells failed
    failure: str | None = None
    #: loaded from a :class:`FitStore` instead of fitted in this run
    resumed: bool = False

    @property
    def failed(self) -> bool:
        return self.failure is not None


def _failed(task: FitTask, err_units: str, failure: str) -> FitResult:
    return FitResult(task, {}, {}, {}, 0.0, {}, err_units, failure)


def suspect_steps(xs: Sequence[ArrayLike], ys: Sequence[ArrayLike], names: Sequence[str] = (), limit: int = 3,
                  min_sd: float = 6.0) -> list[str]:
    """The training steps most unlike the rest (a column more than ``min_sd`` standard deviations from its
    mean), worst first, each named by its sequence and step: where an EM failure usually comes from."""
    columns = ("F0", "dF0/dt", "I", *OUTPUT_FEATURES)
    joined = [np.hstack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)]) for x, y in zip(xs, ys, strict=True)]
    if not joined:
        return []
    every = np.concatenate(joined)
    mean, sd = every.mean(axis=0), np.maximum(every.std(axis=0), 1e-12)
    found = []
    for k, block in enumerate(joined):
        z = np.abs(block - mean) / sd
        for step, column in zip(*np.nonzero(z > min_sd), strict=True):
            found.append((float(z[step, column]), k, int(step), int(column), float(block[step, column])))
    found.sort(reverse=True)
    return [f"{names[k] if k < len(names) else f'training sequence {k}'} step {step}: {columns[column]} = "
            f"{value:.3g}, {sd_away:.1f} sd from the mean" for sd_away, k, step, column, value in found[:limit]]


def run_task(task: FitTask, dataset: Dataset, sizes: ModelSizes = REPORT_SIZES, seed: int = 0,
             band: int = DEFAULT_BAND, err_units: str = DEFAULT_ERR_UNITS) -> FitResult:
    """Fit one model and score each mode on the test split (the constant-mean control has mode "constant").

    Never raises for a failing fit: the result then carries ``failure``, naming the model, modes, c_x and
    dataset, the stage (training, or the test sequence and mode being synthesised), the training steps that
    stand out when training failed (:func:`suspect_steps`), and the exception.
    """
    _check_units(err_units)
    stage = ["training on the training split"]
    try:
        return _run_task(task, dataset, sizes, seed, band, err_units, stage)
    except Exception as error:  # one failing fit must not lose the others
        where = stage[0]
        if where.startswith("training"):
            suspects = suspect_steps(dataset.train_x, dataset.train_y, dataset.train_names)
            if suspects:
                where += " (steps that stand out: " + "; ".join(suspects) + ")"
        return _failed(task, err_units, f"{task.model}, c_x = {task.context}, modes {'/'.join(task.modes)}, "
                                        f"dataset {task.dataset}: failed while {where}: "
                                        f"{type(error).__name__}: {error}")


def _run_task(task: FitTask, dataset: Dataset, sizes: ModelSizes, seed: int, band: int, err_units: str,
              stage: list[str]) -> FitResult:
    start = time.perf_counter()
    model: GestureModel | ConstantMeanPredictor
    if task.model == CONSTANT_MEAN:
        model = ConstantMeanPredictor().fit(list(dataset.train_x), list(dataset.train_y))
    else:
        model = make_model(task.model, task.context, sizes, seed).fit(list(dataset.train_x), list(dataset.train_y))
    fit_seconds = time.perf_counter() - start
    scores, predictions, near_zero, predict_seconds = {}, {}, {}, {}
    names = dataset.test_names or tuple(f"test sequence {k}" for k in range(len(dataset.test_x)))
    readings = [(mode, mode, "state_mean") for mode in task.modes]
    readings += [(weighted_mode(mode), mode, "posterior_mean") for mode in task.modes if mode in ONLINE_MODES]
    for key, mode, output in readings:
        start = time.perf_counter()
        synthesized_list = []
        for name, x in zip(names, dataset.test_x, strict=True):
            stage[0] = f"synthesising test sequence {name} in mode {key}"
            if task.model == CONSTANT_MEAN:
                synthesized_list.append(model.predict(x))
            else:
                synthesized_list.append(model.predict(x, mode=mode, output=output))  # type: ignore[call-arg]
        synthesized = tuple(synthesized_list)
        stage[0] = f"scoring mode {key}"
        predict_seconds[key] = time.perf_counter() - start
        predictions[key] = synthesized
        scores[key] = score(dataset.test_y, synthesized, band, err_units)
        near_zero[key] = near_zero_steps(dataset.test_y, synthesized, units=err_units)
    return FitResult(task, scores, predictions, near_zero, fit_seconds, predict_seconds, err_units)


def plan_tasks(primary: str, shuffled: str | None, contexts: Sequence[int] = (1, 2, 3, 4, 5),
               secondary: Sequence[tuple[str, str | None]] = (), shuffled_models: Sequence[str] | None = None,
               ) -> list[FitTask]:
    """The fits behind Tables 6.1-6.3, the controls and the reading comparison.

    ``primary`` names the dataset of the tables and ``shuffled`` its shuffled-pair control; ``secondary``
    lists (dataset, shuffled control) pairs of other readings, on which the two continuous HMMs and the
    constant mean are fitted at c_x = 3. ``shuffled_models`` (default: all eight) are fitted on the shuffled
    control at c_x = 3. HMMs at c_x = 3 are decoded in every mode, elsewhere by Viterbi only.
    """
    if CONTROL_CONTEXT not in contexts:
        raise ValueError(f"contexts must include c_x = {CONTROL_CONTEXT} (Tables 6.2 and 6.3), got {tuple(contexts)}")

    def modes(key: str, context: int) -> tuple[str, ...]:
        online = SPECS_BY_KEY[key].online and context == CONTROL_CONTEXT
        return ("viterbi", *ONLINE_MODES) if online else ("viterbi",)

    tasks = [FitTask(primary, key, c, modes(key, c)) for key, _ in TABLE_6_1_MODELS for c in contexts]
    tasks += [FitTask(primary, spec.key, CONTROL_CONTEXT, modes(spec.key, CONTROL_CONTEXT))
              for spec in MODEL_SPECS if spec.key not in dict(TABLE_6_1_MODELS)]
    tasks.append(FitTask(primary, CONSTANT_MEAN, 0, ("constant",)))
    if shuffled is not None:
        chosen = [spec.key for spec in MODEL_SPECS] if shuffled_models is None else list(shuffled_models)
        tasks += [FitTask(shuffled, key, CONTROL_CONTEXT, modes(key, CONTROL_CONTEXT)) for key in chosen]
    for dataset, control in secondary:
        for name in (dataset, control):
            if name is None:
                continue
            tasks += [FitTask(name, key, CONTROL_CONTEXT, modes(key, CONTROL_CONTEXT)) for key in TABLE_6_3_MODELS]
        tasks.append(FitTask(dataset, CONSTANT_MEAN, 0, ("constant",)))
    return tasks


class FitStore:
    """Finished fits on disk, one ``<key>.json`` (scores, timings, fingerprint) and ``<key>.npz`` (synthesised
    test sequences) each, so an interrupted or partly failed evaluation resumes without refitting them.

    A stored fit is reused only when its fingerprint matches: task (dataset name, model, c_x, modes), model
    sizes, seed, DTW band, Err units and the sha256 of the dataset's arrays. Failed fits are not stored.
    """

    FORMAT = "gesture-eval-fit/1"

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)

    @staticmethod
    def fingerprint(task: FitTask, dataset_hash: str, sizes: ModelSizes, seed: int, band: int, err_units: str) -> str:
        material = {"task": [task.dataset, task.model, task.context, list(task.modes)], "sizes": asdict(sizes),
                    "seed": seed, "band": band, "err_units": err_units, "dataset": dataset_hash}
        return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()

    def _paths(self, task: FitTask) -> tuple[Path, Path]:
        stem = re.sub(r"[^A-Za-z0-9._-]+", "_", f"{task.dataset}__{task.model}__c{task.context}")
        return self.directory / f"{stem}.json", self.directory / f"{stem}.npz"

    def save(self, result: FitResult, fingerprint: str) -> None:
        if result.failed:
            return
        self.directory.mkdir(parents=True, exist_ok=True)
        meta, arrays = self._paths(result.task)
        predictions = {f"{mode}__{k}": np.asarray(y) for mode, ys in result.predictions.items()
                       for k, y in enumerate(ys)}
        tmp = arrays.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **predictions)  # type: ignore[arg-type]
        os.replace(tmp, arrays)
        data = {
            "format": self.FORMAT, "fingerprint": fingerprint, "err_units": result.err_units,
            "fit_seconds": result.fit_seconds, "predict_seconds": dict(result.predict_seconds),
            "n_test": {mode: len(ys) for mode, ys in result.predictions.items()},
            "scores": {mode: {field: getattr(scores, field).tolist() for field in _SCORE_FIELDS}
                       for mode, scores in result.scores.items()},
            "near_zero": {mode: counts.tolist() for mode, counts in result.near_zero.items()},
        }
        tmp_meta = meta.with_suffix(".json.tmp")
        tmp_meta.write_text(json.dumps(data), encoding="utf-8")
        os.replace(tmp_meta, meta)

    def load(self, task: FitTask, fingerprint: str) -> FitResult | None:
        """The stored fit of ``task`` if it has this fingerprint and both files are intact, else None."""
        meta, arrays = self._paths(task)
        try:
            data = json.loads(meta.read_text(encoding="utf-8"))
            if data.get("format") != self.FORMAT or data.get("fingerprint") != fingerprint:
                return None
            with np.load(arrays, allow_pickle=False) as stored:
                predictions = {mode: tuple(np.asarray(stored[f"{mode}__{k}"], dtype=float) for k in range(n))
                               for mode, n in data["n_test"].items()}
            scores = {mode: SeriesScores(*(np.asarray(values[field], dtype=float) for field in _SCORE_FIELDS))
                      for mode, values in data["scores"].items()}
            near_zero = {mode: np.asarray(counts, dtype=np.int64) for mode, counts in data["near_zero"].items()}
        except (OSError, ValueError, KeyError, TypeError):
            return None  # missing, partly written or damaged: refit
        return FitResult(task, scores, predictions, near_zero, float(data["fit_seconds"]),
                         {k: float(v) for k, v in data["predict_seconds"].items()}, str(data["err_units"]),
                         resumed=True)


_SCORE_FIELDS = ("cross_corr", "cross_corr_dtw", "err", "err_dtw")
_WORKER_DATA: dict[str, Dataset] = {}


def _init_worker(datasets: Mapping[str, Dataset]) -> None:
    _WORKER_DATA.clear()
    _WORKER_DATA.update(datasets)
    # one BLAS thread per worker: the processes already share the cores
    threadpool_limits(1)


def _run_in_worker(task: FitTask, sizes: ModelSizes, seed: int, band: int, err_units: str) -> FitResult:
    return run_task(task, _WORKER_DATA[task.dataset], sizes, seed, band, err_units)


# rough relative cost of one fit, to start the longest first (measured on the 12-minute synthetic corpus)
_COST = {"entropic-joint": 14.0, "entropic-remapped": 9.0, "joint": 5.0, "discrete-remapped": 3.6,
         "discrete-joint": 3.2, "crf-discrete": 3.3, "crf-continuous": 2.7, "remapped": 1.3, CONSTANT_MEAN: 0.0}


def run_tasks(tasks: Sequence[FitTask], datasets: Mapping[str, Dataset], sizes: ModelSizes = REPORT_SIZES,
              seed: int = 0, jobs: int = 2, band: int = DEFAULT_BAND,
              progress: Callable[[FitResult], None] | None = None,
              err_units: str = DEFAULT_ERR_UNITS, store: FitStore | None = None,
              ) -> dict[tuple[str, str, int], FitResult]:
    """Run every task (in ``jobs`` processes when > 1), longest first; results keyed by :attr:`FitTask.key`.

    Each fit is isolated: a failing one is a result with ``failure`` set (:func:`run_task`), a worker process
    that dies fails its fit and the remaining ones go on. With ``store`` each finished fit is saved as soon as
    it is done, and fits already in the store with the same fingerprint are loaded instead of refitted.
    """
    _check_units(err_units)
    missing = sorted({t.dataset for t in tasks} - set(datasets))
    if missing:
        raise ValueError(f"tasks name datasets {missing} that were not given (have {sorted(datasets)})")
    ordered = sorted(tasks, key=lambda t: -_COST.get(t.model, 1.0) * (1.0 + 0.2 * t.context))
    hashes = {name: datasets[name].fingerprint() for name in {t.dataset for t in tasks}} if store else {}
    fingerprints = {t.key: FitStore.fingerprint(t, hashes[t.dataset], sizes, seed, band, err_units)
                    for t in ordered} if store else {}
    results: dict[tuple[str, str, int], FitResult] = {}

    def finish(result: FitResult) -> None:
        results[result.task.key] = result
        if store is not None and not result.resumed:
            store.save(result, fingerprints[result.task.key])
        if progress is not None:
            progress(result)

    todo = []
    for task in ordered:
        stored = store.load(task, fingerprints[task.key]) if store is not None else None
        if stored is not None:
            finish(stored)
        else:
            todo.append(task)
    if jobs <= 1 or len(todo) <= 1:
        for task in todo:
            finish(run_task(task, datasets[task.dataset], sizes, seed, band, err_units))
        return results
    with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker, initargs=(dict(datasets),)) as pool:
        futures = [(task, pool.submit(_run_in_worker, task, sizes, seed, band, err_units)) for task in todo]
        for task, future in futures:
            try:
                result = future.result()
            except Exception as error:  # e.g. a worker killed by the OS; the others go on
                result = _failed(task, err_units, f"{task.model}, c_x = {task.context}, modes {'/'.join(task.modes)}, "
                                                  f"dataset {task.dataset}: the worker process failed "
                                                  f"({type(error).__name__}: {error})")
            finish(result)
    return results


# ------------------------------------------------------------------------------------------- tables
Results = Mapping[tuple[str, str, int], FitResult]


def _row(results: Results, key: tuple[str, str, int], mode: str, group: str, label: str) -> TableRow | None:
    result = results.get(key)
    if result is not None and result.failed and mode.removesuffix(WEIGHTED_SUFFIX) in result.task.modes:
        return TableRow(group, label, np.full((len(METRIC_GROUPS), len(PARAMETERS)), np.nan), result.failure)
    if result is None or mode not in result.scores:
        return None
    return TableRow(group, label, scores_matrix(result.scores[mode]))


def results_err_units(results: Results) -> str:
    """The units Err was computed in for ``results`` (one run scores every fit in the same units)."""
    units = {result.err_units for result in results.values()}
    if len(units) > 1:
        raise ValueError(f"results mix fits scored in different Err units {sorted(units)}; tabulate them apart")
    return units.pop() if units else DEFAULT_ERR_UNITS


def _table(results: Results, name: str, caption: str, group_header: str, label_header: str,
           rows: Sequence[TableRow | None]) -> ResultTable:
    return ResultTable(name, f"{caption} {err_units_note(results_err_units(results))}", group_header,
                       label_header, tuple(r for r in rows if r is not None))


def table_6_1(results: Results, dataset: str, contexts: Sequence[int] = (1, 2, 3, 4, 5)) -> ResultTable:
    """Offline (Viterbi) synthesis of the remapped HMM, the joint HMM and the discrete CRF for each c_x."""
    rows = [_row(results, (dataset, key, c), "viterbi", label, str(c))
            for key, label in TABLE_6_1_MODELS for c in contexts]
    return _table(results, "Table 6.1", CAPTION_6_1, "Model", "c_x", rows)


CONTROL_GROUP = "Control"
_CONTROL_CAPTION = (" Rows 'Control': the same model trained and tested on shuffled speech-motion pairs, and "
                    "the constant training-set mean of y.")


def _control_rows(results: Results, dataset: str, shuffled: str | None, mode: str,
                  models: Sequence[str]) -> list[TableRow | None]:
    if shuffled is None:
        return []
    rows = [_row(results, (shuffled, key, CONTROL_CONTEXT), mode, CONTROL_GROUP,
                 f"shuffled pairs: {SPECS_BY_KEY[key].label}, {_mode_label(mode)}") for key in models]
    rows.append(_row(results, (dataset, CONSTANT_MEAN, 0), "constant", CONTROL_GROUP, "constant mean"))
    return rows


def table_6_2(results: Results, dataset: str, shuffled: str | None = None) -> ResultTable:
    """Offline (Viterbi) synthesis of the eight models at c_x = 3, in the report's row order.

    With ``shuffled`` the controls follow: every model fitted on the shuffled pairs, and the constant mean.
    """
    rows = [_row(results, (dataset, spec.key, CONTROL_CONTEXT), "viterbi", "", spec.label) for spec in MODEL_SPECS]
    rows += _control_rows(results, dataset, shuffled, "viterbi", [spec.key for spec in MODEL_SPECS])
    return _table(results, "Table 6.2", CAPTION_6_2 + (_CONTROL_CAPTION if shuffled else ""), "", "Model", rows)


def table_6_3(results: Results, dataset: str, shuffled: str | None = None) -> ResultTable:
    """Viterbi and the online selections alpha_t, gamma_t, alpha_t x gamma_t of the continuous HMMs.

    With ``shuffled`` the controls follow: the two models on the shuffled pairs with alpha_t, and the constant mean.
    """
    rows = [_row(results, (dataset, key, CONTROL_CONTEXT), mode, group, SPECS_BY_KEY[key].label)
            for mode, group in TABLE_6_3_MODES for key in TABLE_6_3_MODELS]
    rows += _control_rows(results, dataset, shuffled, "alpha", TABLE_6_3_MODELS)
    return _table(results, "Table 6.3", CAPTION_6_3 + (_CONTROL_CAPTION if shuffled else ""), "Selection", "Model",
                  rows)


def _mode_label(mode: str) -> str:
    return dict(TABLE_6_3_MODES).get(mode, mode)


def controls_table(results: Results, dataset: str, shuffled: str | None) -> ResultTable:
    """The constant-mean predictor and every model fitted on the shuffled-pair control, each in every mode."""
    rows: list[TableRow | None] = [
        _row(results, (dataset, CONSTANT_MEAN, 0), "constant", "Constant mean", "training-set mean of y")]
    if shuffled is not None:
        for spec in MODEL_SPECS:
            result = results.get((shuffled, spec.key, CONTROL_CONTEXT))
            if result is None:
                continue
            rows += [_row(results, result.task.key, mode, "Shuffled pairs", f"{spec.label}, {_mode_label(mode)}")
                     for mode in result.task.modes]
    return _table(results, "Controls", "Controls at c_x = 3: the constant-mean predictor on the test split, and the "
                  "models trained and tested on shuffled speech-motion pairs (no coupling).", "Control", "Model", rows)


def readings_table(results: Results, datasets: Sequence[tuple[str, str, str | None]]) -> ResultTable:
    """Reading comparison: (reading, dataset, shuffled control) -> the continuous HMMs in every mode and controls."""
    rows: list[TableRow | None] = []
    for reading, dataset, shuffled in datasets:
        for key in ("remapped", "joint"):
            result = results.get((dataset, key, CONTROL_CONTEXT))
            if result is None:
                continue
            rows += [_row(results, result.task.key, mode, reading, f"{SPECS_BY_KEY[key].label}, {_mode_label(mode)}")
                     for mode in result.task.modes]
            if shuffled is not None:
                rows.append(_row(results, (shuffled, key, CONTROL_CONTEXT), "alpha", reading,
                                 f"shuffled control: {SPECS_BY_KEY[key].label}, α_t"))
        rows.append(_row(results, (dataset, CONSTANT_MEAN, 0), "constant", reading, "constant mean"))
    return _table(results, "Readings", "The two readings of the section-3.3 parameters (printed: norm of the mean "
                  "vector; magnitude: mean of the norms), c_x = 3.", "Reading", "Model", rows)


def online_outputs_table(results: Results, dataset: str, shuffled: str | None) -> ResultTable:
    """The two readings of an online prediction side by side, c_x = 3: the selected state's output mean (the
    report's choice) and the selection-weighted expectation over states (``output="posterior_mean"``), for
    the two continuous HMMs in each online mode, and on the shuffled control with α_t."""
    rows: list[TableRow | None] = []
    for key in TABLE_6_3_MODELS:
        for mode, label in TABLE_6_3_MODES[1:]:
            rows.append(_row(results, (dataset, key, CONTROL_CONTEXT), mode, SPECS_BY_KEY[key].label,
                             f"{label}, selected state's mean (report)"))
            rows.append(_row(results, (dataset, key, CONTROL_CONTEXT), weighted_mode(mode), SPECS_BY_KEY[key].label,
                             f"{label}, weighted mean over states"))
        if shuffled is not None:
            for mode, label in (("alpha", "selected state's mean (report)"), (weighted_mode("alpha"),
                                                                              "weighted mean over states")):
                rows.append(_row(results, (shuffled, key, CONTROL_CONTEXT), mode, CONTROL_GROUP,
                                 f"shuffled pairs: {SPECS_BY_KEY[key].label}, α_t, {label}"))
    return _table(results, "Online outputs", "Online predictions of the continuous HMMs at c_x = 3 read two ways: "
                  "the mean of the selected state's output (the report's choice) and the expectation of the "
                  "output under the selection distribution (α_t, γ_t or α_t × γ_t; the horizon's default, "
                  "gesture_model.inference.DEFAULT_ONLINE_OUTPUT).", "Model", "Selection, output", rows)


# ------------------------------------------------------------------------------------------- floors
FLOOR_PARAMETERS: tuple[str, ...] = ("V", "D", "A", "C")
FLOOR_MIN_CROSS_CORR = 0.3
FLOOR_MIN_MARGIN = 0.25


@dataclass(frozen=True)
class Floor:
    """One evaluation floor for one parameter: ``value >= threshold`` (``check``: "cross_corr" or "margin")."""

    parameter: str
    check: str
    value: float
    threshold: float

    @property
    def passed(self) -> bool:
        return bool(self.value >= self.threshold)  # NaN fails

    def describe(self) -> str:
        what = "CrossCorr" if self.check == "cross_corr" else "margin over the shuffled control"
        return f"{self.parameter}: {what} {self.value:.3f} {'>=' if self.passed else '<'} {self.threshold}"


@dataclass(frozen=True)
class FloorCheck:
    """Issue 5's floors: continuous remapped HMM, online alpha_t, CrossCorr without DTW, per parameter.

    ``model`` and ``control`` map V, D, A, C to the CrossCorr of the model on the corpus and on its shuffled
    control; each parameter has two floors: CrossCorr >= ``min_cross_corr`` and the margin model - control
    >= ``min_margin``.
    """

    model: dict[str, float]
    control: dict[str, float]
    min_cross_corr: float = FLOOR_MIN_CROSS_CORR
    min_margin: float = FLOOR_MIN_MARGIN

    def __post_init__(self) -> None:
        for name, values in (("model", self.model), ("control", self.control)):
            if set(values) != set(FLOOR_PARAMETERS):
                raise ValueError(f"FloorCheck.{name} must give CrossCorr for {FLOOR_PARAMETERS}, got {sorted(values)}")

    @property
    def floors(self) -> list[Floor]:
        """Every floor, per parameter: CrossCorr, then the margin over the shuffled control."""
        return [floor for p in FLOOR_PARAMETERS for floor in (
            Floor(p, "cross_corr", self.model[p], self.min_cross_corr),
            Floor(p, "margin", self.model[p] - self.control[p], self.min_margin))]

    @property
    def failures(self) -> list[str]:
        return [floor.describe() for floor in self.floors if not floor.passed]

    @property
    def passed(self) -> bool:
        return all(floor.passed for floor in self.floors)


def check_floors(results: Results, dataset: str, shuffled: str | None) -> FloorCheck | None:
    """CrossCorr (no DTW) >= 0.3 on V, D, A, C and >= 0.25 above the shuffled control; None without both fits."""
    model = results.get((dataset, "remapped", CONTROL_CONTEXT))
    control = results.get((shuffled, "remapped", CONTROL_CONTEXT)) if shuffled is not None else None
    if model is None or control is None or "alpha" not in model.scores or "alpha" not in control.scores:
        return None
    ours = {p: float(model.scores["alpha"].cross_corr[PARAMETERS.index(p)]) for p in FLOOR_PARAMETERS}
    chance = {p: float(control.scores["alpha"].cross_corr[PARAMETERS.index(p)]) for p in FLOOR_PARAMETERS}
    return FloorCheck(ours, chance)


def best_model(results: Results, dataset: str) -> tuple[FitResult, str] | None:
    """The (fit, mode) at c_x = 3 on ``dataset`` with the highest mean CrossCorr (no DTW) over V, D, A, C."""
    columns = [PARAMETERS.index(p) for p in FLOOR_PARAMETERS]
    best: tuple[float, FitResult, str] | None = None
    for (name, model, context), result in results.items():
        if name != dataset or model == CONSTANT_MEAN or context != CONTROL_CONTEXT:
            continue
        for mode, scores in result.scores.items():
            value = float(np.mean(scores.cross_corr[columns]))
            if best is None or value > best[0]:
                best = (value, result, mode)
    return None if best is None else (best[1], best[2])


__all__ = [
    "DEFAULT_ERR_UNITS",
    "ERR_UNITS_NOTE",
    "ERR_UNITS_PER_METRE",
    "LENGTH_POWERS",
    "METRIC_GROUPS",
    "MODEL_SPECS",
    "QUICK_SIZES",
    "REPORT_SIZES",
    "ConstantMeanPredictor",
    "Dataset",
    "FitResult",
    "FitStore",
    "FitTask",
    "Floor",
    "FloorCheck",
    "ModelSizes",
    "best_model",
    "check_floors",
    "controls_table",
    "err_units_note",
    "make_model",
    "near_zero_steps",
    "online_outputs_table",
    "plan_tasks",
    "readings_table",
    "results_err_units",
    "run_task",
    "run_tasks",
    "score",
    "shuffled_pairs",
    "suspect_steps",
    "table_6_1",
    "table_6_2",
    "table_6_3",
    "to_err_units",
    "weighted_mode",
]
