"""Where the project's character lives: the URDF, its acceleration limits and its rest pose.

The files are in the repository's ``urdf/`` folder. They are found, in order, from the
``GESTURE_ROOT`` environment variable (set by ``scripts/env.sh``), then relative to this source file
(the package is symlink-installed, so the path resolves into the checkout).
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

URDF_NAME = "gesture_humanoid.urdf"
LIMITS_NAME = "gesture_humanoid_limits.yaml"
REST_POSE_NAME = "gesture_humanoid_rest_pose.yaml"


def urdf_dir() -> Path:
    """The folder holding the character files; FileNotFoundError listing the places tried."""
    candidates = []
    if os.environ.get("GESTURE_ROOT"):
        candidates.append(Path(os.environ["GESTURE_ROOT"]) / "urdf")
    candidates.append(Path(__file__).resolve().parents[3] / "urdf")
    for folder in candidates:
        if (folder / URDF_NAME).is_file():
            return folder
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"{URDF_NAME} not found (tried {tried}); set GESTURE_ROOT or pass the path")


def default_urdf_path() -> Path:
    return urdf_dir() / URDF_NAME


def default_limits_path() -> Path:
    return urdf_dir() / LIMITS_NAME


def default_rest_pose_path() -> Path:
    return urdf_dir() / REST_POSE_NAME


def load_rest_pose(path: str | Path | None = None) -> dict[str, float]:
    """``{joint: angle}`` from a rest-pose YAML (``rest_pose: {joint: rad}``); the default file if None."""
    path = Path(path) if path is not None else default_rest_pose_path()
    document = yaml.safe_load(path.read_text())
    if not isinstance(document, dict) or not isinstance(document.get("rest_pose"), dict):
        raise ValueError(f"{path}: expected a top-level 'rest_pose:' mapping of joint to angle")
    pose: dict[str, float] = {}
    for joint, value in document["rest_pose"].items():
        if not isinstance(value, int | float):
            raise ValueError(f"{path}: rest_pose.{joint} must be a number, got {value!r}")
        pose[str(joint)] = float(value)
    return pose
