"""Progress bars: k/N and the EM log-likelihood on a terminal, nothing under --quiet or when piped."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from corpus_files import make_pair

from gesture_model import progress
from gesture_model.corpus_cli import main as corpus_cli
from gesture_model.train_cli import main as train_cli


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def corpus_dir(tmp_path: Path) -> Path:
    root = tmp_path / "corpus"
    for k in range(3):
        make_pair(root, f"take{k}", seconds=6.0, seed=k)
    return root


def test_bars_show_k_of_n_and_the_log_likelihood_on_a_terminal(corpus_dir: Path, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = Terminal()
    monkeypatch.setattr(progress.sys, "stderr", terminal)
    assert corpus_cli(["build", str(corpus_dir), "--jobs", "1"]) == 0
    shown = terminal.getvalue()
    assert "gesture-corpus build" in shown and "3/3" in shown
    terminal.truncate(0)
    assert train_cli([str(corpus_dir), "-o", str(tmp_path / "m.npz"), "--states", "3"]) == 0
    shown = terminal.getvalue()
    assert "gesture-train remapped EM" in shown and "log-likelihood" in shown and "/40" in shown


def test_no_bars_under_quiet_or_when_stderr_is_not_a_terminal(corpus_dir: Path, tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    terminal = Terminal()
    monkeypatch.setattr(progress.sys, "stderr", terminal)
    assert corpus_cli(["build", str(corpus_dir), "--jobs", "1", "--quiet"]) == 0
    assert train_cli([str(corpus_dir), "-o", str(tmp_path / "m.npz"), "--states", "3", "--quiet"]) == 0
    assert terminal.getvalue() == ""
    assert "built take0" not in capsys.readouterr().out  # --quiet build: no per-pair lines either
    monkeypatch.setattr(progress.sys, "stderr", io.StringIO())  # a pipe
    assert train_cli([str(corpus_dir), "-o", str(tmp_path / "m.npz"), "--states", "3"]) == 0
    assert "log-likelihood" not in capsys.readouterr().err
