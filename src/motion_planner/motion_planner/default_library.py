"""The planner's default motion library: segments of SYNTHETIC character motion, built from code and a seed.

A fresh machine has no motion capture, so the default library (used when the node's ``library_path``
and ``library_bvh_dir`` are empty) comes from the synthetic corpus generator's motion model
(:mod:`gesture_model.synthetic.generator`, the motion half of ``gesture-corpus synth --seed 0``): beat
gestures on the character (``urdf/gesture_humanoid.urdf``) timed by an independent run of its
discourse process (no speech synthesis needed), written as BVH on the ``gesture_humanoid`` skeleton
and segmented / parameterised by :func:`motion_planner.segment_library.build_library_from_bvh`
(report sections 2.2, 3.3 and 7.3). SYNTHETIC: it is not a recording of people.

The library is cached as ``.npz`` in ``$GESTURE_ROOT/.cache/motion_planner/`` (else
``~/.cache/gesture/motion_planner/``); building it takes about a second per minute of motion.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np

from motion_planner.segment_library import LibraryFormatError, SegmentLibrary, build_library_from_bvh

DEFAULT_SEED = 0
DEFAULT_MINUTES = 4.0
# the reading the default model predicts (gesture_model.corpus.DEFAULT_READING)
LIBRARY_READING: Literal["printed", "magnitude"] = "magnitude"
FILE_SECONDS = 60.0


def cache_dir() -> Path:
    if os.environ.get("GESTURE_ROOT"):
        return Path(os.environ["GESTURE_ROOT"]) / ".cache" / "motion_planner"
    return Path.home() / ".cache" / "gesture" / "motion_planner"


def default_library_path(seed: int = DEFAULT_SEED, minutes: float = DEFAULT_MINUTES) -> Path:
    return cache_dir() / f"synthetic_library_seed{seed}_{minutes:g}min.npz"


def build_synthetic_library(seed: int = DEFAULT_SEED, minutes: float = DEFAULT_MINUTES) -> SegmentLibrary:
    """Generate ``minutes`` of synthetic character motion (files of 60 s) and build a library from it."""
    from gesture_model.synthetic.generator import FileSpec, SynthesisConfig, independent_timeline, synthesize_motion
    from gesture_motion.bvh import parse_bvh
    from gesture_motion.character import default_urdf_path
    from gesture_motion.character_skeleton import SKELETON_MAP_NAME

    if not minutes > 0:
        raise LibraryFormatError(f"synthetic library: minutes must be positive, got {minutes}")
    config = SynthesisConfig(seed=seed)
    urdf = str(default_urdf_path())
    motions = []
    for index in range(max(1, round(minutes * 60.0 / FILE_SECONDS))):
        spec = FileSpec("train", index, f"synthetic_motion_{index:03d}", FILE_SECONDS, config.voices[0])
        # phrase timing from the generator's discourse process; seeds apart from the corpus's own streams
        phrases = independent_timeline(spec.duration_s, config.lead_in_s, np.random.default_rng([seed, 7, index]))
        text, _ = synthesize_motion(phrases, spec, config, urdf)
        motions.append(parse_bvh(text, f"{spec.name}.bvh"))
    library = build_library_from_bvh(motions, skeleton=SKELETON_MAP_NAME, reading=LIBRARY_READING)
    library.metadata.update({"synthetic": True, "seed": seed, "minutes": minutes,
                             "generated_by": "motion_planner.default_library"})
    return library


def load_default_library(seed: int = DEFAULT_SEED, minutes: float = DEFAULT_MINUTES) -> SegmentLibrary:
    """The cached default library, built (and cached, if the folder is writable) on first use."""
    path = default_library_path(seed, minutes)
    if path.is_file():
        try:
            cached = SegmentLibrary.load(path)
            # a cache built with another section-3.3 reading would mismatch the model's horizons
            if cached.metadata.get("reading") == LIBRARY_READING:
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
