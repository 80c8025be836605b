"""A readable picture of a prosody analysis: waveform, F0, intensity and syllables on one time axis."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from prosody_audio.stream import FrameBlock, Syllable


def plot_prosody(samples: np.ndarray, sample_rate: int, frames: FrameBlock, syllables: Sequence[Syllable],
                 path: str | Path, title: str = "", marks_s: Sequence[float] = ()) -> Path:
    """Write a PNG with three panels sharing the time axis; returns the path.

    Syllables are shaded alternately, boundaries are dashed lines and peaks are dots on the intensity curve.
    `marks_s` (e.g. reference vowel centres) are drawn as ticks on the intensity panel.
    """
    path = Path(path)
    x = np.asarray(samples, dtype=np.float64)
    t_audio = np.arange(x.size) / sample_rate
    fig, axes = plt.subplots(3, 1, figsize=(12, 7), sharex=True, gridspec_kw={"height_ratios": [1, 1.2, 1.2]})
    ax_wave, ax_f0, ax_int = axes
    step = max(1, x.size // 20000)  # enough points for the eye, few enough to draw quickly
    ax_wave.plot(t_audio[::step], x[::step], color="0.3", linewidth=0.5)
    ax_wave.set_ylabel("waveform")
    ax_f0.plot(frames.times_s, frames.f0_hz, ".", color="tab:blue", markersize=3)
    ax_f0.set_ylabel("F0 (Hz)")
    voiced_f0 = frames.f0_hz[np.isfinite(frames.f0_hz)]
    if voiced_f0.size:
        ax_f0.set_ylim(0.8 * voiced_f0.min(), 1.2 * voiced_f0.max())
    level = np.where(frames.intensity_db > -100, frames.intensity_db, np.nan)
    ax_int.plot(frames.times_s, level, color="tab:red", linewidth=1)
    ax_int.set_ylabel("intensity (dB)")
    ax_int.set_xlabel("time (s)")
    for i, syl in enumerate(syllables):
        for ax in axes:
            ax.axvspan(syl.start_s, syl.end_s, color="tab:green" if i % 2 else "tab:olive", alpha=0.12, lw=0)
            ax.axvline(syl.start_s, color="tab:green", linestyle="--", linewidth=0.7)
            ax.axvline(syl.end_s, color="tab:green", linestyle="--", linewidth=0.7)
        peak_level = np.interp(syl.peak_s, frames.times_s, frames.intensity_db) if len(frames) else np.nan
        ax_int.plot([syl.peak_s], [peak_level], "o", color="black", markersize=4)
        if np.isfinite(syl.mean_f0_hz):
            ax_f0.hlines(syl.mean_f0_hz, syl.start_s, syl.end_s, color="tab:orange", linewidth=2)
    for m in marks_s:
        ax_int.axvline(m, ymin=0.0, ymax=0.12, color="tab:purple", linewidth=2)
    fig.suptitle(title or f"{len(syllables)} syllables")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
