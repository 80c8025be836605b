"""Per-skeleton mapping from BVH joint names to the report's 14 joints, two hands and head (section 2.1).

Levine (2009), section 2.1: "The skeleton used in the system contained 14 joints: three in each arm
(shoulder, elbow, wrist), three in each leg (hip, knee, foot), a pelvis, an abdomen, and a neck."
Section 2.2 weighs each joint's angular velocity by a perceptual weight u_j, "chosen to weigh
high-influence joints, such as the pelvis or abdomen, higher than smaller joints such as the hands or
feet"; section 3.3 uses the positions of the two hands.

Every corpus names its joints differently, so each skeleton has a YAML file::

    name: genea2023
    description: free text
    units: cm                 # informative
    scale_to_metres: 0.01     # multiply BVH positions by this to get metres
    joints:                   # report joint -> BVH joint (and weight u_j, section 2.2)
      pelvis:  {bvh: b_root, weight: 1.0}
      abdomen: {bvh: b_spine3, relative_to: b_root, weight: 1.0}
      ...
    points:                   # positions used by the motion parameters (section 3.3)
      left_hand: b_l_wrist
      right_hand: b_r_wrist
      head: b_head

``relative_to`` (default: the joint's BVH parent) says which BVH joint the rotation is measured against.
It lets one report joint stand for a chain of BVH joints: GENEA splits the arm into ``b_l_arm``,
``b_l_arm_twist``, ``b_l_forearm``, so the report's elbow is ``b_l_forearm`` relative to ``b_l_arm``
(elbow flexion plus the forearm twist), and the report's abdomen is ``b_spine3`` relative to ``b_root``
(the whole spine bend). ``weight`` defaults to :data:`DEFAULT_WEIGHTS`.

Joints of the legs and the head are optional (upper-body captures may lack them); the other joints and
both hands are :data:`REQUIRED_JOINTS` and a missing one raises :class:`MissingJointError` naming the
skeleton file, the joint and the names that are available.

Shipped skeletons (``gesture_motion/data/skeletons/*.yaml``) are found by name with
:func:`load_skeleton_map`; :func:`detect_skeleton_map` picks the one that fits a BVH file.
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gesture_motion.bvh import BvhMotion

#: The report's joints (section 2.1), in the order used for angular-velocity arrays. The report says
#: "14 joints" but its list (three per arm, three per leg, pelvis, abdomen, neck) has 15; all 15 are kept.
REPORT_JOINTS: tuple[str, ...] = (
    "pelvis",
    "abdomen",
    "neck",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_hip",
    "left_knee",
    "left_foot",
    "right_hip",
    "right_knee",
    "right_foot",
)

#: Points whose positions are used by the motion parameters (section 3.3) and for display.
REPORT_POINTS: tuple[str, ...] = ("left_hand", "right_hand", "head")

#: Joints and points every skeleton map must provide (legs and head are optional).
REQUIRED_JOINTS: frozenset[str] = frozenset(
    {*(joint for joint in REPORT_JOINTS if not joint.endswith(("_hip", "_knee", "_foot"))), "left_hand", "right_hand"}
)

#: Perceptual weights u_j of section 2.2 used when a YAML entry gives none. The report gives no numbers,
#: only the ordering "pelvis or abdomen higher than smaller joints such as the hands or feet"; these
#: values fall with the mass moved by the joint (trunk 1.0, neck/shoulder/hip 0.5-0.6, elbow/knee 0.3-0.4,
#: wrist/foot 0.1). The wrists' rotations are the hands' orientation, hence the low weight.
DEFAULT_WEIGHTS: Mapping[str, float] = {
    "pelvis": 1.0,
    "abdomen": 1.0,
    "neck": 0.5,
    "left_shoulder": 0.6,
    "right_shoulder": 0.6,
    "left_elbow": 0.4,
    "right_elbow": 0.4,
    "left_wrist": 0.1,
    "right_wrist": 0.1,
    "left_hip": 0.6,
    "right_hip": 0.6,
    "left_knee": 0.3,
    "right_knee": 0.3,
    "left_foot": 0.1,
    "right_foot": 0.1,
}

_PACKAGE_SKELETONS = ("data", "skeletons")


class SkeletonMapError(ValueError):
    """A skeleton YAML is malformed or does not fit a BVH file."""


class MissingJointError(SkeletonMapError):
    """A required joint is absent from the skeleton map or from the BVH it is applied to."""


@dataclass(frozen=True)
class JointMapping:
    """One report joint: the BVH joint whose rotation (relative to ``relative_to``) it stands for."""

    report_name: str
    bvh_joint: str
    #: BVH joint the rotation is measured against; None = the BVH parent of ``bvh_joint``
    relative_to: str | None
    #: perceptual weight u_j (section 2.2)
    weight: float


@dataclass(frozen=True)
class ResolvedSkeleton:
    """A skeleton map bound to one BVH file: joint indices into ``BvhMotion.joint_names``."""

    skeleton: SkeletonMap
    #: report names of the joints present, in :data:`REPORT_JOINTS` order
    joint_names: tuple[str, ...]
    #: (K,) BVH index of each joint
    joint_indices: np.ndarray
    #: (K,) BVH index of the joint each rotation is relative to (-1 = world)
    relative_indices: np.ndarray
    #: (K,) perceptual weights u_j
    weights: np.ndarray
    #: report point name -> BVH joint index (left_hand, right_hand, head when present)
    point_indices: Mapping[str, int]
    #: optional report joints/points that the map names but the BVH lacks
    missing_optional: tuple[str, ...] = ()


@dataclass(frozen=True)
class SkeletonMap:
    """The mapping read from one skeleton YAML (see the module docstring for the format)."""

    name: str
    #: the YAML file it was read from (or a description), named in every error
    source: str
    #: factor from BVH position units to metres (0.01 for centimetres)
    scale_to_metres: float
    joints: Mapping[str, JointMapping]
    points: Mapping[str, str]
    description: str = ""
    units: str = ""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> SkeletonMap:
        if not isinstance(data, Mapping):
            raise SkeletonMapError(f"{source}: expected a YAML mapping at top level, got {type(data).__name__}")
        known = {"name", "description", "units", "scale_to_metres", "joints", "points"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SkeletonMapError(f"{source}: unknown top-level keys {unknown}; expected some of {sorted(known)}")
        name = data.get("name")
        if not isinstance(name, str) or not name:
            raise SkeletonMapError(f"{source}: field 'name' must be a non-empty string, got {name!r}")
        scale = data.get("scale_to_metres")
        if isinstance(scale, bool) or not isinstance(scale, int | float) or not (scale > 0 and math.isfinite(scale)):
            raise SkeletonMapError(f"{source}: field 'scale_to_metres' must be a positive number, got {scale!r}")

        raw_joints = data.get("joints")
        if not isinstance(raw_joints, Mapping):
            raise SkeletonMapError(f"{source}: field 'joints' must be a mapping, got {type(raw_joints).__name__}")
        joints: dict[str, JointMapping] = {}
        for report_name, entry in raw_joints.items():
            if report_name not in REPORT_JOINTS:
                raise SkeletonMapError(
                    f"{source}: joints.{report_name} is not a report joint; expected one of {list(REPORT_JOINTS)}"
                )
            if entry is None:  # explicitly absent (optional joints only; checked below)
                continue
            if isinstance(entry, str):
                entry = {"bvh": entry}
            if not isinstance(entry, Mapping) or not isinstance(entry.get("bvh"), str):
                raise SkeletonMapError(
                    f"{source}: joints.{report_name} must be a BVH joint name or a mapping with 'bvh', got {entry!r}"
                )
            bad_keys = sorted(set(entry) - {"bvh", "relative_to", "weight"})
            if bad_keys:
                raise SkeletonMapError(
                    f"{source}: joints.{report_name} has unknown keys {bad_keys}; expected bvh, relative_to, weight"
                )
            relative_to = entry.get("relative_to")
            if relative_to is not None and not isinstance(relative_to, str):
                raise SkeletonMapError(f"{source}: joints.{report_name}.relative_to must be a joint name")
            weight = entry.get("weight", DEFAULT_WEIGHTS[report_name])
            if isinstance(weight, bool) or not isinstance(weight, int | float) or not (
                weight >= 0 and math.isfinite(weight)
            ):
                raise SkeletonMapError(
                    f"{source}: joints.{report_name}.weight must be a non-negative number, got {weight!r}"
                )
            joints[report_name] = JointMapping(report_name, entry["bvh"], relative_to, float(weight))

        raw_points = data.get("points")
        if not isinstance(raw_points, Mapping):
            raise SkeletonMapError(f"{source}: field 'points' must be a mapping, got {type(raw_points).__name__}")
        points: dict[str, str] = {}
        for point_name, bvh_joint in raw_points.items():
            if point_name not in REPORT_POINTS:
                raise SkeletonMapError(
                    f"{source}: points.{point_name} is not a report point; expected one of {list(REPORT_POINTS)}"
                )
            if bvh_joint is None:
                continue
            if not isinstance(bvh_joint, str):
                raise SkeletonMapError(f"{source}: points.{point_name} must be a BVH joint name, got {bvh_joint!r}")
            points[point_name] = bvh_joint

        missing = sorted(REQUIRED_JOINTS - set(joints) - set(points))
        if missing:
            raise MissingJointError(
                f"{source}: required report joints {missing} are not mapped; mapped are "
                f"{sorted(joints) + sorted(points)}"
            )
        return cls(
            name=name,
            source=source,
            scale_to_metres=float(scale),
            joints=joints,
            points=points,
            description=str(data.get("description", "")),
            units=str(data.get("units", "")),
        )

    @classmethod
    def from_yaml(cls, path: str | Path) -> SkeletonMap:
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError as exc:
            raise SkeletonMapError(f"{path}: not valid YAML ({exc})") from None
        return cls.from_dict(data, source=str(path))

    def bvh_joints_used(self) -> set[str]:
        """Every BVH joint name the map refers to."""
        used = {m.bvh_joint for m in self.joints.values()}
        used |= {m.relative_to for m in self.joints.values() if m.relative_to is not None}
        return used | set(self.points.values())

    def missing_in(self, motion: BvhMotion) -> dict[str, str]:
        """Report joint/point -> BVH name, for every mapped name ``motion`` lacks."""
        present = set(motion.joint_names)
        missing: dict[str, str] = {}
        for mapping in self.joints.values():
            for bvh_name in (mapping.bvh_joint, mapping.relative_to):
                if bvh_name is not None and bvh_name not in present:
                    missing[mapping.report_name] = bvh_name
        for point_name, bvh_name in self.points.items():
            if bvh_name not in present:
                missing[point_name] = bvh_name
        return missing

    def resolve(self, motion: BvhMotion) -> ResolvedSkeleton:
        """Bind the map to ``motion``; optional joints it lacks are dropped, required ones raise."""
        missing = self.missing_in(motion)
        required_missing = sorted(name for name in missing if name in REQUIRED_JOINTS)
        if required_missing:
            details = ", ".join(f"{name} -> {missing[name]!r}" for name in required_missing)
            raise MissingJointError(
                f"skeleton map {self.source} does not fit {motion.source}: required joints {details} "
                f"are not in the BVH; available joint names: {motion.joint_names}"
            )
        index = {name: j for j, name in enumerate(motion.joint_names)}
        names, joint_idx, rel_idx, weights = [], [], [], []
        for report_name in REPORT_JOINTS:
            mapping = self.joints.get(report_name)
            if mapping is None or report_name in missing:
                continue
            j = index[mapping.bvh_joint]
            rel = index[mapping.relative_to] if mapping.relative_to is not None else int(motion.parents[j])
            if rel >= 0 and not _is_ancestor(motion.parents, rel, j):
                raise SkeletonMapError(
                    f"{self.source}: joints.{report_name}.relative_to {mapping.relative_to!r} is not an "
                    f"ancestor of {mapping.bvh_joint!r} in {motion.source}"
                )
            names.append(report_name)
            joint_idx.append(j)
            rel_idx.append(rel)
            weights.append(mapping.weight)
        point_indices = {p: index[b] for p, b in self.points.items() if p not in missing}
        return ResolvedSkeleton(
            skeleton=self,
            joint_names=tuple(names),
            joint_indices=np.array(joint_idx, dtype=int),
            relative_indices=np.array(rel_idx, dtype=int),
            weights=np.array(weights, dtype=float),
            point_indices=point_indices,
            missing_optional=tuple(sorted(missing)),
        )


def _is_ancestor(parents: np.ndarray, ancestor: int, joint: int) -> bool:
    j = int(parents[joint])
    while j >= 0:
        if j == ancestor:
            return True
        j = int(parents[j])
    return False


def available_skeleton_maps() -> list[str]:
    """Names of the skeleton maps shipped in ``gesture_motion/data/skeletons``."""
    folder = importlib.resources.files("gesture_motion").joinpath(*_PACKAGE_SKELETONS)
    return sorted(entry.name[: -len(".yaml")] for entry in folder.iterdir() if entry.name.endswith(".yaml"))


def load_skeleton_map(name_or_path: str | Path) -> SkeletonMap:
    """A shipped skeleton map by name (``"genea2023"``) or any YAML file by path."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith((".yaml", ".yml")) or "/" in text:
        return SkeletonMap.from_yaml(name_or_path)
    resource = importlib.resources.files("gesture_motion").joinpath(*_PACKAGE_SKELETONS, f"{text}.yaml")
    if not resource.is_file():
        raise SkeletonMapError(f"no shipped skeleton map named {text!r}; available: {available_skeleton_maps()}")
    try:
        data = yaml.safe_load(resource.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise SkeletonMapError(f"{resource}: not valid YAML ({exc})") from None
    return SkeletonMap.from_dict(data, source=str(resource))


def detect_skeleton_map(
    motion: BvhMotion, candidates: Iterable[str | Path | SkeletonMap] | None = None
) -> SkeletonMap:
    """The candidate map (default: all shipped ones) all of whose BVH joint names exist in ``motion``.

    If several fit, the one mapping the most joints wins (ties: first in order). If none fits fully, the
    map lacking the fewest joints among those that lack only optional ones (legs, head). Raises
    :class:`MissingJointError` listing, for every candidate, the names the BVH lacks.
    """
    maps = [
        c if isinstance(c, SkeletonMap) else load_skeleton_map(c)
        for c in (available_skeleton_maps() if candidates is None else candidates)
    ]
    fitting = [m for m in maps if not m.missing_in(motion)]
    if fitting:
        return max(fitting, key=lambda m: len(m.bvh_joints_used()))
    # second choice: maps that lack only optional joints (e.g. legs of an upper-body capture)
    partial = [m for m in maps if not REQUIRED_JOINTS & set(m.missing_in(motion))]
    if partial:
        return min(partial, key=lambda m: len(m.missing_in(motion)))
    report = "; ".join(f"{m.name} lacks {sorted(set(m.missing_in(motion).values()))}" for m in maps)
    raise MissingJointError(
        f"no skeleton map fits {motion.source} ({report or 'no candidates'}); "
        f"its joints are {motion.joint_names}. Write a skeleton YAML for it (see gesture_motion.skeleton)."
    )
