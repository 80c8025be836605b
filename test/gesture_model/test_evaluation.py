"""The chapter-6 evaluation: Err units, controls, the fit plan, tables and floors (gesture_model.evaluation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesture_model.evaluation import (
    CONSTANT_MEAN,
    QUICK_SIZES,
    ConstantMeanPredictor,
    Dataset,
    FitResult,
    FitTask,
    FloorCheck,
    ModelSizes,
    check_floors,
    controls_table,
    err_units_note,
    make_model,
    near_zero_steps,
    plan_tasks,
    results_err_units,
    run_task,
    run_tasks,
    score,
    shuffled_pairs,
    table_6_1,
    table_6_2,
    table_6_3,
    to_err_units,
)
from gesture_model.metrics import SeriesScores
from gesture_model.models import ContinuousCRF, DiscreteCRF, DiscreteJointHMM, JointGaussianHMM, RemappedGaussianHMM
from gesture_model.models.synthetic_hmm import GroundTruthHMM

# small enough for a test suite: these tests check the plumbing, not the models
TINY = ModelSizes(continuous_states=5, discrete_states=4, output_clusters=5, input_clusters=6, hmm_iterations=8,
                  crf_iterations=15)


def _dataset(coupling: float = 1.0, n_train: int = 4, n_test: int = 2, steps: int = 90, seed: int = 0) -> Dataset:
    truth = GroundTruthHMM.random(5, coupling=coupling, seed=seed)
    xs, ys, _ = truth.sample(n_train + n_test, steps, seed=seed + 1)
    return Dataset("ground-truth HMM", tuple(xs[:n_train]), tuple(ys[:n_train]), tuple(xs[n_train:]),
                   tuple(ys[n_train:]), tuple(f"seq{k}" for k in range(n_test)))


# ----------------------------------------------------------------------------------------- Err units
def test_err_units_are_logs_of_the_same_quantities_in_mm_or_cm() -> None:
    duration_s, speed, displacement, acceleration, curvature = 0.8, 0.37, 0.12, 2.5, 0.04  # SI
    si = np.log([[1.0, speed, displacement, acceleration, curvature]])
    si[0, 0] = duration_s  # T is in seconds, not a log
    for units, per_metre in (("mm", 1000), ("cm", 100)):
        expected = [duration_s, math.log(speed * per_metre), math.log(displacement * per_metre),
                    math.log(acceleration * per_metre), math.log(curvature * per_metre**2)]  # |v x a|: m^2/s^3
        np.testing.assert_allclose(to_err_units(si, units)[0], expected, rtol=1e-12)
    np.testing.assert_array_equal(to_err_units(si), to_err_units(si, "mm"))  # millimetres by default


def test_err_units_reject_wrong_shape_and_unknown_units() -> None:
    with pytest.raises(ValueError, match=r"\(T, 5\)"):
        to_err_units(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="'inch'"):
        to_err_units(np.zeros((4, 5)), "inch")
    with pytest.raises(ValueError, match="Err units"):
        err_units_note("m")


def test_score_err_is_the_reports_formula_on_millimetre_units() -> None:
    rng = np.random.default_rng(0)
    g = np.column_stack([rng.uniform(0.2, 1.5, 30), rng.normal(-1.5, 0.3, (30, 4))])
    s = g + rng.normal(0, 0.2, g.shape)
    scores = score([g], [s])
    gm, sm = to_err_units(g, "mm"), to_err_units(s, "mm")
    np.testing.assert_allclose(scores.err, np.mean((gm - sm) ** 2 / (gm + sm) ** 2, axis=0), rtol=1e-10)
    # CrossCorr does not depend on the unit shift; Err is smaller the further the shift moves g + s from 0
    in_cm = score([g], [s], units="cm")
    np.testing.assert_allclose(in_cm.cross_corr, scores.cross_corr, rtol=1e-12)
    np.testing.assert_allclose(scores.cross_corr, [np.corrcoef(g[:, p], s[:, p])[0, 1] for p in range(5)], rtol=1e-10)
    assert in_cm.err[0] == pytest.approx(scores.err[0]) and np.all(scores.err[1:] < in_cm.err[1:])
    perfect = score([g], [g])
    np.testing.assert_allclose(perfect.cross_corr, 1.0)
    np.testing.assert_allclose(perfect.err_dtw, 0.0, atol=1e-15)


def test_near_zero_steps_counts_small_denominators_per_parameter() -> None:
    g = np.zeros((4, 5))
    g[:2, 2] = math.log(0.01 * 1.01)  # D of 1.01 cm: log(cm) = 0.01, log(mm) = 2.3
    s = g.copy()
    # T: 0 s + 0 s on every step; D near 0 in cm on two steps, not in mm; V, A, C of 1 SI unit are far from 0
    assert near_zero_steps([g], [s], threshold=0.1, units="cm").tolist() == [4, 0, 2, 0, 0]
    assert near_zero_steps([g], [s], threshold=0.1).tolist() == [4, 0, 0, 0, 0]


# ----------------------------------------------------------------------------------------- controls
def test_shuffled_pairs_never_keeps_a_sequences_own_motion() -> None:
    data = _dataset(n_train=5, n_test=3)
    shuffled = shuffled_pairs(data, seed=3)
    assert len(shuffled.train_x) == 5 and len(shuffled.test_x) == 3
    originals = [*data.train_y, *data.test_y]
    for k, (x, y) in enumerate(zip([*shuffled.train_x, *shuffled.test_x], [*shuffled.train_y, *shuffled.test_y],
                                   strict=True)):
        np.testing.assert_array_equal(x, [*data.train_x, *data.test_x][k][: x.shape[0]])  # prosody stays
        sources = [j for j, o in enumerate(originals) if np.array_equal(o[: y.shape[0]], y)]
        assert sources and k not in sources
    again = shuffled_pairs(data, seed=3)
    np.testing.assert_array_equal(again.test_y[0], shuffled.test_y[0])


def test_shuffled_pairs_cuts_to_the_shorter_sequence() -> None:
    truth = GroundTruthHMM.random(4, seed=1)
    xs, ys, _ = truth.sample(1, 50, seed=2)
    xs2, ys2, _ = truth.sample(1, 30, seed=3)
    data = Dataset("d", (xs[0],), (ys[0],), (xs2[0],), (ys2[0],))
    shuffled = shuffled_pairs(data)
    assert shuffled.train_x[0].shape[0] == 30 and shuffled.test_x[0].shape[0] == 30


def test_shuffled_pairs_of_one_train_and_one_test_sequence_swaps_their_motion() -> None:
    data = _dataset(n_train=1, n_test=1)
    shuffled = shuffled_pairs(data)
    np.testing.assert_array_equal(shuffled.train_y[0], data.test_y[0])
    np.testing.assert_array_equal(shuffled.test_y[0], data.train_y[0])
    with pytest.raises(ValueError, match="no sequences"):
        Dataset("empty", (), (), data.test_x, data.test_y)


def test_constant_mean_predicts_the_training_mean() -> None:
    data = _dataset()
    model = ConstantMeanPredictor().fit(list(data.train_x), list(data.train_y))
    predicted = model.predict(data.test_x[0])
    np.testing.assert_allclose(predicted, np.broadcast_to(np.concatenate(data.train_y).mean(axis=0), predicted.shape))
    scores = score(list(data.test_y), [model.predict(x) for x in data.test_x])
    np.testing.assert_allclose(scores.cross_corr, 0.0, atol=1e-12)
    with pytest.raises(RuntimeError, match="not fitted"):
        ConstantMeanPredictor().predict(data.test_x[0])


# ----------------------------------------------------------------------------------------- models and plan
def test_make_model_uses_the_report_sizes_and_the_window() -> None:
    remapped = make_model("remapped", 4)
    assert isinstance(remapped, RemappedGaussianHMM) and remapped.n_states == 48 and remapped.input_context == 4
    joint = make_model("entropic-joint", 3)
    assert isinstance(joint, JointGaussianHMM) and joint.entropic_prior
    discrete = make_model("discrete-joint", 3)
    assert isinstance(discrete, DiscreteJointHMM)
    assert (discrete.n_states, discrete.n_output_clusters, discrete.n_input_clusters) == (32, 32, 64)
    crf = make_model("crf-discrete", 2, QUICK_SIZES)
    assert isinstance(crf, DiscreteCRF) and crf.n_input_clusters == 16 and crf.input_context == 2
    assert isinstance(make_model("crf-continuous", 3), ContinuousCRF)
    with pytest.raises(ValueError, match="unknown model"):
        make_model("lstm", 3)


def test_plan_covers_the_three_tables_and_the_controls() -> None:
    tasks = plan_tasks("corpus", "shuffled", secondary=[("other", "other-shuffled")])
    keys = {t.key for t in tasks}
    for model in ("remapped", "joint", "crf-discrete"):
        assert {("corpus", model, c) for c in range(1, 6)} <= keys
    assert {t.model for t in tasks if t.dataset == "corpus" and t.context == 3} >= {
        "discrete-joint", "discrete-remapped", "entropic-joint", "entropic-remapped", "crf-continuous"}
    assert ("corpus", CONSTANT_MEAN, 0) in keys and ("other", CONSTANT_MEAN, 0) in keys
    assert len({t.model for t in tasks if t.dataset == "shuffled"}) == 8
    by_key = {t.key: t for t in tasks}
    assert by_key[("corpus", "remapped", 3)].modes == ("viterbi", "alpha", "gamma", "alpha_gamma")
    assert by_key[("corpus", "remapped", 5)].modes == ("viterbi",)
    assert by_key[("corpus", "crf-discrete", 3)].modes == ("viterbi",)  # CRFs decode offline only
    assert len(keys) == len(tasks)
    with pytest.raises(ValueError, match="c_x = 3"):
        plan_tasks("corpus", None, contexts=(1, 2))


# ----------------------------------------------------------------------------------------- runs
def test_coupled_data_beats_its_shuffled_control() -> None:
    data = _dataset(coupling=1.0, n_train=5, n_test=3, steps=100)
    control = shuffled_pairs(data)
    task = FitTask("d", "remapped", 1, ("viterbi", "alpha"))
    model = run_task(task, data, TINY)
    chance = run_task(task, control, TINY)
    for mode in ("viterbi", "alpha"):
        assert np.all(model.scores[mode].cross_corr > chance.scores[mode].cross_corr + 0.2), mode
        assert np.all(model.scores[mode].cross_corr > 0.4), mode
    assert len(model.predictions["alpha"]) == 3 and model.predictions["alpha"][0].shape == (100, 5)


@pytest.mark.slow
def test_two_processes_give_the_same_results_as_one() -> None:
    data = _dataset(steps=60)
    tasks = [FitTask("d", "remapped", 1, ("viterbi", "alpha")), FitTask("d", "crf-discrete", 1, ("viterbi",)),
             FitTask("d", CONSTANT_MEAN, 0, ("constant",))]
    serial = run_tasks(tasks, {"d": data}, TINY, jobs=1)
    parallel = run_tasks(tasks, {"d": data}, TINY, jobs=2)
    assert set(serial) == set(parallel) == {t.key for t in tasks}
    for key, result in serial.items():
        for mode, scores in result.scores.items():
            np.testing.assert_allclose(parallel[key].scores[mode].cross_corr, scores.cross_corr)
            np.testing.assert_allclose(parallel[key].scores[mode].err_dtw, scores.err_dtw)
    with pytest.raises(ValueError, match="not given"):
        run_tasks(tasks, {"other": data}, TINY, jobs=1)


@pytest.mark.slow
def test_tables_floors_and_controls_from_results() -> None:
    data = _dataset(coupling=1.0, n_train=3, n_test=2, steps=60)
    control = shuffled_pairs(data)
    tasks = plan_tasks("d", "s", contexts=(1, 3), shuffled_models=("remapped",))
    results = run_tasks(tasks, {"d": data, "s": control}, TINY, jobs=1)
    t61, t62, t63 = table_6_1(results, "d", (1, 3)), table_6_2(results, "d"), table_6_3(results, "d")
    assert [r.key for r in t61.rows] == [("Remapped", "1"), ("Remapped", "3"), ("Joint", "1"), ("Joint", "3"),
                                         ("Discrete CRF", "1"), ("Discrete CRF", "3")]
    assert len(t62.rows) == 8 and len(t63.rows) == 8
    t62_controls = table_6_2(results, "d", "s")
    assert [r.key for r in t62_controls.rows[8:]] == [
        ("Control", "shuffled pairs: Continuous Remapped HMM, Viterbi"), ("Control", "constant mean")]
    t63_controls = table_6_3(results, "d", "s")
    assert t63_controls.rows[8].key == ("Control", "shuffled pairs: Continuous Remapped HMM, α_t")
    np.testing.assert_array_equal(t63_controls.rows[8].values[0],
                                  results[("s", "remapped", 3)].scores["alpha"].cross_corr)
    assert "millimetre" in t62.caption
    np.testing.assert_array_equal(t61.rows[1].values, t62.row("", "Continuous Remapped HMM").values)  # type: ignore[union-attr]
    controls = controls_table(results, "d", "s")
    assert controls.rows[0].key == ("Constant mean", "training-set mean of y")
    assert [r.label for r in controls.rows[1:]] == [f"Continuous Remapped HMM, {m}" for m in
                                                    ("Viterbi", "α_t", "γ_t", "α_t × γ_t")]
    floors = check_floors(results, "d", "s")
    assert floors is not None
    alpha = results[("d", "remapped", 3)].scores["alpha"].cross_corr
    assert floors.model["V"] == pytest.approx(alpha[1]) and floors.model["C"] == pytest.approx(alpha[4])
    expected_pass = all(floors.model[p] >= 0.3 and floors.model[p] - floors.control[p] >= 0.25 for p in "VDAC")
    assert floors.passed == expected_pass
    assert check_floors(results, "d", None) is None


# ----------------------------------------------------------------------------------------- floors (no fitting)
def _fit(dataset: str, alpha_cross_corr: list[float], err_units: str = "mm") -> FitResult:
    """A remapped-HMM c_x = 3 result whose alpha_t CrossCorr (T, V, D, A, C) is given."""
    cc = np.array(alpha_cross_corr, dtype=float)
    scores = SeriesScores(cc, cc, np.zeros(5), np.zeros(5))
    return FitResult(FitTask(dataset, "remapped", 3, ("viterbi", "alpha")), {"viterbi": scores, "alpha": scores},
                     {}, {}, 0.0, {}, err_units)


def _results(model: list[float], control: list[float]) -> dict[tuple[str, str, int], FitResult]:
    return {("d", "remapped", 3): _fit("d", model), ("s", "remapped", 3): _fit("s", control)}


def test_floors_pass_only_when_every_parameter_clears_both_thresholds() -> None:
    # C exactly at the 0.3 floor passes; margins 0.30, 0.26, 0.26, 0.26
    floors = check_floors(_results([0.0, 0.40, 0.31, 0.36, 0.30], [0.0, 0.10, 0.05, 0.10, 0.04]), "d", "s")
    assert floors is not None and floors.passed and floors.failures == []
    assert [(f.parameter, f.check) for f in floors.floors] == [(p, c) for p in "VDAC" for c in ("cross_corr", "margin")]
    assert floors.floors[1].value == pytest.approx(0.30) and floors.floors[1].threshold == 0.25
    assert floors.model["D"] == pytest.approx(0.31)  # T (column 0) plays no part


@pytest.mark.parametrize(("model", "control", "failing"), [
    ([0.0, 0.29, 0.40, 0.40, 0.40], [0.0] * 5, [("V", "cross_corr")]),  # just under 0.3
    ([0.0, 0.40, 0.40, 0.40, 0.40], [0.0, 0.0, 0.0, 0.16, 0.0], [("A", "margin")]),  # a high control
    ([0.0, 0.40, 0.40, 0.40, 0.20], [0.0, 0.0, 0.0, 0.0, 0.0], [("C", "cross_corr"), ("C", "margin")]),
    ([0.0, 0.40, 0.40, math.nan, 0.40], [0.0] * 5, [("A", "cross_corr"), ("A", "margin")]),  # NaN never passes
])
def test_floors_fail_naming_the_parameter_and_the_floor(model: list[float], control: list[float],
                                                         failing: list[tuple[str, str]]) -> None:
    floors = check_floors(_results(model, control), "d", "s")
    assert floors is not None and not floors.passed
    assert [(f.parameter, f.check) for f in floors.floors if not f.passed] == failing
    assert len(floors.failures) == len(failing) and floors.failures[0].startswith(failing[0][0] + ":")


def test_floors_need_the_model_and_its_control_with_alpha() -> None:
    results = _results([0.0, 0.4, 0.4, 0.4, 0.4], [0.0] * 5)
    assert check_floors(results, "d", None) is None
    assert check_floors({("d", "remapped", 3): results[("d", "remapped", 3)]}, "d", "s") is None
    with pytest.raises(ValueError, match=r"CrossCorr for \('V', 'D', 'A', 'C'\)"):
        FloorCheck({"V": 0.4}, {"V": 0.0})


def test_tables_state_the_err_units_their_results_were_scored_in() -> None:
    assert results_err_units({("d", "remapped", 3): _fit("d", [0.0] * 5, "cm")}) == "cm"
    assert "centimetre" in table_6_3({("d", "remapped", 3): _fit("d", [0.0] * 5, "cm")}, "d").caption
    mixed = {("d", "remapped", 3): _fit("d", [0.0] * 5, "cm"), ("s", "remapped", 3): _fit("s", [0.0] * 5)}
    with pytest.raises(ValueError, match="different Err units"):
        table_6_2(mixed, "d")
