"""The project character's own BVH skeleton, derived from its URDF (``urdf/gesture_humanoid.urdf``).

Motion made for the character (the synthetic corpus, synthesised gestures) is written as an ordinary BVH
file on this skeleton, so :mod:`gesture_motion.bvh`, :mod:`gesture_motion.kinematics` and
:mod:`gesture_motion.segmentation` treat it exactly like a motion-capture corpus (report sections 2.1-2.2);
its skeleton map is the shipped ``data/skeletons/gesture_humanoid.yaml``.

How the URDF becomes a BVH hierarchy:

* axes: URDF frames follow REP 103 (x forward, y left, z up); BVH is Y-up. The URDF's design maps
  BVH Z -> URDF x, BVH X -> URDF y, BVH Y -> URDF z (a cyclic renaming, so handedness is kept), hence a
  URDF vector (x, y, z) is the BVH vector (y, z, x) (:func:`urdf_to_bvh`);
* joints: a chain of revolute joints ``<g>_x`` -> ``<g>_y`` -> ``<g>_z`` joined by massless intermediate
  links (zero origins between them) is one spherical BVH joint ``<g>`` with channels
  ``Zrotation Xrotation Yrotation``: the hinge nearest the parent (URDF x = BVH Z) is applied first, as
  BVH applies channels in the order listed, so the three channel values are the three hinge angles in
  degrees. A single revolute joint (the elbow, axis -z on the left) is a BVH joint whose channel about the
  hinge axis carries the angle (sign included) and whose other two channels stay 0. A fixed joint (hips,
  knees, ankles: the character's legs do not move) is a BVH joint whose channels stay 0. The URDF's root
  fixed joint (world -> pelvis) is the BVH ``ROOT pelvis`` with six channels (position then Z X Y);
* OFFSETs: the URDF joint origins (all URDF origins have zero rpy, which the derivation checks), in
  centimetres (:data:`UNITS_PER_METRE`), converted to BVH axes;
* End Sites at the far end of each leaf link (hand tips, top of the head, toes), for drawing only.

Because the conversion is a rigid renaming of axes, forward kinematics of a BVH frame equals the URDF's
forward kinematics at the same hinge angles (tested in ``test/gesture_motion/test_character_skeleton.py``).
Joint limits come from the URDF ``<limit>`` tags; :meth:`CharacterSkeleton.clip_to_limits` enforces them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture_motion.bvh import BvhMotion
from gesture_motion.character import default_urdf_path

#: BVH position units per metre: the character's BVH files are in centimetres (like GENEA's)
UNITS_PER_METRE = 100.0
#: name of the shipped skeleton map (``data/skeletons/gesture_humanoid.yaml``) for this skeleton
SKELETON_MAP_NAME = "gesture_humanoid"

_ROTATION_ORDER = ("Zrotation", "Xrotation", "Yrotation")
_ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", *_ROTATION_ORDER)
# URDF axis index (x, y, z) -> BVH rotation channel about the same physical axis
_BVH_CHANNEL_OF_URDF_AXIS = ("Zrotation", "Xrotation", "Yrotation")


class CharacterSkeletonError(ValueError):
    """The URDF does not have the structure the BVH derivation relies on (message names file and joint)."""


def urdf_to_bvh(vectors: np.ndarray) -> np.ndarray:
    """URDF-frame vectors (..., 3) as BVH-frame vectors: (x, y, z) -> (y, z, x)."""
    return np.asarray(vectors, dtype=float)[..., [1, 2, 0]]


def bvh_to_urdf(vectors: np.ndarray) -> np.ndarray:
    """Inverse of :func:`urdf_to_bvh`: (X, Y, Z) -> (Z, X, Y)."""
    return np.asarray(vectors, dtype=float)[..., [2, 0, 1]]


@dataclass(frozen=True)
class HingeChannel:
    """One URDF revolute joint carried by one BVH rotation channel: channel degrees = sign * deg(angle)."""

    urdf_joint: str
    channel: str
    sign: float


@dataclass(frozen=True)
class HingeLimit:
    """URDF ``<limit>`` of a revolute joint (rad, rad/s)."""

    lower: float
    upper: float
    velocity: float


@dataclass(frozen=True)
class CharacterSkeleton:
    """BVH hierarchy of the character and how its channels map to the URDF hinges.

    Joints are in depth-first order (parents first), as :func:`gesture_motion.bvh.write_bvh` needs.
    """

    joint_names: tuple[str, ...]
    #: index of each joint's parent (-1 for the root)
    parents: np.ndarray
    #: (J, 3) OFFSETs in metres, BVH axes
    offsets_m: np.ndarray
    #: URDF hinges carried by each joint's rotation channels
    hinges: tuple[tuple[HingeChannel, ...], ...]
    #: URDF revolute joint -> limits
    limits: Mapping[str, HingeLimit]
    #: (joint index, offset in metres, BVH axes) of each End Site
    end_sites: tuple[tuple[int, tuple[float, float, float]], ...]
    #: the URDF it was derived from
    source: str

    @property
    def hinge_names(self) -> tuple[str, ...]:
        """Every URDF revolute joint, in BVH channel order: the column order of hinge-angle arrays."""
        return tuple(h.urdf_joint for joint in self.hinges for h in joint)

    @property
    def channels(self) -> list[tuple[str, ...]]:
        return [_ROOT_CHANNELS if p < 0 else _ROTATION_ORDER for p in self.parents]

    def lower_upper(self) -> tuple[np.ndarray, np.ndarray]:
        """(H,) lower and upper limits (rad) in :attr:`hinge_names` order."""
        lower = np.array([self.limits[n].lower for n in self.hinge_names])
        upper = np.array([self.limits[n].upper for n in self.hinge_names])
        return lower, upper

    def clip_to_limits(self, angles: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(F, H) hinge angles clamped into [lower + margin, upper - margin]."""
        lower, upper = self.lower_upper()
        return np.clip(np.asarray(angles, dtype=float), lower + margin, upper - margin)

    def angles_array(self, angles: Mapping[str, float | np.ndarray], n_frames: int) -> np.ndarray:
        """(F, H) array from ``{urdf joint: angle(s) in rad}``; joints not given are 0 (the T-pose)."""
        unknown = sorted(set(angles) - set(self.hinge_names))
        if unknown:
            raise KeyError(f"{self.source}: {unknown} are not revolute joints; known: {list(self.hinge_names)}")
        out = np.zeros((n_frames, len(self.hinge_names)))
        for k, name in enumerate(self.hinge_names):
            if name in angles:
                out[:, k] = np.broadcast_to(np.asarray(angles[name], dtype=float), (n_frames,))
        return out

    def motion(self, hinge_angles: np.ndarray, frame_time: float, source: str = "<character motion>") -> BvhMotion:
        """A BVH motion from (F, H) hinge angles in rad (columns in :attr:`hinge_names` order).

        The root stays at its URDF place (the pelvis is fixed to the world), so every frame's root
        position channels repeat the root OFFSET.
        """
        q = np.asarray(hinge_angles, dtype=float)
        if q.ndim != 2 or q.shape[1] != len(self.hinge_names):
            raise ValueError(f"hinge_angles must be (frames, {len(self.hinge_names)}) in hinge_names order, "
                             f"got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("hinge_angles contain nan or inf")
        n_frames = q.shape[0]
        offsets = self.offsets_m * UNITS_PER_METRE
        columns: list[np.ndarray] = []
        column = 0
        for j, joint_hinges in enumerate(self.hinges):
            values = np.zeros((n_frames, 6 if self.parents[j] < 0 else 3))
            if self.parents[j] < 0:
                values[:, :3] = offsets[j]
            rotation_names = self.channels[j][-3:]
            for hinge in joint_hinges:
                values[:, len(values[0]) - 3 + rotation_names.index(hinge.channel)] = (
                    hinge.sign * np.degrees(q[:, column])
                )
                column += 1
            columns.append(values)
        return BvhMotion(
            joint_names=list(self.joint_names),
            parents=self.parents.copy(),
            offsets=offsets,
            channels=self.channels,
            frame_time=frame_time,
            frames=np.concatenate(columns, axis=1),
            end_site_parents=[j for j, _ in self.end_sites],
            end_site_offsets=np.array([o for _, o in self.end_sites]).reshape(-1, 3) * UNITS_PER_METRE,
            source=source,
        )

    def hinge_angles(self, motion: BvhMotion) -> np.ndarray:
        """(F, H) hinge angles in rad of a BVH motion on this skeleton (inverse of :meth:`motion`).

        Channels that carry no hinge must be 0 (the character cannot move there); a motion of another
        skeleton raises ValueError naming the first mismatch.
        """
        if list(motion.joint_names) != list(self.joint_names):
            raise ValueError(f"{motion.source}: joints {motion.joint_names} are not the character's "
                             f"{list(self.joint_names)}")
        out = np.zeros((motion.n_frames, len(self.hinge_names)))
        column = 0
        for j, joint_hinges in enumerate(self.hinges):
            values = motion.joint_channels(j)
            names = list(motion.channels[j])
            used = set()
            for hinge in joint_hinges:
                k = names.index(hinge.channel)
                used.add(k)
                out[:, column] = np.radians(values[:, k]) * hinge.sign
                column += 1
            for k, name in enumerate(names):
                if name.endswith("rotation") and k not in used and np.any(np.abs(values[:, k]) > 1e-6):
                    raise ValueError(f"{motion.source}: {self.joint_names[j]}.{name} moves but the character "
                                     "has no hinge there")
        return out


@dataclass
class _UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    xyz: np.ndarray
    axis: np.ndarray
    limit: HingeLimit | None


def _vector(element: ET.Element | None, attribute: str, default: str, where: str) -> np.ndarray:
    text = default if element is None else element.get(attribute, default)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise CharacterSkeletonError(f"{where}: {attribute}={text!r} is not three numbers") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise CharacterSkeletonError(f"{where}: {attribute}={text!r} is not three finite numbers")
    return values


def _read_urdf(path: Path) -> tuple[dict[str, _UrdfJoint], dict[str, ET.Element]]:
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as error:
        raise CharacterSkeletonError(f"{path}: not a readable URDF ({error})") from None
    links = {link.get("name", ""): link for link in root.findall("link")}
    joints: dict[str, _UrdfJoint] = {}
    for element in root.findall("joint"):
        name = element.get("name", "")
        where = f"{path}: joint {name!r}"
        kind = element.get("type", "")
        if kind not in ("fixed", "revolute"):
            raise CharacterSkeletonError(f"{where}: type {kind!r} has no BVH counterpart (expected fixed or revolute)")
        parent, child = element.find("parent"), element.find("child")
        if parent is None or child is None:
            raise CharacterSkeletonError(f"{where}: missing <parent> or <child>")
        origin = element.find("origin")
        if np.any(_vector(origin, "rpy", "0 0 0", where) != 0):
            raise CharacterSkeletonError(f"{where}: origin rpy must be 0 0 0 (joint frames aligned with the world "
                                         "at the zero pose), as the BVH derivation assumes")
        limit = None
        if kind == "revolute":
            limit_element = element.find("limit")
            if limit_element is None:
                raise CharacterSkeletonError(f"{where}: revolute joint without <limit>")
            try:
                limit = HingeLimit(float(limit_element.get("lower", "nan")), float(limit_element.get("upper", "nan")),
                                   float(limit_element.get("velocity", "inf")))
            except ValueError:
                raise CharacterSkeletonError(f"{where}: <limit> values are not numbers") from None
            if not limit.lower <= limit.upper:
                raise CharacterSkeletonError(f"{where}: <limit lower={limit.lower} upper={limit.upper}> is not a range")
        joints[name] = _UrdfJoint(name, kind, parent.get("link", ""), child.get("link", ""),
                                  _vector(origin, "xyz", "0 0 0", where),
                                  _vector(element.find("axis"), "xyz", "1 0 0", where), limit)
    return joints, links


def _hinge_channel(joint: _UrdfJoint, path: Path) -> HingeChannel:
    nonzero = np.flatnonzero(np.abs(joint.axis) > 1e-12)
    if len(nonzero) != 1 or abs(abs(joint.axis[nonzero[0]]) - 1.0) > 1e-9:
        raise CharacterSkeletonError(f"{path}: joint {joint.name!r} axis {joint.axis.tolist()} is not a unit "
                                     "coordinate axis; a BVH channel rotates about one axis")
    k = int(nonzero[0])
    return HingeChannel(joint.name, _BVH_CHANNEL_OF_URDF_AXIS[k], float(np.sign(joint.axis[k])))


def _leaf_tip(link: ET.Element | None) -> tuple[float, float, float]:
    """End Site of a leaf link: twice the centre of its farthest collision shape (the far end of a segment
    whose shape starts at the joint: hand tip, top of the head, toes), in BVH axes."""
    centres = [np.zeros(3)]
    if link is not None:
        centres += [_vector(o, "xyz", "0 0 0", "collision") for o in link.findall("collision/origin")]
    tip = urdf_to_bvh(2.0 * max(centres, key=lambda c: float(np.linalg.norm(c))))
    return (float(tip[0]), float(tip[1]), float(tip[2]))


def load_character_skeleton(urdf_path: str | Path | None = None) -> CharacterSkeleton:
    """Derive the BVH skeleton from the character URDF (default: :func:`default_urdf_path`)."""
    path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    joints, links = _read_urdf(path)
    by_parent: dict[str, list[_UrdfJoint]] = {}
    for joint in joints.values():
        by_parent.setdefault(joint.parent, []).append(joint)
    children = {j.child for j in joints.values()}
    roots = [name for name in links if name not in children]
    if len(roots) != 1 or len(by_parent.get(roots[0], [])) != 1 or by_parent[roots[0]][0].kind != "fixed":
        raise CharacterSkeletonError(f"{path}: expected one root link fixed to one body link (world -> pelvis), "
                                     f"got roots {roots}")
    root_joint = by_parent[roots[0]][0]

    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    hinges: list[tuple[HingeChannel, ...]] = []
    limits: dict[str, HingeLimit] = {}
    end_sites: list[tuple[int, tuple[float, float, float]]] = []

    def add(name: str, parent: int, offset: np.ndarray, chain: list[_UrdfJoint], end_link: str) -> None:
        index = len(names)
        names.append(name)
        parents.append(parent)
        offsets.append(urdf_to_bvh(offset))
        channels = [_hinge_channel(j, path) for j in chain if j.kind == "revolute"]
        used = [c.channel for c in channels]
        if len(set(used)) != len(used) or used != [c for c in _ROTATION_ORDER if c in used]:
            raise CharacterSkeletonError(f"{path}: hinges {[j.name for j in chain]} do not follow the BVH "
                                         "Z X Y order (URDF x -> y -> z)")
        hinges.append(tuple(channels))
        for j in chain:
            if j.limit is not None:
                limits[j.name] = j.limit
        child_joints = by_parent.get(end_link, [])
        if not child_joints:
            end_sites.append((index, _leaf_tip(links.get(end_link))))
        for child in child_joints:
            walk(child, index)

    def walk(first: _UrdfJoint, parent: int) -> None:
        chain = [first]
        group = first.name[:-2] if first.kind == "revolute" and first.name.endswith("_x") else None
        # follow <g>_y, <g>_z through the intermediate links (zero origins) of one spherical joint
        for axis_name in ("y", "z"):
            if group is None:
                break
            nxt = [j for j in by_parent.get(chain[-1].child, []) if j.name == f"{group}_{axis_name}"]
            if not nxt:
                break
            if np.any(nxt[0].xyz != 0) or len(by_parent.get(chain[-1].child, [])) != 1:
                raise CharacterSkeletonError(f"{path}: joint {nxt[0].name!r} must sit at the origin of the "
                                             f"intermediate link {chain[-1].child!r} (one spherical joint)")
            chain.append(nxt[0])
        add(group or first.name, parent, first.xyz, chain, chain[-1].child)

    add(root_joint.child, -1, root_joint.xyz, [], root_joint.child)
    return CharacterSkeleton(
        joint_names=tuple(names),
        parents=np.array(parents, dtype=int),
        offsets_m=np.array(offsets, dtype=float).reshape(-1, 3),
        hinges=tuple(hinges),
        limits=limits,
        end_sites=tuple(end_sites),
        source=str(path),
    )


def rest_pose_angles(skeleton: CharacterSkeleton, pose: Mapping[str, float]) -> np.ndarray:
    """(H,) hinge angles of a ``{urdf joint: rad}`` pose (e.g. the rest-pose YAML), 0 where not given."""
    return skeleton.angles_array(pose, 1)[0]


def degrees_within_limits(skeleton: CharacterSkeleton, motion: BvhMotion, tolerance_rad: float = 1e-4) -> bool:
    """True if every hinge angle of ``motion`` lies inside the URDF limits (widened by the tolerance)."""
    q = skeleton.hinge_angles(motion)
    lower, upper = skeleton.lower_upper()
    return bool(np.all(q >= lower - tolerance_rad) and np.all(q <= upper + tolerance_rad))


def hinge_columns(skeleton: CharacterSkeleton, names: Sequence[str]) -> np.ndarray:
    """Column indices of URDF joints ``names`` in hinge-angle arrays; KeyError naming an unknown joint."""
    index = {n: k for k, n in enumerate(skeleton.hinge_names)}
    missing = [n for n in names if n not in index]
    if missing:
        raise KeyError(f"{skeleton.source}: no revolute joints {missing}; known: {list(skeleton.hinge_names)}")
    return np.array([index[n] for n in names], dtype=int)


__all__ = [
    "SKELETON_MAP_NAME",
    "UNITS_PER_METRE",
    "CharacterSkeleton",
    "CharacterSkeletonError",
    "HingeChannel",
    "HingeLimit",
    "bvh_to_urdf",
    "default_urdf_path",
    "degrees_within_limits",
    "hinge_columns",
    "load_character_skeleton",
    "rest_pose_angles",
    "urdf_to_bvh",
]
