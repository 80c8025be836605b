"""Model files: any fitted gesture model as one ``.npz`` with a JSON metadata entry.

Layout: every fitted array of the model under its attribute name (``transmat_``,
``input_covars_``, ``crf_model_`` — crfsuite's own model file as uint8 bytes, ...), plus
``__metadata__``, a 0-d unicode array holding JSON::

    {"format_version": 1, "model_class": "RemappedGaussianHMM",
     "hyper_parameters": {...get_params()...},
     "feature_normalisation": {"input_mean": [...], "input_scale": [...],
                               "output_mean": [...], "output_scale": [...]},
     "input_features": ["F0", "dF0_dt", "intensity"], "output_features": ["T", "V", "D", "A", "C"],
     "settings": {...caller's, e.g. steps_per_second...}, "corpus_hash": "...", "created_utc": "..."}

Files are written and read with ``allow_pickle=False`` only. Loading checks, in order: the file
opens as a zip of arrays (else: corrupted or truncated), the metadata parses, the format version
is this one, the class is known (and is the one asked for), the hyper-parameters fit the class,
every expected array is present with the shape the hyper-parameters imply, float arrays are
finite, probability tables are normalised. Every failure is a :class:`ModelFileError` naming
the file and the problem.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from gesture_model.features import INPUT_FEATURES, OUTPUT_FEATURES
from gesture_model.models.base import GestureModel
from gesture_model.models.crf import ContinuousCRF, DiscreteCRF
from gesture_model.models.discrete_hmm import DiscreteJointHMM, DiscreteRemappedHMM
from gesture_model.models.joint_hmm import JointGaussianHMM
from gesture_model.models.remapped_hmm import RemappedGaussianHMM

FORMAT_VERSION = 1
METADATA_KEY = "__metadata__"
MODEL_CLASSES: dict[str, type[GestureModel]] = {
    cls.__name__: cls
    for cls in (
        RemappedGaussianHMM,
        JointGaussianHMM,
        DiscreteRemappedHMM,
        DiscreteJointHMM,
        DiscreteCRF,
        ContinuousCRF,
    )
}
# probability tables whose last axis must sum to one
_DISTRIBUTIONS = ("startprob_", "transmat_", "output_emission_", "input_emission_")

ModelT = TypeVar("ModelT", bound=GestureModel)


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the problem."""

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        super().__init__(f"model file {os.fspath(path)}: {problem}")
        self.path = Path(path)
        self.problem = problem


@dataclass(frozen=True)
class ModelMetadata:
    """The JSON metadata of a model file."""

    format_version: int
    model_class: str
    hyper_parameters: dict[str, Any]
    feature_normalisation: dict[str, list[float]]
    input_features: list[str]
    output_features: list[str]
    settings: dict[str, Any]
    corpus_hash: str | None
    created_utc: str


def save_model(
    model: GestureModel,
    path: str | os.PathLike[str],
    *,
    corpus_hash: str | None = None,
    settings: Mapping[str, Any] | None = None,
) -> Path:
    """Write a fitted model to ``path`` (.npz appended if missing) atomically; returns the path."""
    name = type(model).__name__
    if name not in MODEL_CLASSES:
        raise TypeError(f"save_model: unsupported model class {name}; known: {sorted(MODEL_CLASSES)}")
    target = Path(path)
    if target.suffix != ".npz":
        target = target.with_name(target.name + ".npz")
    arrays = model.fitted_arrays()
    metadata = {
        "format_version": FORMAT_VERSION,
        "model_class": name,
        "hyper_parameters": model.get_params(deep=False),
        "feature_normalisation": {
            "input_mean": arrays["input_mean_"].tolist(),
            "input_scale": arrays["input_scale_"].tolist(),
            "output_mean": arrays["output_mean_"].tolist(),
            "output_scale": arrays["output_scale_"].tolist(),
        },
        "input_features": list(INPUT_FEATURES),
        "output_features": list(OUTPUT_FEATURES),
        "settings": dict(settings or {}),
        "corpus_hash": corpus_hash,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    try:
        text = json.dumps(metadata, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise ValueError(f"save_model: metadata (hyper-parameters or settings) is not plain JSON: {error}") from error
    for key, value in arrays.items():
        if value.dtype == object:
            raise TypeError(f"save_model: array {key} has dtype object, which cannot be stored without pickle")
    target.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=target.parent)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            np.savez(handle, allow_pickle=False, **{METADATA_KEY: np.array(text)}, **arrays)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target


def _read_arrays(path: Path) -> dict[str, NDArray[Any]]:
    if not path.is_file():
        raise ModelFileError(path, "no such file")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {key: np.asarray(archive[key]) for key in archive.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as error:
        raise ModelFileError(path, f"not a readable .npz archive (corrupted or truncated?): {error}") from error


def _parse_metadata(path: Path, arrays: Mapping[str, NDArray[Any]]) -> ModelMetadata:
    if METADATA_KEY not in arrays:
        raise ModelFileError(path, f"missing the {METADATA_KEY} entry: not a gesture model file")
    raw = arrays[METADATA_KEY]
    if raw.dtype.kind != "U" or raw.ndim != 0:
        raise ModelFileError(path, f"{METADATA_KEY} must be a JSON string, got dtype {raw.dtype} shape {raw.shape}")
    try:
        data = json.loads(str(raw))
    except json.JSONDecodeError as error:
        raise ModelFileError(path, f"metadata is not valid JSON: {error}") from error
    if not isinstance(data, dict):
        raise ModelFileError(path, "metadata must be a JSON object")
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise ModelFileError(path, f"format version {version!r}, but this software reads version {FORMAT_VERSION}")
    required = ("model_class", "hyper_parameters", "feature_normalisation", "input_features", "output_features")
    missing = [key for key in required if key not in data]
    if missing:
        raise ModelFileError(path, f"metadata lacks {missing}")
    if not isinstance(data["hyper_parameters"], dict):
        raise ModelFileError(path, "metadata hyper_parameters must be an object")
    if list(data["input_features"]) != list(INPUT_FEATURES) or list(data["output_features"]) != list(OUTPUT_FEATURES):
        raise ModelFileError(
            path,
            f"features {data['input_features']} -> {data['output_features']} differ from this software's "
            f"{list(INPUT_FEATURES)} -> {list(OUTPUT_FEATURES)}",
        )
    return ModelMetadata(
        format_version=int(version),
        model_class=str(data["model_class"]),
        hyper_parameters=dict(data["hyper_parameters"]),
        feature_normalisation=dict(data["feature_normalisation"]),
        input_features=list(data["input_features"]),
        output_features=list(data["output_features"]),
        settings=dict(data.get("settings") or {}),
        corpus_hash=data.get("corpus_hash"),
        created_utc=str(data.get("created_utc", "")),
    )


def read_metadata(path: str | os.PathLike[str]) -> ModelMetadata:
    """The metadata of a model file (validated as far as the format version)."""
    file = Path(path)
    return _parse_metadata(file, _read_arrays(file))


def _check_arrays(path: Path, model: GestureModel, arrays: Mapping[str, NDArray[Any]]) -> None:
    expected = model.expected_array_shapes()
    present = set(arrays) - {METADATA_KEY}
    missing = sorted(set(expected) - present)
    if missing:
        raise ModelFileError(path, f"missing arrays {missing}")
    unexpected = sorted(present - set(expected))
    if unexpected:
        raise ModelFileError(path, f"unexpected arrays {unexpected} for {type(model).__name__}")
    for name, shape in expected.items():
        value = arrays[name]
        if value.ndim != len(shape) or any(e >= 0 and e != g for e, g in zip(shape, value.shape, strict=True)):
            wanted = tuple("any" if e < 0 else e for e in shape)
            raise ModelFileError(path, f"array {name} has shape {value.shape}, expected {wanted}")
        if name == "crf_model_":
            if value.dtype != np.uint8:
                raise ModelFileError(path, f"array {name} must be uint8 bytes, got {value.dtype}")
            continue
        if value.dtype.kind != "f":
            raise ModelFileError(path, f"array {name} must be floating point, got {value.dtype}")
        if not np.all(np.isfinite(value)):
            raise ModelFileError(path, f"array {name} contains NaN or infinite values")
    for name in _DISTRIBUTIONS:
        if name in arrays:
            value = arrays[name]
            if np.any(value < 0) or not np.allclose(value.sum(axis=-1), 1.0, atol=1e-6):
                raise ModelFileError(
                    path, f"array {name} is not a probability table (negative entries or rows not summing to 1)"
                )
    scales = [arrays[name] for name in ("input_scale_", "output_scale_")]
    if any(np.any(scale <= 0) for scale in scales):
        raise ModelFileError(path, "feature normalisation scales must be positive")


def load_model(path: str | os.PathLike[str], expected_class: type[ModelT] | None = None) -> GestureModel:
    """Load and validate a model file; ``expected_class`` rejects files holding another model."""
    file = Path(path)
    arrays = _read_arrays(file)
    metadata = _parse_metadata(file, arrays)
    cls = MODEL_CLASSES.get(metadata.model_class)
    if cls is None:
        raise ModelFileError(file, f"unknown model class {metadata.model_class!r}; known: {sorted(MODEL_CLASSES)}")
    if expected_class is not None and cls is not expected_class:
        raise ModelFileError(file, f"holds a {metadata.model_class}, expected a {expected_class.__name__}")
    try:
        model = cls(**metadata.hyper_parameters)
    except TypeError as error:
        raise ModelFileError(file, f"hyper-parameters do not fit {metadata.model_class}: {error}") from error
    try:
        _check_arrays(file, model, arrays)
    except ValueError as error:
        if isinstance(error, ModelFileError):
            raise
        raise ModelFileError(file, str(error)) from error
    try:
        model.restore_arrays({name: arrays[name] for name in model.expected_array_shapes()})
    except (ValueError, np.linalg.LinAlgError) as error:
        raise ModelFileError(file, f"arrays are inconsistent: {error}") from error
    return model
