"""A motion library from a corpus's BVH files, retargeted onto the character (report sections 7.2, 8.1).

Section 8.1: the library may come from another person's motion. Played on the project's character, its
segments should be judged as the character will perform them: with the character's joint limits, its arm
lengths and its body in the way. :func:`build_corpus_library` therefore

1. reads each BVH with its skeleton map and takes the report joints' parent-relative rotations
   (:func:`motion_planner.segment_library.report_local_rotations`);
2. turns them into the character's hinge angles by bone directions
   (:func:`gesture_motion.retarget.retarget_to_character_angles`: torso, arms and head point where the
   source's do; the wrists keep the source's relative rotations through the character's joint map),
   clamped into the URDF's position limits;
3. moves frames whose forearm or hand enters the body (or the other arm) out of it
   (:func:`gesture_motion.character_gestures.clear_of_body`), smoothing the correction over
   :data:`CORRECTION_SMOOTHING_S` so it adds no jerk;
4. writes the result as BVH on the character's skeleton and builds the library from that
   (:func:`motion_planner.segment_library.build_library_from_bvh`), so segmentation and the five
   parameters are measured on the character's own hands; segments that still have a colliding frame are
   left out.

Segments whose hands move slower than 0.1 m/s on average (:data:`REST_LOG_VELOCITY`) are labelled "rest",
the others "gesture" (``metadata["segment_kinds"]``). The library's metadata records the sources
(``retargeted_from``), the collision counts and the parameter quantiles (per segment and by time), which
the planner compares with the model's (:mod:`motion_planner.scale_matching`).
``python -m motion_planner.corpus_library BVH|DIR ... -o OUT.npz`` builds one and prints its size and quantiles.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from gesture_motion.motion_parameters import Reading
from motion_planner.segment_library import (
    PARAMETER_NAMES,
    SEGMENT_KINDS_KEY,
    LibraryFormatError,
    SegmentLibrary,
    build_library_from_bvh,
    report_local_rotations,
)

CORRECTION_SMOOTHING_S = 0.1
#: a segment of recorded motion whose hands move slower than this on average (log m/s, 0.1 m/s) is
#: labelled "rest" in ``metadata["segment_kinds"]``, the others "gesture"
REST_LOG_VELOCITY = -2.3


def retarget_to_character(motion: Any, skeleton: Any | None = None) -> tuple[Any, dict[str, int]]:
    """One BVH motion as a BVH motion of the character (hinge angles within limits, limbs out of the body),
    and counts: ``frames``, ``frames_moved`` (collision corrections), ``frames_colliding`` (still, after)."""
    from gesture_motion.character_gestures import clear_of_body
    from gesture_motion.character_skeleton import load_character_skeleton
    from gesture_motion.joint_limits import load_joint_limits
    from gesture_motion.retarget import angle_columns, retarget_to_character_angles, source_positions
    from gesture_motion.self_collision import SelfCollisionChecker
    from gesture_motion.skeleton import detect_skeleton_map, load_skeleton_map
    from motion_planner.joint_map import load_joint_map

    skeleton_map = (detect_skeleton_map(motion) if skeleton is None
                    else load_skeleton_map(skeleton) if isinstance(skeleton, str | Path) else skeleton)
    character = load_character_skeleton()
    limits = load_joint_limits(character.source)
    # wrists (and any joint the bone directions do not fix) keep the source's relative rotations
    joint_map = load_joint_map("character")
    names, local = report_local_rotations(motion, skeleton_map)
    copied = joint_map.to_joint_positions(local, names)
    copied = copied[:, [joint_map.joint_names.index(n) for n in limits.names]]
    positions, head_point, head_forward = source_positions(motion, skeleton_map.resolve(motion))
    bounds = {n: (float(lo), float(hi)) for n, lo, hi in zip(limits.names, limits.lower, limits.upper, strict=True)}
    q = angle_columns(retarget_to_character_angles(positions, head_point, head_forward, bounds), limits.names, copied)
    q = np.clip(q, limits.lower + 0.01, limits.upper - 0.01)
    checker = SelfCollisionChecker(character.source)
    to_checker = [limits.names.index(n) for n in checker.joint_names]
    fixed = q.copy()
    moved = 0
    for f in range(len(q)):
        fixed[f], steps = clear_of_body(q[f], limits, checker)
        moved += steps > 0
    if moved:
        correction = gaussian_filter1d(fixed - q, CORRECTION_SMOOTHING_S / motion.frame_time, axis=0, mode="nearest")
        # smoothing spreads a correction but also lowers its peak: keep at least the frame's own correction
        correction = np.where(np.abs(fixed - q) > np.abs(correction), fixed - q, correction)
        q = np.clip(q + correction, limits.lower, limits.upper)
    colliding = checker.colliding_frames(q[:, to_checker])
    hinge = [limits.names.index(n) for n in character.hinge_names]
    name = Path(str(motion.source)).name
    out = character.motion(q[:, hinge], motion.frame_time, source=f"{name} (retargeted to the character)")
    return out, {"frames": len(q), "frames_moved": int(moved), "frames_colliding": int(colliding.sum())}


def segments_clear_of(library: SegmentLibrary, flagged: Sequence[np.ndarray]) -> list[int]:
    """Segments none of whose frames is flagged; ``flagged[t]`` is a (F,) bool per frame of take t."""
    keep = []
    for k in range(library.n_segments):
        start = round(float(library.source_start_s[k]) / library.frame_time)
        if not np.any(flagged[int(library.take_index[k])][start:start + int(library.frame_count[k])]):
            keep.append(k)
    return keep


def build_corpus_library(sources: Sequence[str | Path | Any], skeleton: Any | None = None,
                         reading: Reading = "magnitude", retarget: bool = True) -> SegmentLibrary:
    """A library from BVH files (paths, folders of ``*.bvh`` or parsed motions), retargeted onto the character
    (``retarget`` False: built on the source skeleton as it is, :func:`build_library_from_bvh`)."""
    from gesture_motion.bvh import BvhMotion, read_bvh
    from gesture_motion.character_skeleton import SKELETON_MAP_NAME
    from gesture_motion.self_collision import SelfCollisionChecker

    motions: list[BvhMotion] = []
    for source in sources:
        if isinstance(source, BvhMotion):
            motions.append(source)
        elif Path(source).is_dir():
            files = sorted(Path(source).glob("*.bvh"))
            if not files:
                raise LibraryFormatError(f"{source}: no *.bvh files in this folder")
            motions += [read_bvh(f) for f in files]
        else:
            motions.append(read_bvh(source))
    if not motions:
        raise LibraryFormatError("build_corpus_library: no BVH sources given")
    if not retarget:
        return build_library_from_bvh(motions, skeleton=skeleton, reading=reading)
    retargeted, counts = [], []
    for motion in motions:
        out, count = retarget_to_character(motion, skeleton)
        retargeted.append(out)
        counts.append(count)
    library = build_library_from_bvh(retargeted, skeleton=SKELETON_MAP_NAME, reading=reading)
    checker = SelfCollisionChecker()
    from gesture_motion.character_skeleton import load_character_skeleton

    character = load_character_skeleton()
    colliding = [checker.colliding_frames(character.hinge_angles(m)[:, [character.hinge_names.index(n)
                                                                          for n in checker.joint_names]])
                 for m in retargeted]
    keep = segments_clear_of(library, colliding)
    rejected = library.n_segments - len(keep)
    velocity = library.parameters[:, PARAMETER_NAMES.index("log_velocity")]
    library.metadata[SEGMENT_KINDS_KEY] = ["rest" if v < REST_LOG_VELOCITY else "gesture" for v in velocity]
    library = library.subset(keep)
    library.metadata.update({
        "retargeted_from": [str(m.source) for m in motions], "retargeted_to": SKELETON_MAP_NAME,
        "frames_moved_out_of_collision": int(sum(c["frames_moved"] for c in counts)),
        "segments_rejected_for_collision": rejected,
    })
    return library


def summary_lines(library: SegmentLibrary) -> list[str]:
    """Size and parameter quantiles of a library, for printing."""
    from motion_planner.scale_matching import describe

    lines = [f"{library.n_segments} segments from {len(library.take_names)} takes, "
             f"{float(np.sum(library.duration_s)):.1f} s of motion "
             f"(median segment {np.median(library.duration_s):.2f} s)"]
    for key in ("segments_rejected_for_collision", "frames_moved_out_of_collision"):
        if key in library.metadata:
            lines.append(f"{key.replace('_', ' ')}: {library.metadata[key]}")
    summary = library.metadata.get("parameter_quantiles_by_time") or library.parameter_summaries()[
        "parameter_quantiles_by_time"]
    lines += ["parameter quantiles (weighted by segment duration):", describe(summary)]
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m motion_planner.corpus_library",
                                     description="Build a motion library from BVH files, retargeted onto the "
                                                 "character.")
    parser.add_argument("sources", nargs="+", type=Path, help="BVH files or folders of *.bvh")
    parser.add_argument("-o", "--output", type=Path, required=True, help="library file to write (.npz)")
    parser.add_argument("--skeleton", default=None, help="skeleton map name or YAML (default: detect per file)")
    parser.add_argument("--reading", choices=("printed", "magnitude"), default="magnitude",
                        help="section-3.3 reading of V, A, C (the model's; default magnitude)")
    parser.add_argument("--no-retarget", action="store_true", help="keep the source skeleton (no retargeting)")
    parser.add_argument("--corpus-hash", default=None, help="recorded in the metadata (gesture-train --library)")
    parser.add_argument("--model", type=Path, default=None,
                        help="also compare with this model file's parameter distribution")
    args = parser.parse_args(argv)
    try:
        library = build_corpus_library(args.sources, skeleton=args.skeleton, reading=args.reading,
                                       retarget=not args.no_retarget)
        if args.corpus_hash:
            library.metadata["corpus_hash"] = args.corpus_hash
        library.save(args.output)
    except (LibraryFormatError, ValueError, OSError) as error:
        print(f"corpus_library: {error}", file=sys.stderr)
        return 2
    print("\n".join([f"{args.output}:", *summary_lines(library)]))
    if args.model is not None:
        from motion_planner.scale_matching import check_scale, describe, read_model_distribution

        model = read_model_distribution(args.model)
        if model is None:
            print(f"{args.model}: stores no parameter distribution (retrain with gesture-train)")
        else:
            print(f"model {args.model}, online predictions on its training split:\n{describe(model)}")
            check = check_scale(library, args.model)
            print("\n".join(check.warnings + check.info))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
