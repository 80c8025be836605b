"""Mapping report-skeleton rotations onto a robot's hinge joints through a YAML joint map.

The planner streams parent-relative rotations of the report's joints (section 2.1's skeleton, BVH
axes: x left, y up, z forward). A robot has hinges. A joint map says, for each robot joint, which report
joint drives it and how to read one angle from that joint's rotation::

    name: character
    description: free text
    # source (BVH) axis -> robot axis; the rotation is conjugated by this axis change
    axes: {x: y, y: z, z: x}
    # limits: "character" (the project's humanoid via gesture_motion.character), or a URDF path relative
    # to this YAML with an optional acceleration-limits YAML, or inline per-joint limits
    limits: {urdf: arm6.urdf, acceleration: arm6_limits.yaml}
    rest_pose: {joint: angle_rad, ...}          # optional (default: the character's file, or zeros)
    joints:
      left_shoulder_x: {source: left_shoulder, euler: XYZ, index: 0}
      left_elbow:      {source: left_elbow, axis: [0, 0, -1]}
      arm_yaw:         {source: right_shoulder, euler: ZXY, index: 2, sign: -1, offset: 0.1}

Reading an angle, with ``R`` the report joint's rotation expressed in robot axes (``R = A R_bvh A^T``):

* ``euler: SEQ, index: k`` -- angle k of the *intrinsic* Tait-Bryan decomposition of R in the order
  SEQ (upper-case, scipy convention, three different axes), which is exact for a chain of three hinges
  about those axes in that order from parent to child (the character's ``<joint>_x -> _y -> _z`` chains);
* ``axis: [ax, ay, az]`` -- the twist of R about that hinge axis (swing-twist decomposition), the
  closest single-hinge rotation, used for elbows;
* then ``angle = sign * angle + offset``.

Zero angles must mean the source skeleton's rest pose (for the character and BVH, both are T-poses).
:meth:`JointMap.to_rotations` inverts the map (used to start the blender from a robot's current pose):
exact for complete Euler triples and single hinges, with unmapped rotation components left at zero.
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from gesture_motion.limits import JointLimitArrays
from motion_planner.blending import quat_conjugate, quat_multiply
from motion_planner.compiled import kernels as _kernels
from motion_planner.segment_library import REPORT_PARENTS


class JointMapError(ValueError):
    """A joint-map YAML is malformed or does not fit the library; names the file and field."""


@dataclass(frozen=True)
class JointRule:
    robot_joint: str
    source: str
    euler: str | None
    index: int
    axis: np.ndarray | None
    sign: float
    offset: float


_AXIS_VECTORS = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


class JointMap:
    """Report-joint rotations -> robot joint angles (see module docstring for the YAML and the maths)."""

    def __init__(self, name: str, rules: Sequence[JointRule], axes: np.ndarray, limits: JointLimitArrays,
                 rest_pose: np.ndarray, source: str = "<memory>") -> None:
        self.name = name
        self.rules = tuple(rules)
        self.axes = np.asarray(axes, dtype=float)
        self.limits = limits
        self.rest_pose = np.asarray(rest_pose, dtype=float)
        self.source = source
        self.joint_names = tuple(r.robot_joint for r in self.rules)
        if limits.names != self.joint_names:
            raise JointMapError(f"{source}: limits cover {list(limits.names)}, joints are {list(self.joint_names)}")
        self._axes_rot = Rotation.from_matrix(self.axes)
        self._axes_quat = np.asarray(self._axes_rot.as_quat())
        # A q A^-1 turns q's axis by the axes matrix and keeps its angle: for a signed permutation (what
        # from_dict builds) that is a reordering with signs, exact and a few numpy calls cheaper per block
        order = np.argmax(np.abs(self.axes), axis=1)
        signs = self.axes[np.arange(3), order]
        self._axes_permutation: tuple[np.ndarray, np.ndarray] | None = (
            (np.append(order, 3), np.append(signs, 1.0))
            if np.array_equal(np.abs(self.axes), np.eye(3)[order]) and np.all(np.abs(signs) == 1.0) else None)
        # precomputed index tables so one call maps a whole pose with a handful of numpy operations
        self._sources = tuple(dict.fromkeys(r.source for r in self.rules))
        self._column_cache: dict[tuple[str, ...], np.ndarray] = {}
        groups: dict[str, tuple[list[int], list[int], list[int]]] = {}
        for j, rule in enumerate(self.rules):
            if rule.euler is not None:
                entry = groups.setdefault(rule.euler, ([], [], []))
                entry[0].append(j)
                entry[1].append(self._sources.index(rule.source))
                entry[2].append(rule.index)
        self._euler_groups = {seq: tuple(np.array(v, dtype=int) for v in entry) for seq, entry in groups.items()}
        twist = [j for j, r in enumerate(self.rules) if r.axis is not None]
        self._twist_rules = np.array(twist, dtype=int)
        self._twist_sources = np.array([self._sources.index(self.rules[j].source) for j in twist], dtype=int)
        self._twist_axes = np.array([self.rules[j].axis for j in twist]).reshape(-1, 3)
        self._signs = np.array([r.sign for r in self.rules])
        self._offsets = np.array([r.offset for r in self.rules])
        # the same rules as one table for the compiled kernel: [source, kind (0 Euler, 1 twist), i, j, k, angle]
        self._kernel_rules = np.array(
            [[self._sources.index(r.source), 0, *("XYZ".index(c) for c in r.euler), r.index] if r.euler is not None
             else [self._sources.index(r.source), 1, 0, 0, 0, 0] for r in self.rules], dtype=np.int64).reshape(-1, 6)
        self._kernel_axes = np.array([r.axis if r.axis is not None else np.zeros(3) for r in self.rules],
                                     dtype=float).reshape(-1, 3)

    # ---- reading -----------------------------------------------------------------------------------
    @classmethod
    def from_yaml(cls, path: str | Path) -> JointMap:
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise JointMapError(f"{path}: no such joint map") from None
        except yaml.YAMLError as error:
            raise JointMapError(f"{path}: not valid YAML ({error})") from None
        return cls.from_dict(data, source=str(path), base_dir=path.parent)

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>", base_dir: Path | None = None) -> JointMap:
        if not isinstance(data, Mapping):
            raise JointMapError(f"{source}: expected a mapping at top level, got {type(data).__name__}")
        unknown = sorted(set(data) - {"name", "description", "axes", "limits", "rest_pose", "joints"})
        if unknown:
            raise JointMapError(f"{source}: unknown top-level keys {unknown}")
        name = data.get("name")
        if not isinstance(name, str) or not name:
            raise JointMapError(f"{source}: field 'name' must be a non-empty string, got {name!r}")
        axes = _axes_matrix(data.get("axes", {"x": "x", "y": "y", "z": "z"}), source)
        raw_joints = data.get("joints")
        if not isinstance(raw_joints, Mapping) or not raw_joints:
            raise JointMapError(f"{source}: field 'joints' must be a non-empty mapping of robot joint -> rule")
        rules = [_rule(str(joint), entry, source) for joint, entry in raw_joints.items()]
        names = [r.robot_joint for r in rules]
        limits = _limits(data.get("limits"), names, source, base_dir)
        rest = np.zeros(len(names))
        raw_rest = data.get("rest_pose")
        if raw_rest == "character":
            from gesture_motion.character import load_rest_pose

            raw_rest = load_rest_pose()
        if raw_rest is not None:
            if not isinstance(raw_rest, Mapping):
                raise JointMapError(f"{source}: rest_pose must map joint -> angle, got {raw_rest!r}")
            for joint, value in raw_rest.items():
                if joint in names:
                    if not isinstance(value, int | float) or not math.isfinite(value):
                        raise JointMapError(f"{source}: rest_pose.{joint} must be a number, got {value!r}")
                    rest[names.index(joint)] = float(value)
        rest = np.clip(rest, limits.lower, limits.upper)
        return cls(name, rules, axes, limits, rest, source)

    # ---- mapping -----------------------------------------------------------------------------------
    def check_library_joints(self, joint_names: Sequence[str]) -> None:
        missing = sorted({r.source for r in self.rules} - set(joint_names))
        if missing:
            raise JointMapError(f"{self.source}: report joints {missing} are not in the library "
                                f"(library joints: {list(joint_names)})")

    def to_joint_positions(self, local_rotations: np.ndarray, joint_names: Sequence[str]) -> np.ndarray:
        """(..., J) robot joint angles from (..., K, 4) report-joint local rotations (columns ``joint_names``)."""
        local = np.asarray(local_rotations, dtype=float)
        batch = local.shape[:-2]
        flat = local.reshape(-1, local.shape[-2], 4)
        columns = self._columns(tuple(joint_names))
        if _kernels is not None and self._axes_permutation is not None and len(self.rules):
            order, signs = self._axes_permutation
            angles = np.empty((flat.shape[0], len(self.rules)))
            _kernels.joint_angles(np.ascontiguousarray(flat), columns.astype(np.int64), order.astype(np.int64), signs,
                                  self._kernel_rules, self._kernel_axes, self._signs, self._offsets, angles)
            return angles.reshape(*batch, len(self.rules))
        # every source joint at once, expressed in robot axes: A q A^-1
        if self._axes_permutation is not None:
            order, signs = self._axes_permutation
            quat = flat[:, columns][..., order] * signs
        else:
            quat = quat_multiply(quat_multiply(self._axes_quat, flat[:, columns]), quat_conjugate(self._axes_quat))
        out = np.empty((flat.shape[0], len(self.rules)))
        for sequence, (rule_idx, source_idx, angle_idx) in self._euler_groups.items():
            angles = intrinsic_euler(quat[:, source_idx], sequence)
            out[:, rule_idx] = angles[:, np.arange(len(rule_idx)), angle_idx]
        if len(self._twist_rules):
            q = quat[:, self._twist_sources]
            along = np.einsum("nsk,sk->ns", q[..., :3], self._twist_axes)
            angle = 2.0 * np.arctan2(along, q[..., 3])
            out[:, self._twist_rules] = (angle + np.pi) % (2 * np.pi) - np.pi
        out = out * self._signs + self._offsets
        return out.reshape(*batch, len(self.rules))

    def _columns(self, joint_names: tuple[str, ...]) -> np.ndarray:
        if joint_names not in self._column_cache:
            self.check_library_joints(joint_names)
            self._column_cache[joint_names] = np.array([joint_names.index(s) for s in self._sources])
        return self._column_cache[joint_names]

    def to_rotations(self, joint_positions: np.ndarray, joint_names: Sequence[str],
                     base_local: np.ndarray) -> np.ndarray:
        """(K, 4) local rotations reproducing ``joint_positions`` (J,); joints without rules keep ``base_local``.

        A source joint with Euler rules gets the intrinsic rotation of its angles (unset ones 0), one with
        hinge rules the product of its twists in rule order; both turned back from robot axes (A^-1 R A)."""
        values = (np.asarray(joint_positions, dtype=float) - self._offsets) / self._signs
        robot = np.tile([0.0, 0.0, 0.0, 1.0], (len(self._sources), 1))
        for sequence, (rule_idx, source_idx, angle_idx) in self._euler_groups.items():
            angles = np.zeros((len(self._sources), 3))
            angles[source_idx, angle_idx] = values[rule_idx]
            sources = np.unique(source_idx)
            robot[sources] = _intrinsic_euler_quaternions(angles[sources], sequence)
        euler_sources = {int(k) for _, source_idx, _ in self._euler_groups.values() for k in source_idx}
        for rule, source, axis in zip(self._twist_rules, self._twist_sources, self._twist_axes, strict=True):
            if int(source) not in euler_sources:  # a joint with Euler rules takes its rotation from them alone
                half = 0.5 * values[rule]
                robot[source] = quat_multiply(robot[source], np.append(np.sin(half) * axis, np.cos(half)))
        if self._axes_permutation is not None:
            order, signs = self._axes_permutation
            source_axes = np.empty_like(robot)
            source_axes[:, order] = robot * signs
        else:
            source_axes = quat_multiply(quat_multiply(quat_conjugate(self._axes_quat), robot), self._axes_quat)
        result = np.asarray(base_local, dtype=float).copy()
        result[self._columns(tuple(joint_names))] = source_axes
        return result


def _intrinsic_euler_quaternions(angles: np.ndarray, sequence: str) -> np.ndarray:
    """(N, 4) quaternions of intrinsic rotations ``R_i(a) R_j(b) R_k(c)`` for angles (N, 3) and ``sequence``
    (e.g. "XYZ"): the product of the three elementary rotations, as scipy's ``from_euler(sequence)``."""
    result = np.tile([0.0, 0.0, 0.0, 1.0], (len(angles), 1))
    for column, axis in enumerate(sequence):
        half = 0.5 * angles[:, column]
        elementary = np.zeros((len(angles), 4))
        elementary[:, "XYZ".index(axis)] = np.sin(half)
        elementary[:, 3] = np.cos(half)
        result = quat_multiply(result, elementary)
    return result


def intrinsic_euler(quaternions: np.ndarray, sequence: str) -> np.ndarray:
    """(N, 3) intrinsic Tait-Bryan angles (three different axes, e.g. "XYZ") of quaternions (N, 4).

    ``R = R_i(a) R_j(b) R_k(c)``: ``b = asin(s R[i,k])``, ``a = atan2(-s R[j,k], R[k,k])``,
    ``c = atan2(-s R[i,j], R[i,i])`` with ``s = +1`` for cyclic sequences (XYZ, YZX, ZXY), else -1;
    identical to scipy's ``as_euler(sequence)`` away from gimbal lock (checked in the tests).
    """
    x, y, z, w = np.moveaxis(np.asarray(quaternions, dtype=float), -1, 0)
    i, j, k = ("XYZ".index(c) for c in sequence)
    s = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    # only the five entries of R the angles read (it runs on every planned block)
    b = np.arcsin(np.clip(s * _rotation_entry(x, y, z, w, i, k), -1.0, 1.0))
    a = np.arctan2(-s * _rotation_entry(x, y, z, w, j, k), _rotation_entry(x, y, z, w, k, k))
    c = np.arctan2(-s * _rotation_entry(x, y, z, w, i, j), _rotation_entry(x, y, z, w, i, i))
    return np.stack([a, b, c], axis=-1)


def _rotation_entry(x: np.ndarray, y: np.ndarray, z: np.ndarray, w: np.ndarray, row: int, column: int) -> np.ndarray:
    """Entry (row, column) of the rotation matrix of unit quaternions (x, y, z, w)."""
    if row == column:
        a, b = [(y, z), (x, z), (x, y)][row]
        return np.asarray(1 - 2 * (a * a + b * b))
    # off the diagonal: 2 (u v +- t w), (u, v) the two axes, t the third, + when (row, column) is cyclic
    u, v = (x, y, z)[min(row, column)], (x, y, z)[max(row, column)]
    t = (x, y, z)[3 - row - column]
    if (row, column) in ((1, 0), (0, 2), (2, 1)):
        return np.asarray(2 * (u * v + t * w))
    return np.asarray(2 * (u * v - t * w))


def _axes_matrix(raw: Any, source: str) -> np.ndarray:
    """Matrix A with A @ v_source = v_robot from ``{source_axis: robot_axis}`` (signs allowed: "-y")."""
    if not isinstance(raw, Mapping) or sorted(raw) != ["x", "y", "z"]:
        raise JointMapError(f"{source}: 'axes' must map each of x, y, z to a robot axis, got {raw!r}")
    matrix = np.zeros((3, 3))
    for src, dst in raw.items():
        text = str(dst).strip()
        sign = -1.0 if text.startswith("-") else 1.0
        axis = text.lstrip("+-")
        if axis not in _AXIS_VECTORS:
            raise JointMapError(f"{source}: axes.{src} must be x, y or z (optionally signed), got {dst!r}")
        matrix[:, "xyz".index(src)] = sign * _AXIS_VECTORS[axis]
    if not math.isclose(abs(np.linalg.det(matrix)), 1.0) or np.linalg.det(matrix) < 0:
        raise JointMapError(f"{source}: 'axes' {dict(raw)} is not a proper rotation (det must be +1)")
    return matrix


def _rule(joint: str, entry: Any, source: str) -> JointRule:
    where = f"{source}: joints.{joint}"
    if not isinstance(entry, Mapping):
        raise JointMapError(f"{where}: expected a mapping with 'source' and 'euler'/'index' or 'axis'")
    unknown = sorted(set(entry) - {"source", "euler", "index", "axis", "sign", "offset"})
    if unknown:
        raise JointMapError(f"{where}: unknown keys {unknown}")
    src = entry.get("source")
    if src not in REPORT_PARENTS:
        raise JointMapError(f"{where}.source: expected a report joint {list(REPORT_PARENTS)}, got {src!r}")
    euler, axis = entry.get("euler"), entry.get("axis")
    if (euler is None) == (axis is None):
        raise JointMapError(f"{where}: give exactly one of 'euler' (with 'index') or 'axis'")
    index = 0
    axis_vec = None
    if euler is not None:
        if not isinstance(euler, str) or len(euler) != 3 or set(euler) != set("XYZ"):
            raise JointMapError(f"{where}.euler: expected an intrinsic sequence of the three axes such as 'XYZ', "
                                f"got {euler!r}")
        raw_index = entry.get("index")
        if raw_index not in (0, 1, 2):
            raise JointMapError(f"{where}.index: expected 0, 1 or 2, got {raw_index!r}")
        index = int(raw_index)
    else:
        vec = np.asarray(axis, dtype=float) if isinstance(axis, list | tuple) else np.zeros(0)
        if vec.shape != (3,) or not np.linalg.norm(vec) > 0:
            raise JointMapError(f"{where}.axis: expected three numbers (not all zero), got {axis!r}")
        axis_vec = vec / np.linalg.norm(vec)
    sign, offset = entry.get("sign", 1.0), entry.get("offset", 0.0)
    if sign not in (1, -1, 1.0, -1.0):
        raise JointMapError(f"{where}.sign: expected 1 or -1, got {sign!r}")
    if not isinstance(offset, int | float) or not math.isfinite(offset):
        raise JointMapError(f"{where}.offset: expected a number (rad), got {offset!r}")
    return JointRule(joint, str(src), euler, int(index), axis_vec, float(sign), float(offset))


def _limits(raw: Any, names: list[str], source: str, base_dir: Path | None) -> JointLimitArrays:
    from gesture_motion.joint_limits import load_joint_limits

    if raw == "character":
        from gesture_motion.character import default_limits_path, default_urdf_path

        return JointLimitArrays.from_joint_limits(load_joint_limits(default_urdf_path(), default_limits_path()),
                                                  names)
    if isinstance(raw, Mapping) and "urdf" in raw:
        base = base_dir or Path(".")
        urdf = base / str(raw["urdf"])
        accel = base / str(raw["acceleration"]) if raw.get("acceleration") else None
        try:
            table = load_joint_limits(urdf, accel)
        except (OSError, ValueError) as error:
            raise JointMapError(f"{source}: limits: {error}") from None
        try:
            return JointLimitArrays.from_joint_limits(table, names)
        except ValueError as error:
            raise JointMapError(f"{source}: limits: {error}") from None
    if isinstance(raw, Mapping):
        rows = {}
        for joint in names:
            entry = raw.get(joint)
            if not isinstance(entry, Mapping):
                raise JointMapError(f"{source}: limits.{joint}: expected lower, upper, velocity, acceleration")
            rows[joint] = entry
        try:
            return JointLimitArrays.from_joint_limits(rows, names)
        except ValueError as error:
            raise JointMapError(f"{source}: limits: {error}") from None
    raise JointMapError(f"{source}: 'limits' must be 'character', {{urdf: ..., acceleration: ...}} or per-joint "
                        f"limits, got {raw!r}")


def available_joint_maps() -> list[str]:
    """Names of the joint maps shipped in ``motion_planner/data/joint_maps``."""
    folder = importlib.resources.files("motion_planner").joinpath("data", "joint_maps")
    return sorted(e.name[:-5] for e in folder.iterdir() if e.name.endswith(".yaml"))


def load_joint_map(name_or_path: str | Path) -> JointMap:
    """A shipped joint map by name (``"character"``, ``"arm6"``) or any YAML by path."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith((".yaml", ".yml")) or "/" in text:
        return JointMap.from_yaml(name_or_path)
    resource = importlib.resources.files("motion_planner").joinpath("data", "joint_maps", f"{text}.yaml")
    if not resource.is_file():
        raise JointMapError(f"no shipped joint map named {text!r}; available: {available_joint_maps()}")
    with importlib.resources.as_file(resource) as path:
        return JointMap.from_yaml(path)
