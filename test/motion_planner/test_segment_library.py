"""The segment library built from real BVH (GENEA 2023 samples) and from arrays; npz storage."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gesture_motion.bvh import read_bvh
from gesture_motion.motion_parameters import motion_parameters_of
from gesture_motion.skeleton import load_skeleton_map
from motion_planner.segment_library import (
    LibraryFormatError,
    SegmentLibrary,
    Take,
    build_library_from_bvh,
    heading_rotation,
)


def test_genea_library_has_the_frames_parameters_and_links_of_each_segment(genea_library: SegmentLibrary,
                                                                           genea_paths: list[Path]) -> None:
    lib = genea_library
    motion = read_bvh(genea_paths[0])
    segments, params = motion_parameters_of(motion, load_skeleton_map("genea2023"), reading="magnitude")
    assert lib.n_segments == len(segments) >= 20
    # the parameters are gesture_model's section-3.3 values of the same segments
    assert np.allclose(lib.parameters, np.stack([p.as_array() for p in params]))
    # a segment plays up to the next one's first frame; the take's last segment ends on the last frame
    assert np.allclose(lib.duration_s[:-1], [s.n_frames * s.frame_time for s in segments[:-1]])
    assert lib.duration_s[-1] == pytest.approx((segments[-1].n_frames - 1) * segments[-1].frame_time)
    assert lib.preceding[0] == -1 and lib.following[-1] == -1
    assert np.array_equal(lib.following[:-1], np.arange(1, lib.n_segments))
    assert np.array_equal(lib.preceding[1:], np.arange(lib.n_segments - 1))
    assert len(lib.joint_names) == 15 and lib.joint_names[0] == "pelvis"
    # every segment starts facing forward (pelvis yaw removed)
    for i in range(lib.n_segments):
        yaw = heading_rotation(lib.segment_world(i)[0, 0]).magnitude()
        assert yaw < 1e-6
    # consecutive segments of a take join: the last stored frame of one is the first of the next (same local pose)
    a, b = lib.segment_local(3)[-1], lib.segment_local(4)[0]
    rel = Rotation.from_quat(a[1:]) * Rotation.from_quat(b[1:]).inv()
    assert np.all(rel.magnitude() < 1e-6)


def test_library_from_another_skeleton(mocap_dir: Path) -> None:
    path = mocap_dir / "mocapbank_sample.bvh"
    if not path.is_file():
        pytest.skip("mocapbank sample absent")
    lib = build_library_from_bvh([path])  # skeleton map detected
    assert lib.n_segments >= 5
    assert np.all(np.isfinite(lib.parameters))


def test_save_and_load_round_trip(genea_library: SegmentLibrary, tmp_path: Path) -> None:
    path = genea_library.save(tmp_path / "library.npz")
    loaded = SegmentLibrary.load(path)
    assert loaded.joint_names == genea_library.joint_names
    assert loaded.take_names == genea_library.take_names
    for name in SegmentLibrary._ARRAYS:
        assert np.array_equal(getattr(loaded, name), getattr(genea_library, name)), name


def test_bad_library_files_fail_with_the_file_and_the_problem(genea_library: SegmentLibrary,
                                                              tmp_path: Path) -> None:
    text = tmp_path / "not_npz.npz"
    text.write_text("hello")
    with pytest.raises(LibraryFormatError, match=r"not_npz\.npz"):
        SegmentLibrary.load(text)
    with pytest.raises(LibraryFormatError, match="no such library file"):
        SegmentLibrary.load(tmp_path / "missing.npz")
    good = genea_library.save(tmp_path / "good.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(LibraryFormatError, match=r"truncated\.npz"):
        SegmentLibrary.load(truncated)
    with np.load(good) as data:
        contents = {k: data[k] for k in data.files}
    meta = json.loads(str(contents["metadata"]))
    meta["format_version"] = 99
    np.savez(tmp_path / "future.npz", **{**contents, "metadata": np.array(json.dumps(meta))})
    with pytest.raises(LibraryFormatError, match="format_version: expected 1, got 99"):
        SegmentLibrary.load(tmp_path / "future.npz")
    np.savez(tmp_path / "no_params.npz", **{k: v for k, v in contents.items() if k != "parameters"})
    with pytest.raises(LibraryFormatError, match="parameters"):
        SegmentLibrary.load(tmp_path / "no_params.npz")


def test_takes_are_checked_before_building() -> None:
    joints = ("pelvis", "abdomen")
    local = np.tile([0.0, 0.0, 0.0, 1.0], (10, 2, 1))
    good = Take("a", 1 / 30, joints, local, np.zeros((10, 6)), np.array([0, 5, 10]), np.zeros((2, 5)))
    assert SegmentLibrary.from_takes([good]).n_segments == 2
    with pytest.raises(LibraryFormatError, match="segment_edges"):
        SegmentLibrary.from_takes([Take("b", 1 / 30, joints, local, np.zeros((10, 6)), np.array([0, 5, 9]),
                                        np.zeros((2, 5)))])
    with pytest.raises(LibraryFormatError, match="frame time"):
        SegmentLibrary.from_takes([good, Take("c", 1 / 60, joints, local, np.zeros((10, 6)), np.array([0, 10]),
                                              np.zeros((1, 5)))])
    with pytest.raises(LibraryFormatError, match="not a report joint"):
        SegmentLibrary.from_takes([Take("d", 1 / 30, ("pelvis", "tail"), local, np.zeros((10, 6)),
                                        np.array([0, 10]), np.zeros((1, 5)))])


def test_subset_keeps_links_only_inside_the_subset(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(0)
    sub = lib.subset([0, 1, 3])
    assert sub.following.tolist() == [1, -1, -1 if lib.following[3] not in (0, 1, 3) else 0]
    assert sub.preceding.tolist()[:2] == [-1, 0]


def test_command_line_builds_a_library_file(genea_paths: list[Path], tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    from motion_planner.segment_library import main

    out = tmp_path / "lib.npz"
    assert main([str(genea_paths[0]), "-o", str(out), "--skeleton", "genea2023"]) == 0
    assert SegmentLibrary.load(out).n_segments >= 20
    assert "segments from 1 takes" in capsys.readouterr().out
