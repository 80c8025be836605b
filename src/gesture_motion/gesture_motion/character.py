"""Where the project's character lives: the URDF, its acceleration limits and its rest pose.

The files are kept in the repository's ``urdf/`` folder and installed by this package to
``share/gesture_motion/urdf``, where they are found through the ament index (``AMENT_PREFIX_PATH``, set by
``install/setup.sh`` or ``scripts/env.sh``). Nodes take other character files as parameters.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

URDF_NAME = "gesture_humanoid.urdf"
LIMITS_NAME = "gesture_humanoid_limits.yaml"
REST_POSE_NAME = "gesture_humanoid_rest_pose.yaml"
#: the package that installs the character files (share/<package>/urdf)
CHARACTER_PACKAGE = "gesture_motion"


def urdf_dir() -> Path:
    """The installed folder holding the character files; FileNotFoundError saying what is missing."""
    try:
        folder = Path(get_package_share_directory(CHARACTER_PACKAGE)) / "urdf"
    except PackageNotFoundError as error:
        raise FileNotFoundError(
            f"{URDF_NAME}: package {CHARACTER_PACKAGE!r} (which installs the character) is not in the ament index "
            "(AMENT_PREFIX_PATH); build it (bash scripts/setup.sh) and source install/setup.sh or scripts/env.sh, "
            "or pass the URDF path"
        ) from error
    if not (folder / URDF_NAME).is_file():
        raise FileNotFoundError(f"{folder / URDF_NAME} not found: package {CHARACTER_PACKAGE!r} is installed "
                                "without the character; rebuild it (bash scripts/setup.sh)")
    return folder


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
