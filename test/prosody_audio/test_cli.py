"""prosody-extract command line: CSV/JSON output, plot, online mode, bad files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from prosody_audio.cli import CSV_FIELDS, main


@pytest.fixture
def speech_wav(tmp_path: Path) -> Path:
    fs = 16000
    t = np.arange(round(1.2 * fs)) / fs
    env = np.clip(np.sin(2 * np.pi * 2.5 * t), 0, None) ** 2  # three bursts
    x = 0.4 * env * sum(np.sin(2 * np.pi * 130 * h * t) / h for h in range(1, 6))
    path = tmp_path / "speech.wav"
    sf.write(path, x, fs, subtype="PCM_16")
    return path


def test_csv_to_stdout(speech_wav: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(speech_wav)]) == 0
    rows = list(csv.DictReader(capsys.readouterr().out.splitlines()))
    assert len(rows) == 3
    assert tuple(rows[0]) == CSV_FIELDS
    assert abs(float(rows[1]["mean_f0_hz"]) - 130) < 2


def test_json_online_and_plot(speech_wav: Path, tmp_path: Path) -> None:
    out, png = tmp_path / "s.json", tmp_path / "s.png"
    assert main([str(speech_wav), "-o", str(out), "--plot", str(png), "--online"]) == 0
    doc = json.loads(out.read_text())
    assert doc["mode"] == "online" and doc["sample_rate"] == 16000
    assert len(doc["syllables"]) == 3
    assert len(doc["frames"]["times_s"]) == 120
    assert doc["config"]["pitch_floor_hz"] == 75.0
    assert png.stat().st_size > 10000 and png.read_bytes()[:4] == b"\x89PNG"


def test_csv_file(speech_wav: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    assert main([str(speech_wav), "-o", str(out)]) == 0
    assert out.read_text().startswith("index,start_s,end_s,peak_s")


def test_text_file_renamed_wav_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fake = tmp_path / "notes.wav"
    fake.write_text("this is not audio")
    assert main([str(fake)]) == 2
    assert "notes.wav" in capsys.readouterr().err


def test_bad_settings_are_clear_errors(speech_wav: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(speech_wav), "--pitch-ceiling", "50"]) == 2
    assert "pitch_ceiling_hz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(speech_wav), "-o", "out.txt"])
