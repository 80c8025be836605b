"""gesture-eval on a corpus with over-long gesture phases: no artefacts, every model and mode fits; a failing
fit is named and the other fits' tables are still written; a rerun resumes from the finished fits."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from corpus_files import OVERLONG_SEGMENTER, make_overlong_pair, overlong_phase_motion

from gesture_model import evaluation
from gesture_model.corpus import BuildSettings, build_corpus, load_corpus
from gesture_model.eval_cli import main
from gesture_motion.segmentation import GesturePhaseSegmenter, motion_energy_of
from gesture_motion.skeleton import detect_skeleton_map


@pytest.fixture(scope="module")
def overlong_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("overlong")
    for k in range(4):
        make_overlong_pair(root, f"take{k}", 27.0, seed=k)
    return build_corpus(root, settings=BuildSettings(test_fraction=0.25, segmenter=OVERLONG_SEGMENTER)).cache_dir


def _csv(path: Path) -> list[list[str]]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.reader(handle))


def test_fixture_has_phases_one_frame_over_the_maximum_and_the_cache_no_short_segment(overlong_cache: Path) -> None:
    motion = overlong_phase_motion(27.0, 0)
    z = motion_energy_of(motion, detect_skeleton_map(motion))
    unbounded = GesturePhaseSegmenter(max_length_s=100.0, **OVERLONG_SEGMENTER).segment(z, motion.frame_time)
    assert 46 in [s.n_frames for s in unbounded]  # 45 frames at most: 1.5 s at 30 fps
    for sequence in load_corpus(overlong_cache).sequences:
        lengths = sequence.segments_s[:, 1] - sequence.segments_s[:, 0]
        assert lengths.min() >= 0.3 - 1e-6  # no remainder below the minimum phase length
        assert np.isfinite(sequence.y).all()
        assert not np.isclose(sequence.y[:, 1:], math.log(1e-6)).any()  # no log-floor sentinel anywhere


@pytest.mark.slow
def test_every_model_and_mode_fits_then_a_forced_failure_is_named_and_the_rerun_resumes(
        overlong_cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:
    out = tmp_path / "eval"
    args = [str(overlong_cache), "-o", str(out), "--quick", "--jobs", "1", "--no-compare-readings"]
    assert main([*args, "--quiet"]) == 0
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["failures"] == []
    at_3 = {f["model"]: f for f in results["fits"] if f["dataset"] == "corpus/magnitude" and f["context"] == 3}
    assert set(at_3) == {spec.key for spec in evaluation.MODEL_SPECS}
    for spec in evaluation.MODEL_SPECS:
        modes = at_3[spec.key]["modes"]
        online = {"alpha", "gamma", "alpha_gamma"}
        assert set(modes) == ({"viterbi", *online, *(m + "_weighted" for m in online)} if spec.online
                              else {"viterbi"})
        assert all(math.isfinite(v) for mode in modes.values() for v in mode["cross_corr"])
    assert len(list((out / "fits").glob("*.json"))) == len(results["fits"])
    # both readings of each online prediction, side by side
    outputs = {(row[0], row[1]): row[2:] for row in _csv(out / "online_outputs.csv")[1:]}
    for label in ("α_t, selected state's mean (report)", "α_t, weighted mean over states"):
        values = outputs[("Continuous Remapped HMM", label)]
        assert all(math.isfinite(float(v)) for v in values)
    weighted = at_3["remapped"]["modes"]["alpha_weighted"]["cross_corr"]
    assert [float(v) for v in outputs[("Continuous Remapped HMM", "α_t, weighted mean over states")][:5]] == \
        pytest.approx(weighted)

    # one fit fails: the joint HMM at c_x = 3 on the corpus (not its shuffled control)
    real_make_model = evaluation.make_model

    def failing(key: str, context: int, *rest, **options):  # type: ignore[no-untyped-def]
        if key == "joint" and context == 3:
            raise FloatingPointError("forced failure for the test")
        return real_make_model(key, context, *rest, **options)

    monkeypatch.setattr(evaluation, "make_model", failing)
    failed_out = tmp_path / "eval_failed"
    capsys.readouterr()
    assert main([str(overlong_cache), "-o", str(failed_out), "--quick", "--jobs", "1", "--no-compare-readings"]) == 3
    err = capsys.readouterr().err
    assert "FAILED joint, c_x = 3, modes viterbi/alpha/gamma/alpha_gamma, dataset corpus/magnitude" in err
    assert "failed while training on the training split" in err and "FloatingPointError: forced failure" in err
    failures = (failed_out / "failures.md").read_text(encoding="utf-8")
    assert failures.count("forced failure for the test") == 2  # the corpus fit and the shuffled control's
    table_6_2 = {row[1]: row[2:] for row in _csv(failed_out / "table_6_2.csv")[1:]}
    assert set(table_6_2["Continuous Joint HMM"]) == {"failed"}
    for label, values in table_6_2.items():
        if "Joint HMM" not in label or "Discrete" in label:
            assert all(math.isfinite(float(v)) for v in values), label
    assert "failed" in (failed_out / "table_6_2.md").read_text(encoding="utf-8")
    table_6_1 = {(row[0], row[1]): row[2:] for row in _csv(failed_out / "table_6_1.csv")[1:]}
    assert set(table_6_1[("Joint", "3")]) == {"failed"} and "failed" not in table_6_1[("Joint", "1")]

    # the rerun (the failure gone) refits only the failed fits
    monkeypatch.setattr(evaluation, "make_model", real_make_model)
    assert main([str(overlong_cache), "-o", str(failed_out), "--quick", "--jobs", "1", "--no-compare-readings"]) == 0
    rerun = json.loads((failed_out / "results.json").read_text(encoding="utf-8"))
    assert rerun["failures"] == [] and rerun["resumed_fits"] == len(rerun["fits"]) - 2
    refitted = [(f["dataset"], f["model"], f["context"]) for f in rerun["fits"] if not f["resumed"]]
    assert sorted(refitted) == [("corpus/magnitude", "joint", 3), ("shuffled/magnitude", "joint", 3)]
    # resumed scores are the stored ones (the first run's; the failed run fitted the same data with the same seed)
    first = {(f["dataset"], f["model"], f["context"]): f["modes"] for f in results["fits"]}
    for fit in rerun["fits"]:
        if fit["resumed"]:
            for mode, scores in fit["modes"].items():
                before = first[(fit["dataset"], fit["model"], fit["context"])][mode]
                assert {k: scores[k] for k in ("cross_corr", "err", "cross_corr_dtw", "err_dtw")} == {
                    k: before[k] for k in ("cross_corr", "err", "cross_corr_dtw", "err_dtw")}
