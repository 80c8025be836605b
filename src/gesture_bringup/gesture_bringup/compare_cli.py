"""``gesture-compare``: the comparison videos of Levine (2009), section 7.5, for one test take of a corpus.

Usage::

    gesture-compare CORPUS --model MODEL.npz [--take NAME] [-o output/compare/NAME.mp4] [--strip PNG]
                    [--start 0] [--duration SECONDS] [--tile 320x240] [--fps 30] [--columns 3]
                    [--strip-times T ...] [--library LIBRARY.npz] [--online-output posterior_mean|state_mean]
                    [--horizon-steps 9] [--other-corpus] [--quiet]

``CORPUS`` is a corpus cache (with ``corpus.json``) or a corpus directory in any layout ``gesture-corpus
build`` accepts (its cache is built first), as for ``gesture-train`` and ``gesture-eval``; ``MODEL`` is an HMM
written by ``gesture-train`` on that corpus. The corpus is loaded in the model's reading of the motion
parameters and its prosody features. ``--take`` names a test take (default: the first; a corpus without a test
split uses its validation split, as ``gesture-eval`` does).

Writes one MP4 (``-o``, default ``output/compare/<take>.mp4``): the take's speech on the audio track and a grid
of the character, one labelled tile per condition of :data:`gesture_bringup.compare.CONDITIONS` -- the motion
capture retargeted, the planner fed the true parameters, Viterbi, and the online α_t, γ_t and α_t × γ_t
predictions (:mod:`gesture_bringup.compare` says how each is made); and a PNG strip (``--strip``, default the
MP4's name with ``.png``): one row per condition, one column per time of ``--strip-times`` (default six times
evenly spread over the clip). The planner's library is built from the corpus's training takes (``--library``:
a saved library instead, in the model's reading).

Errors (exit status 2, one line naming the problem): a take that is not in the test split, a model file that
is not an HMM or was trained on another corpus (another corpus hash; ``--other-corpus`` compares anyway) or
on another grid, corpus files that have moved, a library in another reading.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gesture_bringup.compare import CONDITIONS, HORIZON_STEPS, condition_positions
from gesture_model.corpus import CorpusError, CorpusSequence
from gesture_model.inference import DEFAULT_ONLINE_OUTPUT, OUTPUTS
from gesture_model.model_io import ModelFileError, load_model, read_metadata
from gesture_model.models import LatentStateModel
from gesture_model.train_cli import corpus_hash, resolve_corpus
from gesture_motion.skeleton import SkeletonMapError
from motion_planner.joint_map import JointMapError, load_joint_map
from motion_planner.segment_library import LibraryFormatError, SegmentLibrary, build_library_from_bvh

PROG = "gesture-compare"
DEFAULT_OUTPUT_DIR = Path("output/compare")
STRIP_COLUMNS = 6


class CompareError(ValueError):
    """Input gesture-compare cannot use; the message names the file or option and the problem."""


def _tile_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 320x240, got {text!r}") from None
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise argparse.ArgumentTypeError(f"tile size must be even and at least 16x16 pixels, got {text!r}")
    return width, height


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("corpus", type=Path, help="corpus cache (with corpus.json) or corpus directory")
    parser.add_argument("--model", type=Path, required=True, help="HMM model file written by gesture-train")
    parser.add_argument("--take", default=None, help="test take to show (default: the first test take)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="MP4 to write (default output/compare/TAKE.mp4)")
    parser.add_argument("--strip", type=Path, default=None,
                        help="PNG strip to write (default: the MP4's name, .png)")
    parser.add_argument("--start", type=float, default=0.0, help="clip start in the take, seconds (default 0)")
    parser.add_argument("--duration", type=float, default=None, help="clip length, seconds (default: to the end)")
    parser.add_argument("--tile", type=_tile_size, default=(320, 240), help="tile size WIDTHxHEIGHT (default 320x240)")
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    parser.add_argument("--columns", type=int, default=3, help="tiles per row (default 3)")
    parser.add_argument("--strip-times", type=float, nargs="+", default=None,
                        help=f"times in the take (s) of the strip's columns (default {STRIP_COLUMNS} spread over "
                             "the clip)")
    parser.add_argument("--strip-scale", type=float, default=0.5,
                        help="strip tile size / video tile size (default 0.5)")
    parser.add_argument("--library", type=Path, default=None,
                        help="saved segment library (default: built from the corpus's training takes)")
    parser.add_argument("--online-output", choices=OUTPUTS, default=None,
                        help="how online predictions are read (default: the model file's online_output)")
    parser.add_argument("--horizon-steps", type=int, default=HORIZON_STEPS,
                        help=f"steps per online horizon (default {HORIZON_STEPS}, the model node's)")
    parser.add_argument("--other-corpus", action="store_true",
                        help="allow a model trained on another corpus (its hash differs from this corpus's)")
    parser.add_argument("--quiet", action="store_true", help="print only the result")
    return parser


def model_settings(path: Path) -> dict[str, Any]:
    """The model file's settings the comparison needs (reading, features, grid); CompareError if missing."""
    metadata = read_metadata(path)
    missing = [key for key in ("reading", "prosody_features", "steps_per_second") if key not in metadata.settings]
    if missing:
        raise CompareError(f"model file {path}: settings lack {missing}; write the model with gesture-train")
    return {**metadata.settings, "corpus_hash": metadata.corpus_hash, "model_class": metadata.model_class}


def choose_take(sequences: Sequence[CorpusSequence], name: str | None, cache_dir: Path) -> CorpusSequence:
    """The test take called ``name`` (the first test take if None); the validation split if there is no test."""
    shown = [s for s in sequences if s.split == "test"] or [s for s in sequences if s.split == "val"]
    if not shown:
        raise CompareError(f"{cache_dir}: the corpus has no test (or val) split to take a test take from")
    if name is None:
        return shown[0]
    for sequence in shown:
        if sequence.name == name:
            return sequence
    split = next((s.split for s in sequences if s.name == name), None)
    what = f"is in the {split} split, not a test take" if split else "is not in the corpus"
    listed = ", ".join(s.name for s in shown[:12]) + (" ..." if len(shown) > 12 else "")
    raise CompareError(f"{cache_dir}: take {name!r} {what}; test takes: {listed}")


def _existing(sequence: CorpusSequence, kind: str) -> Path:
    path = Path(str(sequence.info[kind]["path"]))
    if not path.is_file():
        raise CompareError(f"take {sequence.name!r}: its {kind.upper()} {path} (listed in corpus.json) no longer "
                           "exists")
    return path


def _skeleton(sequences: Sequence[CorpusSequence]) -> str | None:
    """The corpus's skeleton map reference when all these takes share one, else None (detected per file)."""
    refs = {s.info.get("skeleton_ref") or s.info.get("skeleton", {}).get("name") for s in sequences}
    return refs.pop() if len(refs) == 1 else None


def planner_library(path: Path | None, train: Sequence[CorpusSequence], reading: str, segmenter: Any
                    ) -> SegmentLibrary:
    """The saved library at ``path`` (checked for the reading), or one built from the training takes' BVH."""
    if path is not None:
        library = SegmentLibrary.load(path)
        got = library.metadata.get("reading")
        if got != reading:
            raise CompareError(f"library {path}: its parameters are in the {got!r} reading, the model predicts "
                               f"the {reading!r} one")
        return library
    if not train:
        raise CompareError("the corpus has no training takes to build the planner's library from; pass --library")
    return build_library_from_bvh([_existing(s, "bvh") for s in train], skeleton=_skeleton(train),
                                  segmenter=segmenter, reading=reading)  # type: ignore[arg-type]


def run(args: argparse.Namespace) -> dict[str, Any]:
    from gesture_bringup.compare_video import clip_audio, render_comparison, strip_image
    from gesture_motion.bvh import read_bvh
    from gesture_motion.segmentation import GesturePhaseSegmenter

    def say(message: str) -> None:
        if not args.quiet:
            print(f"{PROG}: {message}", flush=True)

    started = time.perf_counter()
    if not args.model.is_file():
        raise CompareError(f"model file {args.model}: no such file")
    settings = model_settings(args.model)
    corpus = resolve_corpus(args.corpus, settings["reading"], settings["prosody_features"], quiet=args.quiet,
                            prog=PROG)
    if abs(float(settings["steps_per_second"]) - corpus.steps_per_second) > 1e-9:
        raise CompareError(f"model file {args.model}: trained on a grid of {settings['steps_per_second']} steps/s, "
                           f"the corpus {corpus.cache_dir} has {corpus.steps_per_second}")
    if settings["corpus_hash"] != corpus_hash(corpus) and not args.other_corpus:
        raise CompareError(f"model file {args.model} was trained on another corpus than {corpus.cache_dir} (corpus "
                           f"hash {str(settings['corpus_hash'])[:12]}... in the model, {corpus_hash(corpus)[:12]}... "
                           "here): the take may be in its training data; pass --other-corpus to compare anyway")
    model = load_model(args.model)
    if not isinstance(model, LatentStateModel):
        raise CompareError(f"model file {args.model}: a {settings['model_class']} has no online α_t/γ_t inference "
                           "(section 5.5); train an HMM (gesture-train --model remapped, joint, ...)")
    take = choose_take(corpus.sequences, args.take, corpus.cache_dir)
    wav, bvh = _existing(take, "wav"), _existing(take, "bvh")
    take_s = float(take.info["motion"]["duration_s"])
    if not 0 <= args.start < take_s:
        raise CompareError(f"--start {args.start}: take {take.name!r} lasts {take_s:.2f} s")
    duration = take_s - args.start if args.duration is None else float(args.duration)
    if not duration > 0:
        raise CompareError(f"--duration must be positive, got {args.duration}")
    duration = min(duration, take_s - args.start)
    if not args.fps > 0 or args.columns < 1 or args.horizon_steps < 1 or not args.strip_scale > 0:
        raise CompareError("--fps, --columns, --horizon-steps and --strip-scale must be positive")
    n_frames = max(1, round(duration * args.fps))
    times_s = args.start + np.arange(n_frames) / args.fps
    strip_times = args.strip_times or [args.start + duration * (k + 0.5) / STRIP_COLUMNS for k in range(STRIP_COLUMNS)]
    outside = [t for t in strip_times if not args.start <= t < args.start + duration]
    if outside:
        raise CompareError(f"--strip-times {outside} lie outside the clip [{args.start}, "
                           f"{args.start + duration:.2f}) s")
    keep = [min(round((t - args.start) * args.fps), n_frames - 1) for t in strip_times]
    online_output = args.online_output or str(settings.get("online_output", DEFAULT_ONLINE_OUTPUT))

    segmenter = GesturePhaseSegmenter(**corpus.manifest["settings"].get("segmenter", {}))
    library = planner_library(args.library, corpus.train, corpus.reading, segmenter)
    take_library = build_library_from_bvh([read_bvh(bvh)], skeleton=_skeleton([take]), segmenter=segmenter,
                                          reading=corpus.reading)
    joint_map = load_joint_map("character")
    say(f"take {take.name} ({take.split} split, {take_s:.1f} s), clip {args.start:.1f}-{args.start + duration:.1f} s; "
        f"library {library.n_segments} segments; online predictions read as {online_output}")
    positions = condition_positions(model, take, take_library, library, joint_map, times_s,
                                    corpus.steps_per_second, online_output, args.horizon_steps)
    planned_s = time.perf_counter() - started

    output = args.output or DEFAULT_OUTPUT_DIR / f"{take.name}.mp4"
    strip_path = args.strip or output.with_suffix(".png")
    labels = [label for _, label in CONDITIONS]
    width, height = args.tile
    offset = float(take.info.get("audio_offset_s", 0.0))
    with tempfile.TemporaryDirectory(prefix="gesture-compare-") as folder:
        audio = clip_audio(wav, offset + args.start, n_frames / args.fps, Path(folder) / "speech.wav")
        written, strip_frames = render_comparison(output, positions, labels, joint_map.joint_names, args.fps,
                                                  width, height, args.columns, audio, keep)
    strip = strip_image(strip_frames, labels, strip_times, args.strip_scale)
    strip_path.parent.mkdir(parents=True, exist_ok=True)
    strip.save(strip_path, optimize=True)
    return {"video": output, "strip": strip_path, "take": take.name, "frames": written, "fps": args.fps,
            "tiles": len(labels), "planned_s": planned_s, "total_s": time.perf_counter() - started}


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        result = run(args)
    except (CompareError, CorpusError, ModelFileError, LibraryFormatError, JointMapError, SkeletonMapError,
            OSError) as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return 2
    print(f"{PROG}: {result['video']} ({result['frames']} frames at {result['fps']:g} fps, "
          f"{result['frames'] / result['fps']:.2f} s, {result['tiles']} tiles, speech on the audio track) and "
          f"{result['strip']}; take {result['take']}, planned in {result['planned_s']:.1f} s, "
          f"{result['total_s']:.1f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
