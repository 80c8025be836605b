"""Plots of the chapter-6 evaluation: synthesised against ground-truth motion-parameter series, CrossCorr bars.

Matplotlib with the Agg backend (no display needed); PNG files. The series are drawn in the corpus's own
units (T in seconds, V, D, A, C as natural logs of SI quantities, section 3.3) on the 3 steps/s grid.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
PARAMETER_AXES: tuple[str, ...] = ("T [s]", "V [log m/s]", "D [log m]", "A [log m/s²]", "C [log m²/s³]")



def _save(figure: Any, path: str | Path) -> Path:
    """Lay out, write (creating the folder) and close a figure; the path written."""
    figure.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=90)
    plt.close(figure)
    return out

def plot_series(ground_truth: FloatArray, synthesized: FloatArray, path: str | Path, title: str,
                steps_per_second: float = 3.0, baseline: FloatArray | None = None,
                baseline_label: str = "constant mean", cross_corr: Sequence[float] | None = None) -> Path:
    """Five stacked panels (T, V, D, A, C): ground truth and synthesis of one test sequence (T, 5) each.

    ``baseline`` (T, 5), e.g. the constant-mean control, is drawn dashed; ``cross_corr`` (5,) goes in the
    panel titles.
    """
    g = np.asarray(ground_truth, dtype=float)
    s = np.asarray(synthesized, dtype=float)
    if g.shape != s.shape or g.ndim != 2 or g.shape[1] != len(PARAMETER_AXES):
        raise ValueError(f"plot_series: expected two (T, 5) arrays of equal shape, got {g.shape} and {s.shape}")
    times = np.arange(g.shape[0]) / steps_per_second
    figure, axes = plt.subplots(len(PARAMETER_AXES), 1, figsize=(11, 9), sharex=True)
    for p, axis in enumerate(axes):
        axis.plot(times, g[:, p], color="black", linewidth=1.2, label="ground truth")
        axis.plot(times, s[:, p], color="tab:red", linewidth=1.0, label="synthesised")
        if baseline is not None:
            axis.plot(times, np.asarray(baseline)[:, p], color="tab:gray", linestyle="--", linewidth=0.8,
                      label=baseline_label)
        axis.set_ylabel(PARAMETER_AXES[p])
        if cross_corr is not None:
            axis.set_title(f"CrossCorr {cross_corr[p]:.2f} (whole test split)", fontsize=8, loc="right")
    axes[0].legend(loc="upper left", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [s] (3 steps per second)")
    figure.suptitle(title, fontsize=10)
    return _save(figure, path)


def plot_cross_corr_bars(values: Mapping[str, Sequence[float]], path: str | Path, title: str,
                         parameters: Sequence[str] = ("T", "V", "D", "A", "C")) -> Path:
    """Grouped bars: CrossCorr per parameter for each named row (models and controls side by side)."""
    names = list(values)
    if not names:
        raise ValueError("plot_cross_corr_bars: no rows to plot")
    width = 0.8 / len(names)
    positions = np.arange(len(parameters))
    figure, axis = plt.subplots(figsize=(11, 5.5))
    for k, name in enumerate(names):
        row = np.asarray(values[name], dtype=float)
        if row.shape != (len(parameters),):
            raise ValueError(f"plot_cross_corr_bars: row {name!r} has shape {row.shape}, expected ({len(parameters)},)")
        axis.bar(positions + (k - (len(names) - 1) / 2) * width, row, width, label=name)
    axis.axhline(0.0, color="black", linewidth=0.6)
    axis.set_xticks(positions, list(parameters))
    axis.set_ylabel("CrossCorr")
    axis.set_title(title, fontsize=10)
    # below the axes, so no bar is hidden
    axis.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.08))
    return _save(figure, path)
