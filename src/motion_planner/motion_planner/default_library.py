"""The planner's default motion library: segments of SYNTHETIC character motion, built from code and a seed.

A fresh machine has no motion capture, so the default library (used when the node's ``library_path``
and ``library_bvh_dir`` are empty) is composed from the character's gesture vocabulary
(:func:`gesture_motion.character_gestures.generate_character_motion`: beats, open-palm presentations,
two-handed spreads and pushes, sweeps, points, rolls and shrugs of either hand or both, small and large,
with torso lean and twist and head nods, turns and tilts; rest and listening poses in the pauses) on the
character (``urdf/gesture_humanoid.urdf``), written as BVH on the ``gesture_humanoid`` skeleton and
segmented / parameterised by :func:`motion_planner.segment_library.build_library_from_bvh` (report
sections 2.2, 3.3 and 7.3). SYNTHETIC: it is not a recording of people.

Hands stay out of the body: the generator moves colliding key poses out of it, and every frame of the
result is checked again in MuJoCo (:class:`gesture_motion.self_collision.SelfCollisionChecker`); segments
with a colliding frame are left out (``metadata["segments_rejected_for_collision"]`` counts them). Each
segment is labelled with the kind of motion it came from (``metadata["segment_kinds"]``, see
:data:`motion_planner.segment_library.SEGMENT_KINDS_KEY`); "rest" and "listen" are the low-energy ones.

The library is cached as ``.npz`` in ``$GESTURE_ROOT/.cache/motion_planner/`` (else
``~/.cache/gesture/motion_planner/``); the file name carries :data:`GENERATOR_VERSION`, so a library
of an older generator is rebuilt.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np

from motion_planner.corpus_library import segments_clear_of
from motion_planner.segment_library import (
    SEGMENT_KINDS_KEY,
    LibraryFormatError,
    SegmentLibrary,
    build_library_from_bvh,
)

DEFAULT_SEED = 0
DEFAULT_MINUTES = 4.0
# the reading the default model predicts (gesture_model.corpus.DEFAULT_READING)
LIBRARY_READING: Literal["printed", "magnitude"] = "magnitude"
FILE_SECONDS = 60.0
#: bumped whenever the generated motion changes: part of the cache file's name and metadata
GENERATOR_VERSION = "2"


def cache_dir() -> Path:
    if os.environ.get("GESTURE_ROOT"):
        return Path(os.environ["GESTURE_ROOT"]) / ".cache" / "motion_planner"
    return Path.home() / ".cache" / "gesture" / "motion_planner"


def default_library_path(seed: int = DEFAULT_SEED, minutes: float = DEFAULT_MINUTES) -> Path:
    return cache_dir() / f"character_library_v{GENERATOR_VERSION}_seed{seed}_{minutes:g}min.npz"


def build_synthetic_library(seed: int = DEFAULT_SEED, minutes: float = DEFAULT_MINUTES) -> SegmentLibrary:
    """Generate ``minutes`` of the character's gestures (files of 60 s) and build a library from them."""
    from gesture_motion.character_gestures import generate_character_motion, span_kinds
    from gesture_motion.character_skeleton import SKELETON_MAP_NAME, load_character_skeleton
    from gesture_motion.self_collision import SelfCollisionChecker

    if not minutes > 0:
        raise LibraryFormatError(f"synthetic library: minutes must be positive, got {minutes}")
    skeleton = load_character_skeleton()
    checker = SelfCollisionChecker(skeleton.source)
    motions, generated, colliding = [], [], []
    for index in range(max(1, round(minutes * 60.0 / FILE_SECONDS))):
        motion = generate_character_motion(FILE_SECONDS, seed=seed, index=index, urdf_path=skeleton.source)
        angles = motion.angles[:, [motion.joint_names.index(n) for n in skeleton.hinge_names]]
        colliding.append(checker.colliding_frames(motion.angles[:, [motion.joint_names.index(n)
                                                                    for n in checker.joint_names]]))
        motions.append(skeleton.motion(angles, motion.frame_time, source=f"character_motion_{index:03d}.bvh"))
        generated.append(motion)
    library = build_library_from_bvh(motions, skeleton=SKELETON_MAP_NAME, reading=LIBRARY_READING)
    library.metadata[SEGMENT_KINDS_KEY] = [
        span_kinds(generated[int(take)].spans, np.array([start]), np.array([length]))[0]
        for take, start, length in zip(library.take_index, library.source_start_s, library.duration_s, strict=True)]
    keep = segments_clear_of(library, colliding)
    rejected = library.n_segments - len(keep)
    library = library.subset(keep)
    library.metadata.update({
        "synthetic": True, "seed": seed, "minutes": minutes, "generator_version": GENERATOR_VERSION,
        "generated_by": "motion_planner.default_library (gesture_motion.character_gestures)",
        "segments_rejected_for_collision": rejected,
        "keys_moved_out_of_collision": int(sum(m.keys_fixed for m in generated)),
        **library.parameter_summaries(),
    })
    return library


def load_default_library(seed: int = DEFAULT_SEED, minutes: float = DEFAULT_MINUTES) -> SegmentLibrary:
    """The cached default library, built (and cached, if the folder is writable) on first use."""
    path = default_library_path(seed, minutes)
    if path.is_file():
        try:
            cached = SegmentLibrary.load(path)
            # a cache built with another section-3.3 reading would mismatch the model's horizons
            if (cached.metadata.get("reading") == LIBRARY_READING
                    and cached.metadata.get("generator_version") == GENERATOR_VERSION):
                return cached
        except LibraryFormatError:
            pass  # an older or damaged cache: rebuild it
    library = build_synthetic_library(seed, minutes)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_suffix(f".{os.getpid()}.tmp.npz")
        library.save(temporary)
        temporary.replace(path)
    except OSError:
        pass  # read-only home: use it uncached
    return library
