"""Joint limits of a URDF robot: position, velocity and effort from ``<limit>``, acceleration from YAML.

URDF has no acceleration field, so maximum accelerations come from a ros2_control / MoveIt style
``joint_limits.yaml`` (``joint_limits: {<joint>: {has_acceleration_limits: true, max_acceleration: a}}``).
The simulator uses these limits to validate and clamp trajectories; the motion planner reuses them to
keep synthesised gestures (report section 7.2) feasible.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml


@dataclass(frozen=True)
class JointLimits:
    """Limits of the actuated (revolute) joints, as arrays aligned with ``names``.

    Units: rad, rad/s, N m, rad/s^2. A joint without an acceleration limit has ``inf``.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        for field_name in ("lower", "upper", "velocity", "effort", "acceleration"):
            values = np.asarray(getattr(self, field_name), dtype=float)
            if values.shape != (len(self.names),):
                raise ValueError(f"JointLimits.{field_name}: expected {len(self.names)} values, got {values.shape}")
            object.__setattr__(self, field_name, values)
        bad = np.flatnonzero(self.lower > self.upper)
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"joint {self.names[j]!r}: lower limit {self.lower[j]} above upper {self.upper[j]}")

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of ``name`` in the arrays; KeyError naming the joint if it is unknown."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"unknown joint {name!r}; known joints: {', '.join(self.names)}") from None

    def indices(self, names: Sequence[str]) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=int)

    def select(self, names: Sequence[str]) -> JointLimits:
        """The limits of a subset of joints, in the order given."""
        idx = self.indices(names)
        return JointLimits(
            tuple(names), self.lower[idx], self.upper[idx], self.velocity[idx], self.effort[idx],
            self.acceleration[idx],
        )

    def clip_positions(self, positions: np.ndarray) -> np.ndarray:
        """Positions (..., n_joints) clamped into [lower, upper]."""
        return np.clip(positions, self.lower, self.upper)

    def clip_velocities(self, velocities: np.ndarray) -> np.ndarray:
        return np.clip(velocities, -self.velocity, self.velocity)

    def within(self, positions: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        """Boolean mask (..., n_joints): position inside its range widened by ``tolerance``."""
        return (positions >= self.lower - tolerance) & (positions <= self.upper + tolerance)


def _float_attribute(element: ET.Element, attribute: str, where: str) -> float:
    text = element.get(attribute)
    if text is None:
        raise ValueError(f"{where}: <limit> has no {attribute!r} attribute")
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{where}: <limit {attribute}={text!r}> is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: <limit {attribute}={text!r}> is not finite")
    return value


def read_acceleration_limits(path: str | Path) -> dict[str, float]:
    """``{joint: max_acceleration}`` from a joint_limits.yaml (joints with has_acceleration_limits)."""
    path = Path(path)
    document = yaml.safe_load(path.read_text())
    if not isinstance(document, dict) or not isinstance(document.get("joint_limits"), dict):
        raise ValueError(f"{path}: expected a top-level 'joint_limits:' mapping")
    limits: dict[str, float] = {}
    for joint, entry in document["joint_limits"].items():
        if not isinstance(entry, dict):
            raise ValueError(f"{path}: joint_limits.{joint} must be a mapping, got {entry!r}")
        if not entry.get("has_acceleration_limits", False):
            continue
        value = entry.get("max_acceleration")
        if not isinstance(value, int | float) or not value > 0 or not math.isfinite(value):
            raise ValueError(f"{path}: joint_limits.{joint}.max_acceleration must be a positive number, got {value!r}")
        limits[str(joint)] = float(value)
    return limits


def load_joint_limits(urdf_path: str | Path, accel_yaml: str | Path | None = None) -> JointLimits:
    """Limits of every revolute joint of a URDF, in file order.

    ``continuous`` joints are not used by the character and are rejected, as are revolute joints
    without a complete ``<limit>``; joints of the acceleration YAML must exist in the URDF.
    """
    urdf_path = Path(urdf_path)
    try:
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError as error:
        raise ValueError(f"{urdf_path}: not valid XML ({error})") from None
    names: list[str] = []
    rows: list[tuple[float, float, float, float]] = []
    for joint in root.iter("joint"):
        kind, name = joint.get("type"), joint.get("name", "?")
        where = f"{urdf_path}: joint {name!r}"
        if kind == "continuous":
            raise ValueError(f"{where}: continuous joints have no position limits; make it revolute")
        if kind != "revolute":
            continue
        limit = joint.find("limit")
        if limit is None:
            raise ValueError(f"{where}: revolute joint without <limit>")
        rows.append(tuple(_float_attribute(limit, a, where) for a in ("lower", "upper", "velocity", "effort")))  # type: ignore[arg-type]
        names.append(name)
    if not names:
        raise ValueError(f"{urdf_path}: no revolute joints")
    table = np.array(rows, dtype=float)
    acceleration = np.full(len(names), np.inf)
    if accel_yaml is not None:
        for joint_name, value in read_acceleration_limits(accel_yaml).items():
            if joint_name not in names:
                raise ValueError(f"{accel_yaml}: joint {joint_name!r} is not a revolute joint of {urdf_path}")
            acceleration[names.index(joint_name)] = value
    return JointLimits(tuple(names), table[:, 0], table[:, 1], table[:, 2], table[:, 3], acceleration)
