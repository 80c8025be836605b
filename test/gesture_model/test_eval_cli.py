"""``gesture-eval`` end to end on a tiny SYNTHETIC corpus (1.5 minutes), with --quick."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from gesture_model.corpus import build_corpus
from gesture_model.eval_cli import main
from gesture_model.report_tables import column_names


@pytest.fixture(scope="module")
def tiny_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two 30 s training pairs and one 30 s test pair from the synthetic generator (espeak-ng)."""
    from gesture_model.synthetic.generator import SynthesisConfig, generate_corpus

    root = tmp_path_factory.mktemp("tiny_corpus")
    generate_corpus(root, SynthesisConfig(seed=0, train_minutes=1.0, test_minutes=0.5, file_seconds=30.0), jobs=1)
    return build_corpus(root).cache_dir


def _csv(path: Path) -> list[list[str]]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.reader(handle))


@pytest.mark.slow
def test_quick_run_writes_tables_controls_floors_and_plots(tiny_cache: Path, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "eval"
    assert main([str(tiny_cache), "-o", str(out), "--quick", "--jobs", "1"]) == 0
    printed = capsys.readouterr().out
    assert "Floors" in printed and "Prosody predicts the" in printed

    table_6_1 = _csv(out / "table_6_1.csv")
    assert table_6_1[0] == ["Model", "c_x", *column_names()]
    assert [(r[0], r[1]) for r in table_6_1[1:]] == [(m, c) for m in ("Remapped", "Joint", "Discrete CRF")
                                                     for c in ("1", "3")]
    table_6_2 = _csv(out / "table_6_2.csv")
    assert [r[1] for r in table_6_2[9:]] == ["shuffled pairs: Continuous Joint HMM, Viterbi",
                                             "shuffled pairs: Continuous Remapped HMM, Viterbi", "constant mean"]
    assert {r[0] for r in table_6_2[1:9]} == {""} and {r[0] for r in table_6_2[9:]} == {"Control"}
    table_6_3 = _csv(out / "table_6_3.csv")
    assert [r[0] for r in table_6_3[1:]] == [g for g in ("Viterbi", "α_t", "γ_t", "α_t × γ_t") for _ in "jr"] + [
        "Control"] * 3
    for row in table_6_1[1:] + table_6_3[1:]:
        assert all(math.isfinite(float(v)) for v in row[2:])
    controls = _csv(out / "controls.csv")
    assert controls[1][0] == "Constant mean"
    assert any(r[0] == "Shuffled pairs" and r[1] == "Continuous Remapped HMM, α_t" for r in controls[1:])
    readings = _csv(out / "readings.csv")
    assert {r[0] for r in readings[1:]} >= {"printed", "magnitude"}

    comparison = (out / "comparison_6_2.md").read_text(encoding="utf-8")
    assert "| Continuous Remapped HMM |" in comparison and " / 0.33 |" in comparison  # the report's V beside ours
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert "SYNTHETIC" in summary and "millimetre" in summary and "QUICK" in summary
    assert "pairs of CORPUS shuffled" in summary

    floors = json.loads((out / "floors.json").read_text(encoding="utf-8"))
    assert floors["checked"] is True
    assert floors["applies_to_this_corpus"] is False  # quick sizes and a 1.5-minute corpus
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    alpha = next(f for f in results["fits"] if (f["dataset"], f["model"], f["context"]) == ("corpus/magnitude",
                                                                                              "remapped", 3))
    control = next(f for f in results["fits"] if (f["dataset"], f["model"]) == ("shuffled/magnitude", "remapped"))
    cross_corr = alpha["modes"]["alpha"]["cross_corr"]
    chance = control["modes"]["alpha"]["cross_corr"]
    assert [(f["parameter"], f["check"]) for f in floors["floors"]] == [(p, c) for p in "VDAC"
                                                                        for c in ("cross_corr", "margin")]
    for floor in floors["floors"]:  # each floor is the measured value against its threshold
        k = "TVDAC".index(floor["parameter"])
        expected = cross_corr[k] if floor["check"] == "cross_corr" else cross_corr[k] - chance[k]
        assert floor["value"] == pytest.approx(expected)
        assert floor["threshold"] == (0.3 if floor["check"] == "cross_corr" else 0.25)
        assert floor["passed"] == (expected >= floor["threshold"])
    assert floors["passed"] == all(f["passed"] for f in floors["floors"])
    assert results["quick"] is True and results["corpus"]["synthetic"] is True
    assert results["err_units"] == "mm"
    assert results["corpus"]["generator"]["coupling"] == 0.8
    for name in ("series_best.png", "series_remapped_alpha.png", "cross_corr_bars.png"):
        data = (out / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.slow
def test_shuffled_corpus_option_single_reading_and_required_floors(tiny_cache: Path, tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    # the corpus as its own "shuffled control": the same fits twice, so every margin is 0 and the floors fail
    out = tmp_path / "eval"
    code = main([str(tiny_cache), "-o", str(out), "--quick", "--jobs", "1", "--shuffled-corpus", str(tiny_cache),
                 "--reading", "printed", "--no-compare-readings", "--err-units", "cm", "--require-floors"])
    err = capsys.readouterr().err
    assert code == 1 and "--require-floors" in err
    assert "without --shuffle-pairs" in err  # the corpus given is not a shuffled one
    floors = json.loads((out / "floors.json").read_text(encoding="utf-8"))
    margins = [f for f in floors["floors"] if f["check"] == "margin"]
    assert floors["passed"] is False and [f["value"] for f in margins] == [0.0] * 4
    assert not any(f["passed"] for f in margins)
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["corpus"]["shuffled"] == str(tiny_cache) and results["reading"] == "printed"
    assert results["err_units"] == "cm" and "centimetre" in (out / "table_6_2.md").read_text(encoding="utf-8")
    assert {fit["dataset"] for fit in results["fits"]} == {"corpus/printed", "shuffled/printed"}


def test_missing_corpus_exits_2_naming_the_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nowhere"
    assert main([str(missing), "-o", str(tmp_path / "out"), "--quick"]) == 2
    assert str(missing) in capsys.readouterr().err


def test_jobs_must_be_positive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
