"""Model and library on one scale: compare their parameter distributions; match horizons by quantiles.

The planner's parameter cost (report section 7.2) compares the horizon's predicted y = (T, V, D, A, C)
with each segment's. When the model was trained on other motion than the library was built from (another
person, another skeleton, the synthetic character), the two can sit on different scales: a model predicting
log velocities around -0.3 against a library whose median is -1.3 makes selection lean on the library's
few fastest segments. Both sides store a quantile summary
(:mod:`gesture_motion.parameter_distribution`): the model file its online predictions' on the training
split (``settings.parameter_quantiles.predicted``, written by ``gesture-train``), the library its
segments' weighted by duration (``metadata["parameter_quantiles_by_time"]``).

* :func:`compare_distributions` says, per parameter, how much of the model's central 90 % lies inside the
  library's central 90 %, and where the model's median falls in the library's distribution;
  :func:`scale_warnings` turns a poor overlap into a message for the planner to log at start.
* :class:`QuantileMatcher` maps a value x of the model's distribution to the library's by its quantile,
  x -> Q_library(F_model(x)), piecewise linear between the stored quantiles and shifted with slope 1
  beyond the outermost ones; the horizon's standard deviations are scaled by the map's local slope.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gesture_motion.parameter_distribution import PARAMETER_NAMES, ParameterDistribution
from motion_planner.segment_library import SegmentLibrary

#: the model file's JSON entry (gesture_model.model_io.METADATA_KEY)
MODEL_METADATA_KEY = "__metadata__"
#: below this share of the model's central 90 % inside the library's, the planner warns
MIN_OVERLAP = 0.5
MATCHING_MODES: tuple[str, ...] = ("off", "quantile")


class ScaleMatchingError(ValueError):
    """A model file or library lacks what scale matching needs (the message names the file and field)."""


def read_model_distribution(path: str | Path, which: str = "predicted") -> ParameterDistribution | None:
    """The parameter distribution a model file stores (``settings.parameter_quantiles[which]``), or None
    when the file has none (trained before models stored it). Reads the JSON only, not the model."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            if MODEL_METADATA_KEY not in archive.files:
                raise ScaleMatchingError(f"model file {path}: no {MODEL_METADATA_KEY} entry: not a gesture model file")
            metadata = json.loads(str(archive[MODEL_METADATA_KEY]))
    except FileNotFoundError:
        raise ScaleMatchingError(f"model file {path}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ScaleMatchingError(f"model file {path}: not a readable .npz model ({error})") from None
    summary = (metadata.get("settings") or {}).get("parameter_quantiles") if isinstance(metadata, dict) else None
    if summary is None:
        return None
    if not isinstance(summary, dict) or which not in summary:
        raise ScaleMatchingError(f"model file {path}: settings.parameter_quantiles has no {which!r} entry")
    try:
        return ParameterDistribution.from_dict(summary[which],
                                               f"model file {path}: settings.parameter_quantiles.{which}")
    except ValueError as error:
        raise ScaleMatchingError(str(error)) from None


def library_distribution(library: SegmentLibrary) -> ParameterDistribution:
    """The library's duration-weighted distribution (from its metadata, else computed from its segments)."""
    summary = library.metadata.get("parameter_quantiles_by_time")
    if summary is None:
        summary = library.parameter_summaries()["parameter_quantiles_by_time"]
    try:
        return ParameterDistribution.from_dict(summary, "library metadata.parameter_quantiles_by_time")
    except ValueError as error:
        raise ScaleMatchingError(str(error)) from None


@dataclass(frozen=True)
class ParameterOverlap:
    """How one parameter's model distribution sits in the library's."""

    name: str
    #: the model's and the library's 5 %-95 % ranges
    model_range: tuple[float, float]
    library_range: tuple[float, float]
    #: share of the model's range inside the library's (0: disjoint, 1: contained)
    overlap: float
    #: the library's quantile level at the model's median (0.5: same median)
    median_level: float


def _level_of(value: float, distribution: ParameterDistribution, k: int) -> float:
    q = distribution.quantiles[:, k]
    if value <= q[0]:
        return float(distribution.levels[0]) if value == q[0] else 0.0
    if value >= q[-1]:
        return float(distribution.levels[-1]) if value == q[-1] else 1.0
    return float(np.interp(value, _increasing(q), distribution.levels))


def compare_distributions(model: ParameterDistribution, library: ParameterDistribution) -> list[ParameterOverlap]:
    """Per parameter: ranges (5 %-95 %), overlap share and the library level of the model's median."""
    low_m, high_m, median_m = model.at(0.05), model.at(0.95), model.at(0.5)
    low_l, high_l = library.at(0.05), library.at(0.95)
    out = []
    for k, name in enumerate(PARAMETER_NAMES):
        width = high_m[k] - low_m[k]
        inside = max(0.0, min(high_m[k], high_l[k]) - max(low_m[k], low_l[k]))
        if width > 1e-12:
            share = inside / width
        else:  # a point: inside or not
            share = float(low_l[k] <= low_m[k] <= high_l[k])
        out.append(ParameterOverlap(name, (float(low_m[k]), float(high_m[k])), (float(low_l[k]), float(high_l[k])),
                                    float(min(1.0, share)), _level_of(float(median_m[k]), library, k)))
    return out


def scale_warnings(overlaps: list[ParameterOverlap], min_overlap: float = MIN_OVERLAP) -> list[str]:
    """A message per parameter whose model range lies mostly outside the library's, or whose median falls
    outside the library's 5 %-95 %."""
    messages = []
    for item in overlaps:
        if item.overlap < min_overlap or not 0.05 <= item.median_level <= 0.95:
            messages.append(
                f"{item.name}: the model predicts {item.model_range[0]:.2f}..{item.model_range[1]:.2f} (5-95 %), the "
                f"library offers {item.library_range[0]:.2f}..{item.library_range[1]:.2f}; {item.overlap:.0%} overlap, "
                f"the model's median at the library's {item.median_level:.0%} level")
    return messages


def _increasing(values: np.ndarray) -> np.ndarray:
    """``values`` made strictly increasing by the smallest steps (quantiles of a discrete T repeat)."""
    out = np.array(values, dtype=float)
    for k in range(1, len(out)):
        out[k] = max(out[k], out[k - 1] + 1e-9)
    return out


class QuantileMatcher:
    """x -> Q_target(F_source(x)) per parameter (see the module docstring).

    ``fit(source, target)`` with two :class:`ParameterDistribution`; learned ``levels_`` (L,),
    ``source_quantiles_`` and ``target_quantiles_`` (L, 5), both at the source's levels.
    """

    def fit(self, source: ParameterDistribution, target: ParameterDistribution) -> QuantileMatcher:
        self.levels_ = np.asarray(source.levels, dtype=float)
        self.source_quantiles_ = np.stack([_increasing(source.quantiles[:, k]) for k in range(len(PARAMETER_NAMES))],
                                          axis=1)
        self.target_quantiles_ = np.stack([target.at(float(q)) for q in self.levels_])
        return self

    def transform(self, values: np.ndarray) -> np.ndarray:
        """(..., 5) values of the source scale on the target's."""
        x = np.asarray(values, dtype=float)
        out = np.empty_like(x)
        for k in range(len(PARAMETER_NAMES)):
            src, dst = self.source_quantiles_[:, k], self.target_quantiles_[:, k]
            column = x[..., k]
            mapped = np.interp(column, src, dst)
            # beyond the outermost quantiles: keep the distance to them (slope 1)
            mapped = np.where(column < src[0], dst[0] + (column - src[0]), mapped)
            out[..., k] = np.where(column > src[-1], dst[-1] + (column - src[-1]), mapped)
        return out

    def slope(self, values: np.ndarray) -> np.ndarray:
        """(..., 5) local slope of :meth:`transform` at ``values`` (1 beyond the outermost quantiles)."""
        x = np.asarray(values, dtype=float)
        out = np.ones_like(x)
        for k in range(len(PARAMETER_NAMES)):
            src, dst = self.source_quantiles_[:, k], self.target_quantiles_[:, k]
            slopes = np.diff(dst) / np.diff(src)
            piece = np.clip(np.searchsorted(src, x[..., k], side="right") - 1, 0, len(slopes) - 1)
            inside = (x[..., k] >= src[0]) & (x[..., k] <= src[-1])
            out[..., k] = np.where(inside, slopes[piece], 1.0)
        return out

    def match_horizon(self, means: np.ndarray, stddevs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A horizon's (S, 5) means on the target scale, and its standard deviations scaled by the local slope."""
        return self.transform(means), np.asarray(stddevs, dtype=float) * self.slope(means)


@dataclass(frozen=True)
class ScaleCheck:
    """What the planner does about scale at start: the matcher (None: horizons pass unchanged) and the
    lines to log (``warnings`` as warnings, ``info`` as information)."""

    matcher: QuantileMatcher | None
    warnings: tuple[str, ...]
    info: tuple[str, ...]


def check_scale(library: SegmentLibrary, model_path: str | Path | None, mode: str = "off") -> ScaleCheck:
    """Compare the model file's predicted distribution with the library's and build the matcher ``mode`` asks
    for ("off" or "quantile"); :class:`ScaleMatchingError` when matching is asked but impossible."""
    if mode not in MATCHING_MODES:
        raise ScaleMatchingError(f"horizon_scale_matching: expected one of {list(MATCHING_MODES)}, got {mode!r}")
    if not model_path:
        if mode == "quantile":
            raise ScaleMatchingError("horizon_scale_matching 'quantile' needs model_path: the model file whose "
                                     "parameter distribution is matched to the library's")
        return ScaleCheck(None, (), ())
    model = read_model_distribution(model_path)
    if model is None:
        text = (f"model file {model_path} stores no parameter distribution (settings.parameter_quantiles; "
                "models trained before gesture-train wrote it): retrain to compare it with the library")
        if mode == "quantile":
            raise ScaleMatchingError(text)
        return ScaleCheck(None, (text,), ())
    library_side = library_distribution(library)
    overlaps = compare_distributions(model, library_side)
    warnings = tuple(f"model and library scales differ: {line}" for line in scale_warnings(overlaps))
    medians = ", ".join(f"{o.name} {model.at(0.5)[k]:.2f}/{library_side.at(0.5)[k]:.2f}"
                        for k, o in enumerate(overlaps))
    info = [f"parameter medians, model/library: {medians}"]
    matcher = None
    if mode == "quantile":
        matcher = QuantileMatcher().fit(model, library_side)
        info.append("horizons are quantile-matched to the library's distribution (horizon_scale_matching: quantile)")
    elif warnings:
        info.append("set horizon_scale_matching: quantile to map the model's horizons onto the library's scale")
    return ScaleCheck(matcher, warnings, tuple(info))


def describe(summary: dict[str, Any] | ParameterDistribution) -> str:
    """A plain table of a quantile summary: one row per parameter."""
    distribution = summary if isinstance(summary, ParameterDistribution) else ParameterDistribution.from_dict(summary)
    header = f"{'parameter':<18} " + " ".join(f"{f'q{round(100 * q)}':>7}" for q in distribution.levels)
    rows = [f"{name:<18} " + " ".join(f"{v:7.2f}" for v in distribution.quantiles[:, k])
            for k, name in enumerate(PARAMETER_NAMES)]
    return "\n".join([header, *rows])
