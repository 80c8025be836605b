"""The motion planner's library of animation segments (Levine 2009, sections 7.2 and 7.3).

Section 7.2: "The library consists of animation segments produced using the algorithm described in
Section 2.2. For each segment, the library contains the actual frames of the corresponding animation as
well as the motion parameters." Section 8.1 adds that the library may come from another person or an
artist, so it is built from *any* BVH set plus a skeleton map (:func:`build_library_from_bvh`), or from
plain arrays (:meth:`SegmentLibrary.from_takes`, used for synthetic libraries in tests).

For every segment the library stores

* its frames: parent-relative rotations of the mapped report joints (quaternions x, y, z, w), the
  world rotations composed from them down the report skeleton (:data:`REPORT_PARENTS`), and the
  positions of both hands (metres). Frames are copied per segment and *heading-normalised*: the yaw of
  the pelvis (about ``up_axis``) at the segment's first frame is removed, so segments of takes facing
  different directions can follow each other;
* its five parameters y = (T, V, D, A, C) of section 3.3 (order of
  :attr:`gesture_motion.motion_parameters.MotionParameters.ARRAY_ORDER`, the report's y_t of 5.1);
* ``preceding`` / ``following``: the neighbouring segment in its source take (-1 at a take's ends);
* the section-7.3 summary, see :mod:`motion_planner.segment_distance`.

A segment covers frames ``[start, end)`` of its take and stores frames ``start..end`` *inclusive* (the
next segment's first frame when there is one), exactly as gesture_motion.motion_parameters samples it;
its duration is ``(n_frames - 1) * frame_time`` and playing a segment then its natural successor
reproduces the take.

Metadata a planner may read (``SegmentLibrary.metadata``, stored as JSON):

* ``"reading"``: the section-3.3 reading of V, A, C the parameters were computed with;
* ``"parameter_quantiles"`` and ``"parameter_quantiles_by_time"``: ``{"levels": [...], parameter name:
  [quantiles]}`` of the segments' parameters, per segment and weighted by segment duration
  (:func:`gesture_motion.parameter_distribution.parameter_quantiles`): the library's side of putting a
  model and its library on one scale (:mod:`motion_planner.scale_matching`);
* ``"segment_kinds"`` (:data:`SEGMENT_KINDS_KEY`, optional): one label per segment saying what motion it
  came from (a generated library's gesture kinds such as "beat", "present", "spread"; "rest" and "listen",
  :data:`REST_KINDS`, mark the low-energy segments to choose in silence); :meth:`SegmentLibrary.subset`
  keeps it aligned and :meth:`SegmentLibrary.rest_segments` reads it.

Storage: :meth:`SegmentLibrary.save` writes one ``.npz`` (arrays) with a ``metadata`` entry holding JSON
(format version, names, settings); :meth:`SegmentLibrary.load` reads it with ``allow_pickle=False`` and
raises :class:`LibraryFormatError` naming the file and the field on anything malformed.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from gesture_motion.parameter_distribution import parameter_quantiles
from motion_planner.blending import local_to_world

if TYPE_CHECKING:
    from gesture_motion.motion_parameters import Reading

FORMAT_VERSION = 1

#: order of the five parameters (the report's y_t, section 5.1): T, V, D, A, C
PARAMETER_NAMES: tuple[str, ...] = (
    "temporal_extent_s",
    "log_velocity",
    "log_displacement",
    "log_acceleration",
    "log_curvature",
)

#: Parent of each report joint (section 2.1's skeleton as a tree); used to compose world rotations.
REPORT_PARENTS: dict[str, str | None] = {
    "pelvis": None,
    "abdomen": "pelvis",
    "neck": "abdomen",
    "left_shoulder": "abdomen",
    "left_elbow": "left_shoulder",
    "left_wrist": "left_elbow",
    "right_shoulder": "abdomen",
    "right_elbow": "right_shoulder",
    "right_wrist": "right_elbow",
    "left_hip": "pelvis",
    "left_knee": "left_hip",
    "left_foot": "left_knee",
    "right_hip": "pelvis",
    "right_knee": "right_hip",
    "right_foot": "right_knee",
}

#: metadata key of the per-segment kind labels (a list of N strings)
SEGMENT_KINDS_KEY = "segment_kinds"
#: the kinds of low-energy segments (resting and listening poses) a planner may choose in silence
REST_KINDS: tuple[str, ...] = ("rest", "listen")
_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


class LibraryFormatError(ValueError):
    """A library file or input is malformed; the message names the file/field, expected and got."""


@dataclass(frozen=True)
class Take:
    """One source recording, as arrays, with its gesture-phase segmentation and segment parameters.

    ``segment_edges`` are frame indices: segment k covers ``[edges[k], edges[k+1])`` (section 2.2).
    """

    name: str
    frame_time: float
    #: report joint names of the K columns (each must be in :data:`REPORT_PARENTS`)
    joint_names: tuple[str, ...]
    #: (F, K, 4) parent-relative rotations (relative to the report parent joint), quaternions x y z w
    local_rotations: np.ndarray
    #: (F, 6) positions of the left then the right hand, metres
    hand_positions: np.ndarray
    #: (S + 1,) increasing frame indices from 0 to F
    segment_edges: np.ndarray
    #: (S, 5) parameters (T, V, D, A, C) per segment
    parameters: np.ndarray
    #: (K,) perceptual weights u_j of section 2.2 (used to weigh the starting-pose distance)
    joint_weights: np.ndarray | None = None


def report_parent_indices(joint_names: Sequence[str]) -> np.ndarray:
    """(K,) index of each joint's nearest mapped report ancestor (-1 for none)."""
    index = {name: k for k, name in enumerate(joint_names)}
    parents = []
    for k, name in enumerate(joint_names):
        if name not in REPORT_PARENTS:
            raise LibraryFormatError(f"joint {name!r} is not a report joint; expected one of {list(REPORT_PARENTS)}")
        ancestor = REPORT_PARENTS[name]
        while ancestor is not None and ancestor not in index:
            ancestor = REPORT_PARENTS[ancestor]
        parent = -1 if ancestor is None else index[ancestor]
        if parent >= k:
            raise LibraryFormatError(f"joint {name!r} must come after its parent {ancestor!r} in joint_names")
        parents.append(parent)
    return np.array(parents, dtype=int)


def heading_rotation(root_world: np.ndarray, up_axis: str = "y", forward_axis: str = "z") -> Rotation:
    """Yaw of a root orientation about ``up_axis``: the rotation taking ``forward_axis`` to its heading."""
    up, forward = _AXES[up_axis], _AXES[forward_axis]
    facing = Rotation.from_quat(root_world).apply(forward)
    facing = facing - np.dot(facing, up) * up
    if np.linalg.norm(facing) < 1e-9:  # looking straight up or down: no heading to remove
        return Rotation.identity()
    yaw = math.atan2(float(np.dot(up, np.cross(forward, facing))), float(np.dot(forward, facing)))
    return Rotation.from_rotvec(yaw * up)


@dataclass
class SegmentLibrary:
    """Segments with frames, parameters, take links and summaries; see the module docstring."""

    joint_names: tuple[str, ...]
    joint_parents: np.ndarray
    joint_weights: np.ndarray
    frame_time: float
    #: (F_total, K, 4) parent-relative rotations of all stored frames
    local_rotations: np.ndarray
    #: (F_total, K, 4) world rotations (heading-normalised, composed down REPORT_PARENTS)
    world_rotations: np.ndarray
    #: (F_total, 6) hand positions (heading-normalised), metres
    hand_positions: np.ndarray
    #: (N,) first stored frame of each segment and (N,) number of stored frames
    frame_start: np.ndarray
    frame_count: np.ndarray
    #: (N, 5) parameters in :data:`PARAMETER_NAMES` order
    parameters: np.ndarray
    #: (N,) neighbouring segment in the same take, -1 at the take's first / last segment
    preceding: np.ndarray
    following: np.ndarray
    #: (N,) take of each segment and its start time in the take (s)
    take_index: np.ndarray
    source_start_s: np.ndarray
    take_names: tuple[str, ...]
    up_axis: str = "y"
    forward_axis: str = "z"
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.frame_start)
        for name in ("frame_count", "preceding", "following", "take_index", "source_start_s"):
            if np.asarray(getattr(self, name)).shape != (n,):
                got = np.shape(getattr(self, name))
                raise LibraryFormatError(f"library field {name!r}: expected ({n},), got {got}")
        if self.parameters.shape != (n, len(PARAMETER_NAMES)):
            raise LibraryFormatError(f"library field 'parameters': expected ({n}, 5), got {self.parameters.shape}")
        if n and np.any(self.frame_count < 1):
            raise LibraryFormatError("library field 'frame_count': every segment needs at least one frame")
        total = self.local_rotations.shape[0]
        if n and int(np.max(self.frame_start + self.frame_count)) > total:
            raise LibraryFormatError(f"library segments reference frames beyond the {total} stored")
        for name in ("preceding", "following"):
            links = np.asarray(getattr(self, name))
            if np.any((links < -1) | (links >= n)):
                raise LibraryFormatError(f"library field {name!r}: indices must be -1 or in [0, {n})")
        if not np.all(np.isfinite(self.parameters)):
            raise LibraryFormatError("library field 'parameters': contains nan or inf")

    # ---- basic views -------------------------------------------------------------------------------
    @property
    def n_segments(self) -> int:
        return len(self.frame_start)

    @property
    def duration_s(self) -> np.ndarray:
        """(N,) segment durations (n_frames - 1) * frame_time, seconds (the summary's "length")."""
        return np.asarray((self.frame_count - 1) * self.frame_time, dtype=float)

    @property
    def segment_kinds(self) -> list[str] | None:
        """The per-segment kind labels (``metadata["segment_kinds"]``), or None if the library has none."""
        kinds = self.metadata.get(SEGMENT_KINDS_KEY)
        if kinds is None:
            return None
        if not isinstance(kinds, list) or len(kinds) != self.n_segments:
            raise LibraryFormatError(f"library metadata {SEGMENT_KINDS_KEY!r}: expected {self.n_segments} labels, "
                                     f"got {len(kinds) if isinstance(kinds, list) else type(kinds).__name__}")
        return [str(k) for k in kinds]

    def rest_segments(self) -> np.ndarray:
        """(N,) bool: segments labelled with a :data:`REST_KINDS` kind (all False without labels)."""
        kinds = self.segment_kinds
        if kinds is None:
            return np.zeros(self.n_segments, dtype=bool)
        return np.array([k in REST_KINDS for k in kinds], dtype=bool)

    def parameter_summaries(self) -> dict[str, Any]:
        """The metadata entries ``parameter_quantiles`` (per segment) and ``parameter_quantiles_by_time``."""
        return {"parameter_quantiles": parameter_quantiles(self.parameters),
                "parameter_quantiles_by_time": parameter_quantiles(self.parameters, weights=self.duration_s + 1e-9)}

    def segment_world(self, index: int) -> np.ndarray:
        s = int(self.frame_start[index])
        return self.world_rotations[s : s + int(self.frame_count[index])]

    def segment_local(self, index: int) -> np.ndarray:
        s = int(self.frame_start[index])
        return self.local_rotations[s : s + int(self.frame_count[index])]

    def segment_hands(self, index: int) -> np.ndarray:
        s = int(self.frame_start[index])
        return self.hand_positions[s : s + int(self.frame_count[index])]

    def world_at(self, index: int, time_s: float) -> np.ndarray:
        """(K, 4) world rotations of segment ``index`` at ``time_s`` into it (clamped to its span).

        Between stored frames the quaternions are blended linearly and renormalised (nlerp): at 30 fps
        consecutive frames differ by a few degrees, where nlerp and slerp agree to well under 0.1 deg.
        """
        frames = self.segment_world(index)
        position = min(max(time_s / self.frame_time, 0.0), len(frames) - 1)
        k = min(int(position), len(frames) - 1)
        fraction = position - k
        if fraction <= 0.0 or k + 1 >= len(frames):
            return frames[k].copy()
        q0, q1 = frames[k], frames[k + 1]
        sign = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -1.0, 1.0)
        blended = (1.0 - fraction) * q0 + fraction * sign * q1
        return np.asarray(blended / np.linalg.norm(blended, axis=-1, keepdims=True))

    # ---- building ----------------------------------------------------------------------------------
    @classmethod
    def from_takes(cls, takes: Sequence[Take], up_axis: str = "y", forward_axis: str = "z",
                   metadata: dict[str, Any] | None = None) -> SegmentLibrary:
        """Build from takes that share joints and frame time (heading-normalising each segment)."""
        if not takes:
            raise LibraryFormatError("cannot build a segment library from zero takes")
        if up_axis not in _AXES or forward_axis not in _AXES or up_axis == forward_axis:
            raise LibraryFormatError(f"up_axis/forward_axis must be two different axes of x, y, z, got "
                                     f"{up_axis!r}, {forward_axis!r}")
        joint_names = tuple(takes[0].joint_names)
        frame_time = float(takes[0].frame_time)
        parents = report_parent_indices(joint_names)
        root = int(np.flatnonzero(parents < 0)[0])
        weights = (np.ones(len(joint_names)) if takes[0].joint_weights is None
                   else np.asarray(takes[0].joint_weights, dtype=float))
        local_parts: list[np.ndarray] = []
        world_parts: list[np.ndarray] = []
        hand_parts: list[np.ndarray] = []
        params: list[np.ndarray] = []
        frame_start: list[int] = []
        frame_count: list[int] = []
        prec: list[int] = []
        foll: list[int] = []
        take_idx: list[int] = []
        start_s: list[float] = []
        stored = 0
        for t_i, take in enumerate(takes):
            _check_take(take, joint_names, frame_time)
            local = np.asarray(take.local_rotations, dtype=float)
            world = local_to_world(local, parents)
            edges = np.asarray(take.segment_edges, dtype=int)
            n_frames = local.shape[0]
            first_index = len(frame_start)
            for k in range(len(edges) - 1):
                a, b = int(edges[k]), min(int(edges[k + 1]), n_frames - 1)
                b = max(b, a)
                heading_inv = heading_rotation(world[a, root], up_axis, forward_axis).inv()
                seg_local = local[a : b + 1].copy()
                # the yaw lives in every joint's world rotation via the root: remove it from the root only
                seg_local[:, root] = (heading_inv * Rotation.from_quat(seg_local[:, root])).as_quat()
                seg_world = local_to_world(seg_local, parents)
                hands = np.asarray(take.hand_positions[a : b + 1], dtype=float).reshape(-1, 2, 3)
                seg_hands = heading_inv.apply(hands.reshape(-1, 3)).reshape(-1, 6)
                local_parts.append(seg_local)
                world_parts.append(seg_world)
                hand_parts.append(seg_hands)
                frame_start.append(stored)
                frame_count.append(b - a + 1)
                stored += b - a + 1
                params.append(np.asarray(take.parameters[k], dtype=float))
                index = len(frame_start) - 1
                prec.append(index - 1 if k > 0 else -1)
                foll.append(index + 1 if k < len(edges) - 2 else -1)
                take_idx.append(t_i)
                start_s.append(a * frame_time)
            if len(frame_start) == first_index:
                raise LibraryFormatError(f"take {take.name!r}: no segments")
        return cls(
            joint_names=joint_names, joint_parents=parents, joint_weights=weights, frame_time=frame_time,
            local_rotations=np.concatenate(local_parts), world_rotations=np.concatenate(world_parts),
            hand_positions=np.concatenate(hand_parts), frame_start=np.array(frame_start, dtype=int),
            frame_count=np.array(frame_count, dtype=int), parameters=np.array(params, dtype=float),
            preceding=np.array(prec, dtype=int), following=np.array(foll, dtype=int),
            take_index=np.array(take_idx, dtype=int), source_start_s=np.array(start_s, dtype=float),
            take_names=tuple(t.name for t in takes), up_axis=up_axis, forward_axis=forward_axis,
            metadata=dict(metadata or {}),
        )

    def subset(self, indices: Sequence[int] | np.ndarray) -> SegmentLibrary:
        """A library of the chosen segments (links to segments left out become -1). Frames are shared."""
        chosen = np.asarray(indices, dtype=int)
        remap = np.full(self.n_segments, -1, dtype=int)
        remap[chosen] = np.arange(len(chosen))

        def relink(links: np.ndarray) -> np.ndarray:
            linked = links[chosen]
            return np.where(linked >= 0, remap[np.maximum(linked, 0)], -1)

        metadata = dict(self.metadata)
        kinds = self.segment_kinds
        if kinds is not None:
            metadata[SEGMENT_KINDS_KEY] = [kinds[int(k)] for k in chosen]
        part = SegmentLibrary(
            self.joint_names, self.joint_parents, self.joint_weights, self.frame_time, self.local_rotations,
            self.world_rotations, self.hand_positions, self.frame_start[chosen], self.frame_count[chosen],
            self.parameters[chosen], relink(self.preceding), relink(self.following), self.take_index[chosen],
            self.source_start_s[chosen], self.take_names, self.up_axis, self.forward_axis, metadata,
        )
        if "parameter_quantiles" in metadata and part.n_segments:
            part.metadata.update(part.parameter_summaries())  # the summaries describe the segments kept
        return part

    # ---- storage -----------------------------------------------------------------------------------
    _ARRAYS = ("joint_parents", "joint_weights", "local_rotations", "world_rotations", "hand_positions",
               "frame_start", "frame_count", "parameters", "preceding", "following", "take_index",
               "source_start_s")

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (.npz: arrays plus a JSON ``metadata`` string); returns the path written."""
        path = Path(path)
        meta = {
            "format": "motion_planner.segment_library",
            "format_version": FORMAT_VERSION,
            "joint_names": list(self.joint_names),
            "parameter_names": list(PARAMETER_NAMES),
            "take_names": list(self.take_names),
            "frame_time": self.frame_time,
            "up_axis": self.up_axis,
            "forward_axis": self.forward_axis,
            "info": self.metadata,
        }
        arrays = {name: np.asarray(getattr(self, name)) for name in self._ARRAYS}
        with open(path, "wb") as handle:
            np.savez_compressed(handle, metadata=np.array(json.dumps(meta)), **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | Path) -> SegmentLibrary:
        """Read a file written by :meth:`save`; :class:`LibraryFormatError` names the file and the problem."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                contents = {name: data[name] for name in data.files}
        except FileNotFoundError:
            raise LibraryFormatError(f"{path}: no such library file") from None
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as error:
            raise LibraryFormatError(f"{path}: not a readable .npz segment library ({error})") from None
        if "metadata" not in contents:
            raise LibraryFormatError(f"{path}: missing the 'metadata' entry; expected a motion_planner library")
        try:
            meta = json.loads(str(contents["metadata"]))
        except json.JSONDecodeError as error:
            raise LibraryFormatError(f"{path}: 'metadata' is not valid JSON ({error})") from None
        if not isinstance(meta, dict) or meta.get("format") != "motion_planner.segment_library":
            raise LibraryFormatError(f"{path}: metadata.format: expected 'motion_planner.segment_library', "
                                     f"got {meta.get('format') if isinstance(meta, dict) else meta!r}")
        if meta.get("format_version") != FORMAT_VERSION:
            raise LibraryFormatError(f"{path}: metadata.format_version: expected {FORMAT_VERSION}, "
                                     f"got {meta.get('format_version')!r}")
        if meta.get("parameter_names") != list(PARAMETER_NAMES):
            raise LibraryFormatError(f"{path}: metadata.parameter_names: expected {list(PARAMETER_NAMES)}, "
                                     f"got {meta.get('parameter_names')!r}")
        missing = [name for name in cls._ARRAYS if name not in contents]
        if missing:
            raise LibraryFormatError(f"{path}: missing arrays {missing}")
        joint_names = tuple(meta.get("joint_names", []))
        k = len(joint_names)
        for name in ("local_rotations", "world_rotations"):
            shape = contents[name].shape
            if len(shape) != 3 or shape[1:] != (k, 4):
                raise LibraryFormatError(f"{path}: array {name!r}: expected (frames, {k}, 4), got {shape}")
        if contents["hand_positions"].shape != (contents["local_rotations"].shape[0], 6):
            raise LibraryFormatError(f"{path}: array 'hand_positions': expected (frames, 6), "
                                     f"got {contents['hand_positions'].shape}")
        frame_time = meta.get("frame_time")
        if not isinstance(frame_time, int | float) or not frame_time > 0:
            raise LibraryFormatError(f"{path}: metadata.frame_time: expected a positive number, got {frame_time!r}")
        try:
            return cls(
                joint_names=joint_names, frame_time=float(frame_time), take_names=tuple(meta.get("take_names", [])),
                up_axis=str(meta.get("up_axis", "y")), forward_axis=str(meta.get("forward_axis", "z")),
                metadata=dict(meta.get("info", {})),
                **{name: contents[name] for name in cls._ARRAYS},
            )
        except LibraryFormatError as error:
            raise LibraryFormatError(f"{path}: {error}") from None


def _check_take(take: Take, joint_names: tuple[str, ...], frame_time: float) -> None:
    where = f"take {take.name!r}"
    if tuple(take.joint_names) != joint_names:
        raise LibraryFormatError(f"{where}: joints {list(take.joint_names)} differ from the first take's "
                                 f"{list(joint_names)}")
    if not math.isclose(take.frame_time, frame_time, rel_tol=1e-6):
        raise LibraryFormatError(f"{where}: frame time {take.frame_time} s differs from the first take's "
                                 f"{frame_time} s (resample to one rate)")
    local = np.asarray(take.local_rotations)
    n = local.shape[0] if local.ndim == 3 else -1
    if local.ndim != 3 or local.shape[1:] != (len(joint_names), 4):
        raise LibraryFormatError(f"{where}: local_rotations: expected (frames, {len(joint_names)}, 4), "
                                 f"got {local.shape}")
    if np.asarray(take.hand_positions).shape != (n, 6):
        raise LibraryFormatError(f"{where}: hand_positions: expected ({n}, 6), got "
                                 f"{np.asarray(take.hand_positions).shape}")
    edges = np.asarray(take.segment_edges)
    if edges.ndim != 1 or len(edges) < 2 or edges[0] != 0 or edges[-1] != n or np.any(np.diff(edges) <= 0):
        raise LibraryFormatError(f"{where}: segment_edges: expected increasing frame indices from 0 to {n}, "
                                 f"got {edges.tolist() if edges.size < 20 else edges.shape}")
    if np.asarray(take.parameters).shape != (len(edges) - 1, len(PARAMETER_NAMES)):
        raise LibraryFormatError(f"{where}: parameters: expected ({len(edges) - 1}, 5), got "
                                 f"{np.asarray(take.parameters).shape}")
    if not (np.all(np.isfinite(local)) and np.all(np.isfinite(take.hand_positions))):
        raise LibraryFormatError(f"{where}: frames contain nan or inf")


def _resolve(motion: Any, skeleton: Any | None) -> tuple[Any, Any]:
    """The resolved skeleton map and forward kinematics of one BVH motion (``skeleton`` None: detected)."""
    from gesture_motion.kinematics import forward_kinematics
    from gesture_motion.skeleton import SkeletonMap, detect_skeleton_map, load_skeleton_map

    skel = (detect_skeleton_map(motion) if skeleton is None
            else load_skeleton_map(skeleton) if isinstance(skeleton, str | Path) else skeleton)
    if not isinstance(skel, SkeletonMap):
        raise LibraryFormatError(f"skeleton must be a SkeletonMap or a map name, got {type(skel).__name__}")
    return skel.resolve(motion), forward_kinematics(motion, skel.scale_to_metres)


def _local_rotations(resolved: Any, pose: Any, joint_names: Sequence[str]) -> np.ndarray:
    columns = [resolved.joint_names.index(name) for name in joint_names]
    return np.stack([
        pose.relative_rotation(int(resolved.joint_indices[c]), int(resolved.relative_indices[c])).as_quat()
        for c in columns
    ], axis=1)


def report_local_rotations(motion: Any, skeleton: Any | None = None) -> tuple[tuple[str, ...], np.ndarray]:
    """The report joints a BVH motion maps to and their (F, K, 4) parent-relative rotations (x y z w), as a
    library stores them; ``skeleton`` as in :func:`build_library_from_bvh`."""
    resolved, pose = _resolve(motion, skeleton)
    names = tuple(name for name in REPORT_PARENTS if name in resolved.joint_names)
    return names, _local_rotations(resolved, pose, names)


def build_library_from_bvh(
    sources: Sequence[str | Path | Any],
    skeleton: Any | None = None,
    segmenter: Any | None = None,
    reading: Reading = "magnitude",  # gesture_model.corpus.DEFAULT_READING: the model predicts this reading
    up_axis: str = "y",
    forward_axis: str = "z",
) -> SegmentLibrary:
    """A library from BVH files (paths or :class:`gesture_motion.bvh.BvhMotion`) and a skeleton map.

    Uses gesture_motion for everything of chapters 2-3: FK (:mod:`gesture_motion.kinematics`), the
    section-2.2 segmentation (:class:`gesture_motion.segmentation.GesturePhaseSegmenter`, fitted on all
    sources so they share one threshold) and the section-3.3 parameters
    (:func:`gesture_motion.motion_parameters.segment_parameters`). ``skeleton`` is a
    :class:`gesture_motion.skeleton.SkeletonMap` or a shipped map's name; None detects it per file.
    BVH files are Y-up with Z forward by convention (``up_axis``/``forward_axis`` otherwise).
    """
    from gesture_motion.bvh import BvhMotion, read_bvh
    from gesture_motion.kinematics import hand_positions, report_angular_velocities
    from gesture_motion.motion_parameters import segment_parameters
    from gesture_motion.segmentation import GesturePhaseSegmenter, motion_energy

    motions = [s if isinstance(s, BvhMotion) else read_bvh(s) for s in sources]
    if not motions:
        raise LibraryFormatError("build_library_from_bvh: no BVH sources given")
    prepared = []
    for motion in motions:
        resolved, pose = _resolve(motion, skeleton)
        _, omega = report_angular_velocities(motion, resolved, pose)
        prepared.append((motion, resolved, pose, motion_energy(omega, resolved.weights)))
    common = set.intersection(*(set(r.joint_names) for _, r, _, _ in prepared))
    joint_names = tuple(name for name in REPORT_PARENTS if name in common)
    segmenter = segmenter if segmenter is not None else GesturePhaseSegmenter()
    segmenter.fit([z for *_, z in prepared])
    takes = []
    for motion, resolved, pose, z in prepared:
        segments = segmenter.segment(z, motion.frame_time)
        hands = hand_positions(motion, resolved, pose)
        params = np.stack([p.as_array() for p in segment_parameters(hands, segments, reading)])
        columns = [resolved.joint_names.index(name) for name in joint_names]
        local = _local_rotations(resolved, pose, joint_names)
        edges = np.array([s.start_frame for s in segments] + [segments[-1].end_frame], dtype=int)
        takes.append(Take(name=str(motion.source), frame_time=motion.frame_time, joint_names=joint_names,
                          local_rotations=local, hand_positions=hands, segment_edges=edges, parameters=params,
                          joint_weights=resolved.weights[columns]))
    frame_times = {round(t.frame_time, 9) for t in takes}
    if len(frame_times) > 1:
        raise LibraryFormatError(f"BVH sources have different frame times {sorted(frame_times)}; resample first")
    library = SegmentLibrary.from_takes(takes, up_axis, forward_axis,
                                        metadata={"sources": [t.name for t in takes], "reading": reading})
    library.metadata.update(library.parameter_summaries())
    return library


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m motion_planner.segment_library BVH... -o library.npz [--skeleton NAME|YAML]``."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m motion_planner.segment_library",
                                     description="Build a motion-planner segment library (report 7.2) from BVH files.")
    parser.add_argument("bvh", nargs="+", type=Path, help="BVH files (one take each)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="library file to write (.npz)")
    parser.add_argument("--skeleton", default=None, help="skeleton map name or YAML (default: detect per file)")
    parser.add_argument("--reading", choices=("printed", "magnitude"), default="magnitude",
                        help="section-3.3 reading of V, A, C (see gesture_motion.motion_parameters)")
    args = parser.parse_args(argv)
    library = build_library_from_bvh(args.bvh, skeleton=args.skeleton, reading=args.reading)
    library.save(args.output)
    print(f"{args.output}: {library.n_segments} segments from {len(library.take_names)} takes, "
          f"{library.local_rotations.shape[0]} frames, joints {', '.join(library.joint_names)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
