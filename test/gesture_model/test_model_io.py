"""Model files: npz + JSON metadata round trips, and clear errors for bad files."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gesture_model.model_io import (
    FORMAT_VERSION,
    METADATA_KEY,
    ModelFileError,
    load_model,
    read_metadata,
    save_model,
)
from gesture_model.models import (
    ContinuousCRF,
    DiscreteCRF,
    DiscreteJointHMM,
    DiscreteRemappedHMM,
    GestureModel,
    JointGaussianHMM,
    RemappedGaussianHMM,
)
from gesture_model.models.synthetic_hmm import GroundTruthHMM

SMALL_MODELS: list[GestureModel] = [
    RemappedGaussianHMM(n_states=4, n_iter=10),
    RemappedGaussianHMM(n_states=4, n_iter=10, entropic_prior=True, input_context=2),
    JointGaussianHMM(n_states=4, n_iter=10),
    DiscreteRemappedHMM(n_states=4, n_output_clusters=6, n_input_clusters=8, n_iter=10),
    DiscreteJointHMM(n_states=4, n_output_clusters=6, n_input_clusters=8, n_iter=10),
    DiscreteCRF(n_output_clusters=6, n_input_clusters=8, max_iterations=30),
    ContinuousCRF(n_output_clusters=6, max_iterations=30),
]


@pytest.fixture(scope="module")
def data() -> tuple[list[np.ndarray], list[np.ndarray]]:
    xs, ys, _ = GroundTruthHMM.random(4, seed=0).sample(4, 80, seed=1)
    return xs, ys


@pytest.fixture(scope="module")
def saved_remapped(tmp_path_factory: pytest.TempPathFactory, data: tuple) -> Path:
    model = RemappedGaussianHMM(n_states=4, n_iter=10).fit(*data)
    return save_model(model, tmp_path_factory.mktemp("models") / "remapped.npz", corpus_hash="sha256:abc")


def rewrite(source: Path, target: Path, change: dict[str, np.ndarray | None]) -> Path:
    """Copy a model file, replacing (array) or dropping (None) entries."""
    with np.load(source, allow_pickle=False) as archive:
        arrays = {key: archive[key] for key in archive.files}
    for key, value in change.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    np.savez(target, **arrays)
    return target


def metadata_with(source: Path, **updates: object) -> np.ndarray:
    with np.load(source, allow_pickle=False) as archive:
        meta = json.loads(str(archive[METADATA_KEY]))
    meta.update(updates)
    return np.array(json.dumps(meta))


@pytest.mark.parametrize("model", SMALL_MODELS, ids=lambda m: type(m).__name__)
def test_round_trip_gives_identical_predictions(model: GestureModel, data: tuple, tmp_path: Path) -> None:
    xs, ys = data
    fitted = model.fit(xs, ys)
    path = save_model(fitted, tmp_path / "model", corpus_hash="h", settings={"steps_per_second": 3})
    assert path.suffix == ".npz"
    loaded = load_model(path, expected_class=type(model))
    assert loaded.get_params() == fitted.get_params()
    np.testing.assert_array_equal(loaded.predict(xs[0]), fitted.predict(xs[0]))
    if hasattr(fitted, "transmat_"):
        for mode in ("alpha", "gamma", "alpha_gamma"):
            np.testing.assert_array_equal(loaded.predict(xs[1], mode=mode), fitted.predict(xs[1], mode=mode))


def test_metadata_records_normalisation_settings_and_hash(data: tuple, tmp_path: Path) -> None:
    model = JointGaussianHMM(n_states=3, n_iter=5).fit(*data)
    path = save_model(model, tmp_path / "m.npz", corpus_hash="sha256:1234", settings={"steps_per_second": 3})
    meta = read_metadata(path)
    assert meta.format_version == FORMAT_VERSION
    assert meta.model_class == "JointGaussianHMM"
    assert meta.hyper_parameters["n_states"] == 3
    assert meta.corpus_hash == "sha256:1234"
    assert meta.settings == {"steps_per_second": 3}
    np.testing.assert_allclose(meta.feature_normalisation["input_mean"], model.input_mean_)
    assert meta.output_features == ["T", "V", "D", "A", "C"]


def test_crf_model_bytes_are_stored_as_uint8(data: tuple, tmp_path: Path) -> None:
    model = DiscreteCRF(n_output_clusters=5, n_input_clusters=6, max_iterations=10).fit(*data)
    path = save_model(model, tmp_path / "c")
    with np.load(path, allow_pickle=False) as archive:
        assert archive["crf_model_"].dtype == np.uint8
        assert archive["crf_model_"].size > 100


def test_unfitted_model_cannot_be_saved(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="not fitted"):
        save_model(RemappedGaussianHMM(), tmp_path / "empty.npz")
    assert not (tmp_path / "empty.npz").exists()


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match=r"nothere\.npz: no such file"):
        load_model(tmp_path / "nothere.npz")


def test_garbage_file(tmp_path: Path) -> None:
    path = tmp_path / "garbage.npz"
    path.write_bytes(b"this is not a zip archive" * 10)
    with pytest.raises(ModelFileError, match=r"garbage\.npz: not a readable \.npz archive"):
        load_model(path)


def test_truncated_file(saved_remapped: Path, tmp_path: Path) -> None:
    path = tmp_path / "truncated.npz"
    path.write_bytes(saved_remapped.read_bytes()[: saved_remapped.stat().st_size // 2])
    with pytest.raises(ModelFileError, match=r"truncated\.npz: not a readable \.npz archive"):
        load_model(path)


def test_corrupted_array_bytes(saved_remapped: Path, tmp_path: Path) -> None:
    """Flip bytes inside a stored (uncompressed) member: the zip CRC check catches it."""
    raw = bytearray(saved_remapped.read_bytes())
    with zipfile.ZipFile(saved_remapped) as archive:
        info = archive.getinfo("transmat_.npy")
    start = info.header_offset + 30 + len(info.filename) + 200
    raw[start : start + 16] = bytes(16)
    path = tmp_path / "corrupted.npz"
    path.write_bytes(bytes(raw))
    with pytest.raises(ModelFileError, match="corrupted"):
        load_model(path)


def test_wrong_format_version(saved_remapped: Path, tmp_path: Path) -> None:
    meta = metadata_with(saved_remapped, format_version=99)
    path = rewrite(saved_remapped, tmp_path / "v99.npz", {METADATA_KEY: meta})
    with pytest.raises(ModelFileError, match=f"format version 99, but this software reads version {FORMAT_VERSION}"):
        load_model(path)


def test_wrong_class_requested(saved_remapped: Path) -> None:
    with pytest.raises(ModelFileError, match="holds a RemappedGaussianHMM, expected a JointGaussianHMM"):
        load_model(saved_remapped, expected_class=JointGaussianHMM)


def test_unknown_class(saved_remapped: Path, tmp_path: Path) -> None:
    meta = metadata_with(saved_remapped, model_class="Nope")
    path = rewrite(saved_remapped, tmp_path / "u.npz", {METADATA_KEY: meta})
    with pytest.raises(ModelFileError, match="unknown model class 'Nope'"):
        load_model(path)


def test_missing_metadata(saved_remapped: Path, tmp_path: Path) -> None:
    path = rewrite(saved_remapped, tmp_path / "nometa.npz", {METADATA_KEY: None})
    with pytest.raises(ModelFileError, match="missing the __metadata__ entry"):
        load_model(path)


def test_invalid_metadata_json(saved_remapped: Path, tmp_path: Path) -> None:
    path = rewrite(saved_remapped, tmp_path / "badjson.npz", {METADATA_KEY: np.array("{not json")})
    with pytest.raises(ModelFileError, match="metadata is not valid JSON"):
        load_model(path)


def test_missing_array(saved_remapped: Path, tmp_path: Path) -> None:
    path = rewrite(saved_remapped, tmp_path / "missing.npz", {"input_covars_": None})
    with pytest.raises(ModelFileError, match=r"missing\.npz: missing arrays \['input_covars_'\]"):
        load_model(path)


def test_wrong_shape(saved_remapped: Path, tmp_path: Path) -> None:
    path = rewrite(saved_remapped, tmp_path / "shape.npz", {"transmat_": np.full((3, 3), 1 / 3)})
    with pytest.raises(ModelFileError, match=r"array transmat_ has shape \(3, 3\), expected \(4, 4\)"):
        load_model(path)


def test_hyper_parameters_inconsistent_with_arrays(saved_remapped: Path, tmp_path: Path) -> None:
    meta = metadata_with(saved_remapped)
    params = json.loads(str(meta))
    params["hyper_parameters"]["n_states"] = 5
    path = rewrite(saved_remapped, tmp_path / "n5.npz", {METADATA_KEY: np.array(json.dumps(params))})
    with pytest.raises(ModelFileError, match=r"startprob_ has shape \(4,\), expected \(5,\)"):
        load_model(path)


def test_unknown_hyper_parameter(saved_remapped: Path, tmp_path: Path) -> None:
    params = json.loads(str(metadata_with(saved_remapped)))
    params["hyper_parameters"]["warp_factor"] = 9
    path = rewrite(saved_remapped, tmp_path / "hp.npz", {METADATA_KEY: np.array(json.dumps(params))})
    with pytest.raises(ModelFileError, match="hyper-parameters do not fit RemappedGaussianHMM"):
        load_model(path)


def test_nan_in_array(saved_remapped: Path, tmp_path: Path) -> None:
    with np.load(saved_remapped) as archive:
        means = archive["input_means_"].copy()
    means[0, 0] = np.nan
    path = rewrite(saved_remapped, tmp_path / "nan.npz", {"input_means_": means})
    with pytest.raises(ModelFileError, match="input_means_ contains NaN"):
        load_model(path)


def test_unnormalised_transitions(saved_remapped: Path, tmp_path: Path) -> None:
    path = rewrite(saved_remapped, tmp_path / "t.npz", {"transmat_": np.full((4, 4), 0.5)})
    with pytest.raises(ModelFileError, match="transmat_ is not a probability table"):
        load_model(path)


def test_indefinite_covariance(saved_remapped: Path, tmp_path: Path) -> None:
    path = rewrite(saved_remapped, tmp_path / "cov.npz", {"input_covars_": -np.broadcast_to(np.eye(9), (4, 9, 9))})
    with pytest.raises(ModelFileError, match="not positive definite"):
        load_model(path)


def test_broken_crf_bytes(data: tuple, tmp_path: Path) -> None:
    source = save_model(ContinuousCRF(n_output_clusters=5, max_iterations=5).fit(*data), tmp_path / "crf.npz")
    path = rewrite(source, tmp_path / "crf_broken.npz", {"crf_model_": np.frombuffer(b"nonsense" * 8, np.uint8)})
    with pytest.raises(ModelFileError, match=r"crf_broken\.npz: arrays are inconsistent: crf_model_ is not a valid"):
        load_model(path)


def test_files_are_never_pickled(saved_remapped: Path) -> None:
    with np.load(saved_remapped, allow_pickle=False) as archive:
        assert all(archive[key].dtype != object for key in archive.files)
