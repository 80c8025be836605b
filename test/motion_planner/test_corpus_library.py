"""Libraries from motion capture, retargeted onto the character: real GENEA samples, hands out of the body."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture_motion.character_skeleton import load_character_skeleton
from gesture_motion.self_collision import SelfCollisionChecker
from motion_planner.corpus_library import build_corpus_library, main, retarget_to_character


@pytest.fixture(scope="module")
def genea(mocap_dir: Path) -> list[Path]:
    files = sorted(mocap_dir.glob("genea2023_sample*.bvh"))
    if not files:
        pytest.skip(f"no GENEA samples in {mocap_dir}")
    return files


def test_retargeted_genea_take_stays_within_limits(genea: list[Path]) -> None:
    from gesture_motion.bvh import read_bvh

    character = load_character_skeleton()
    motion, counts = retarget_to_character(read_bvh(genea[0]))
    q = character.hinge_angles(motion)
    lower, upper = character.lower_upper()
    assert np.all(q >= lower - 1e-6) and np.all(q <= upper + 1e-6)
    assert counts["frames"] == motion.n_frames and counts["frames_colliding"] < 0.1 * counts["frames"]
    # a person's torso and arms move: the retargeted motion is not a still pose
    assert np.ptp(q[:, character.hinge_names.index("right_elbow")]) > 1.0
    assert np.ptp(q[:, character.hinge_names.index("abdomen_y")]) > 0.2


def test_genea_library_has_no_colliding_segment(genea: list[Path]) -> None:
    library = build_corpus_library(genea)
    assert library.metadata["retargeted_to"] == "gesture_humanoid" and library.n_segments >= 20
    checker = SelfCollisionChecker()
    from motion_planner.joint_map import load_joint_map

    joint_map = load_joint_map("character")
    order = [joint_map.joint_names.index(n) for n in checker.joint_names]
    for segment in range(library.n_segments):
        angles = joint_map.to_joint_positions(library.segment_local(segment), library.joint_names)
        assert not checker.colliding_frames(angles[::2, order]).any(), segment
    assert set(library.joint_names) >= {"abdomen", "neck", "left_shoulder", "right_elbow"}
    rest = library.rest_segments()
    assert 0 < rest.sum() < library.n_segments  # the still stretches of the recording are the rest segments
    assert np.all(library.parameters[rest, 1] < library.parameters[~rest, 1].min() + 1e-9)


def test_command_prints_size_and_quantiles(genea: list[Path], tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(genea[0]), "-o", str(tmp_path / "lib.npz")]) == 0
    out = capsys.readouterr().out
    assert "segments from 1 takes" in out and "log_velocity" in out and (tmp_path / "lib.npz").is_file()
    assert main([str(tmp_path / "nothing"), "-o", str(tmp_path / "x.npz")]) == 2


def test_library_bvh_dir_retargets_only_for_the_character(genea: list[Path], tmp_path: Path) -> None:
    import shutil

    from motion_planner.node_parameters import PARAMETERS, load_library

    shutil.copy(genea[0], tmp_path / genea[0].name)
    p = dict(PARAMETERS.defaults(), library_bvh_dir=str(tmp_path))
    assert load_library(p).metadata["retargeted_to"] == "gesture_humanoid"
    assert "retargeted_to" not in load_library(dict(p, joint_map="arm6")).metadata
