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
    assert "SYNTHETIC" in summary and "centimetre" in summary and "QUICK" in summary
    assert "pairs of CORPUS shuffled" in summary

    floors = json.loads((out / "floors.json").read_text(encoding="utf-8"))
    assert floors["applies_to_this_corpus"] is False  # quick sizes and a 1.5-minute corpus
    assert set(floors["remapped_alpha_cross_corr"]) == {"V", "D", "A", "C"}
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["quick"] is True and results["corpus"]["synthetic"] is True
    assert results["corpus"]["generator"]["coupling"] == 0.8
    for name in ("series_best.png", "series_remapped_alpha.png", "cross_corr_bars.png"):
        data = (out / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.slow
def test_shuffled_corpus_option_and_single_reading(tiny_cache: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "eval"
    code = main([str(tiny_cache), "-o", str(out), "--quick", "--jobs", "1", "--shuffled-corpus", str(tiny_cache),
                 "--reading", "magnitude", "--no-compare-readings"])
    assert code == 0
    assert "without --shuffle-pairs" in capsys.readouterr().err  # the corpus given is not a shuffled one
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert results["corpus"]["shuffled"] == str(tiny_cache) and results["reading"] == "magnitude"
    assert {fit["dataset"] for fit in results["fits"]} == {"corpus/magnitude", "shuffled/magnitude"}


def test_missing_corpus_exits_2_naming_the_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nowhere"
    assert main([str(missing), "-o", str(tmp_path / "out"), "--quick"]) == 2
    assert str(missing) in capsys.readouterr().err


def test_jobs_must_be_positive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
