"""Fixtures for the motion planner tests: small synthetic libraries and the real GENEA library."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gesture_motion.motion_parameters import compute_motion_parameters
from motion_planner.segment_library import REPORT_PARENTS, SegmentLibrary, Take

UPPER_BODY = ("pelvis", "abdomen", "neck", "left_shoulder", "left_elbow", "left_wrist",
              "right_shoulder", "right_elbow", "right_wrist")


def synthetic_take(rng: np.random.Generator, name: str, n_frames: int, frame_time: float = 1 / 30,
                   joint_names: tuple[str, ...] = UPPER_BODY, amplitude: float = 0.6) -> Take:
    """Smooth random joint motion (sums of sinusoids of the rotation vector), random-length segments.

    Hands follow their own smooth curves (their link to the rotations does not matter to the planner);
    parameters come from gesture_model's section-3.3 code on those hand positions.
    """
    t = np.arange(n_frames) * frame_time
    k = len(joint_names)
    rotvec = np.zeros((n_frames, k, 3))
    for _ in range(3):
        freq = rng.uniform(0.2, 1.5, size=(k, 3))
        phase = rng.uniform(0, 2 * np.pi, size=(k, 3))
        amp = rng.uniform(0, amplitude / 3, size=(k, 3)) * rng.uniform(0.2, 1.0)
        rotvec += amp * np.sin(2 * np.pi * freq * t[:, None, None] + phase)
    local = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(n_frames, k, 4)
    hands = np.zeros((n_frames, 6))
    for _ in range(3):
        freq = rng.uniform(0.2, 2.0, size=6)
        hands += rng.uniform(0.0, 0.1, size=6) * np.sin(2 * np.pi * freq * t[:, None] + rng.uniform(0, 6, size=6))
    edges = [0]
    while edges[-1] < n_frames:
        edges.append(min(edges[-1] + int(rng.integers(9, 46)), n_frames))
    if edges[-1] - edges[-2] < 3 and len(edges) > 2:
        edges.pop(-2)
    edges_arr = np.array(edges)
    params = np.stack([
        compute_motion_parameters(hands[a : min(b + 1, n_frames)], frame_time).as_array()
        for a, b in itertools.pairwise(edges_arr)
    ])
    return Take(name, frame_time, joint_names, local, hands, edges_arr, params, np.ones(k))


def synthetic_library(seed: int, n_takes: int = 2, frames_per_take: int = 300, amplitude: float = 0.6,
                      ) -> SegmentLibrary:
    rng = np.random.default_rng(seed)
    takes = [synthetic_take(rng, f"synthetic{i}", frames_per_take, amplitude=amplitude) for i in range(n_takes)]
    return SegmentLibrary.from_takes(takes)


@pytest.fixture
def make_library() -> Callable[..., SegmentLibrary]:
    return synthetic_library


@pytest.fixture(scope="session")
def genea_paths(mocap_dir: Path) -> list[Path]:
    paths = [mocap_dir / "genea2023_sample1.bvh", mocap_dir / "genea2023_sample2.bvh"]
    if not all(p.is_file() for p in paths):
        pytest.skip(f"GENEA samples not found in {mocap_dir}")
    return paths


@pytest.fixture(scope="session")
def genea_library(genea_paths: list[Path]) -> SegmentLibrary:
    """Library of the first GENEA sample (the second one is held out by the selection test)."""
    from motion_planner.segment_library import build_library_from_bvh

    return build_library_from_bvh([genea_paths[0]], skeleton="genea2023")


assert set(UPPER_BODY) <= set(REPORT_PARENTS)
