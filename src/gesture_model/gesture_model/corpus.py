"""Speech + motion corpora: discovery of WAV+BVH pairs, ingestion onto the common grid, a safe cache.

A corpus is a directory of pairs recorded together (report section 2.1: 12 minutes for training and 7 for
testing, from two unrelated conversations), found one of two ways:

* from its folders (:mod:`gesture_model.corpus_layouts`): GENEA 2022 and 2023 (``trn``/``val``/``tst``, in
  2023 with ``main-agent``/``interloctr`` role folders), ``train``/``test`` split folders with ``wav/`` and
  ``bvh/``, Trinity's ``Audio/`` + ``Motion/``, BEAT's ``<id>_<speaker>_...`` takes, or plain ``X.wav`` +
  ``X.bvh`` (side by side or in ``wav/`` and ``bvh/``); splits and speakers come from the layout;
* or a ``manifest.yaml`` at the top of the directory, which overrides the layout::

      synthetic: false            # true for generated corpora (gesture_model.synthetic); default false
      description: free text
      skeleton: genea2023         # default skeleton map for every pair (a shipped name or a YAML path)
      duration_tolerance_s: 0.5   # optional, overrides the build setting
      pairs:
        - name: session1          # default: the WAV's stem
          wav: audio/session1.wav # paths relative to the manifest
          bvh: mocap/session1.bvh
          skeleton: my_skel.yaml  # optional, per pair
          audio_offset_s: 0.0     # audio time of BVH frame 0 (optional, default 0)
          split: train            # optional: train, val or test
          speaker: alice          # optional: prosody is then normalised over all of alice's recordings

:func:`build_corpus` (the ``gesture-corpus build`` command) ingests every pair:

1. audio with :func:`prosody_audio.audio_io.read_audio` (multi-channel files downmixed, with a warning),
   prosody per syllable with :func:`prosody_audio.stream.analyze` (x = (F0, dF0/dt, I) of section 4.1);
2. motion with :func:`gesture_motion.bvh.read_bvh`, the skeleton map of :mod:`gesture_motion.skeleton`,
   z and gesture-phase segments (section 2.2, one :class:`GesturePhaseSegmenter` reference per file), and
   the five parameters of section 3.3 in both readings, ``printed`` and ``magnitude``
   (:mod:`gesture_motion.motion_parameters`); a segment with an undefined parameter (no hand motion) is
   merged into its neighbour (:func:`gesture_motion.motion_parameters.merge_undefined_segments`), never
   floored to a sentinel, and the merges are counted in ``corpus.json`` and the build's warnings;
3. both on the grid of :mod:`gesture_model.time_grid` (3 steps per second by default); x twice: raw
   (Hz, Hz/s, dB) and per-speaker normalised (:func:`speaker_normalized_table`, the z-scores the prosody
   node publishes online);
4. one ``sequences/<name>.npz`` per pair (plain arrays, loaded with ``allow_pickle=False``) and a
   ``corpus.json`` manifest: source files with sha256 hashes, settings, library versions and a hash of
   the analysis code, each sequence's split, and whether the corpus is SYNTHETIC.

A sequence whose cache key (hashes of its WAV, BVH and skeleton map, its offset, the settings, versions
and code hash) is unchanged and whose npz is intact is reused, not recomputed.

Per-speaker normalisation: where a pair's speaker is known (manifest, BEAT names), :func:`load_corpus` gives
its ``speaker_normalized`` x as z-scores against all that speaker's syllables; where it is not, against the
recording's own running statistics (one recording taken as one speaker).

Splits are by sequence: a pair's ``split`` from its layout or the manifest wins; the others are ordered by the sha256 of
their name and the first ``round(test_fraction * n)`` (at least one when n >= 2 and the fraction is > 0)
are test. The assignment depends only on the names, not on file order or machine.

Errors name the file and the problem (:class:`CorpusError` and subclasses): a WAV or BVH without its
partner, WAV and BVH durations that differ by more than the tolerance (by how much), frame rates outside
``[min_fps, max_fps]`` (e.g. a Frame Time written in milliseconds), required joints the skeleton map
cannot find (:class:`gesture_motion.skeleton.MissingJointError`), unreadable audio
(:class:`prosody_audio.audio_io.AudioFormatError`) and malformed BVH
(:class:`gesture_motion.bvh.BvhFormatError`). :func:`build_corpus` checks every pair and reports all
problems at once in a :class:`CorpusBuildError`.

:func:`load_corpus` returns a :class:`Corpus` whose ``train`` / ``test`` lists hold per-sequence arrays
``x`` (T, 3) and ``y`` (T, 5) for the models of chapter 5 (and ``val``, when the layout has one).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import math
import os
import platform
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from gesture_model.corpus_layouts import consistency_warnings, find_layout
from gesture_model.corpus_source import CorpusError, CorpusSource, MissingPartnerError, PairSpec, Split
from gesture_model.progress import progress_bar
from gesture_model.time_grid import (
    DEFAULT_STEPS_PER_SECOND,
    SyllableTable,
    TimeGrid,
    common_grid,
    motion_on_grid,
    prosody_on_grid,
)
from gesture_motion.bvh import BvhMotion, read_bvh
from gesture_motion.kinematics import forward_kinematics, hand_positions, report_angular_velocities
from gesture_motion.motion_parameters import GridMethod, Reading, merge_undefined_segments, segment_parameters
from gesture_motion.segmentation import GesturePhaseSegmenter, motion_energy
from gesture_motion.skeleton import SkeletonMap, SkeletonMapError, detect_skeleton_map, load_skeleton_map
from prosody_audio.audio_io import AudioFormatError, read_audio
from prosody_audio.config import ProsodyConfig
from prosody_audio.normalization import MIN_STD, SpeakerNormalizer
from prosody_audio.stream import Syllable, analyze

CACHE_FORMAT = "gesture-corpus/2"
MANIFEST_NAME = "manifest.yaml"
CACHE_MANIFEST_NAME = "corpus.json"
DEFAULT_CACHE_NAME = "corpus_cache"
SPLITS = ("train", "val", "test")
#: the report's split: 7 test minutes of 19 (section 2.1)
DEFAULT_TEST_FRACTION = 7 / 19
SYNTHETIC_NOTE = ("SYNTHETIC corpus: speech from espeak-ng and motion from the stochastic model of "
                  "gesture_model.synthetic (docs/synthetic_corpus.md), not recordings of people")

Features = Literal["raw", "speaker_normalized"]
FEATURES: tuple[str, ...] = ("raw", "speaker_normalized")
# The project's defaults for y and x, chosen by measurement (docs/evaluation.md: on the synthetic corpus
# prosody predicts the mean-of-magnitudes reading better than the printed one, and per-speaker z-scores
# remove the voices' F0 offsets). Training, evaluation, the default model and the planner's motion
# library all use these, so predicted horizons and library segments are in the same units.
DEFAULT_READING: Reading = "magnitude"
DEFAULT_FEATURES: Features = "speaker_normalized"


class DurationMismatchError(CorpusError):
    """WAV and BVH of a pair last different times (beyond the tolerance)."""


class FrameRateError(CorpusError):
    """A BVH frame rate the pipeline cannot use."""


class ManifestError(CorpusError):
    """``manifest.yaml`` or a cache's ``corpus.json`` is malformed."""


class CorpusBuildError(CorpusError):
    """One or more pairs failed; ``problems`` lists one message per failure."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__(f"{len(problems)} problem(s) in the corpus:\n  " + "\n  ".join(problems))
        self.problems = problems


# ---------------------------------------------------------------------------------------------- discovery
def discover_pairs(root: str | Path) -> CorpusSource:
    """The pairs of ``root``: from ``manifest.yaml`` if present, else from its layout
    (:func:`gesture_model.corpus_layouts.find_layout`: GENEA 2022/2023, split folders, Trinity, BEAT, flat)."""

    root = Path(root)
    if not root.is_dir():
        raise CorpusError(f"{root}: not a directory")
    manifest = root / MANIFEST_NAME
    if manifest.is_file():
        return _read_manifest(manifest)
    return find_layout(root)


def _read_manifest(path: Path) -> CorpusSource:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ManifestError(f"{path}: not valid YAML ({error})") from None
    if not isinstance(data, Mapping):
        raise ManifestError(f"{path}: expected a mapping at top level, got {type(data).__name__}")
    known = {"synthetic", "description", "skeleton", "duration_tolerance_s", "pairs", "generator"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ManifestError(f"{path}: unknown keys {unknown}; expected some of {sorted(known)}")
    raw_pairs = data.get("pairs")
    if not isinstance(raw_pairs, list) or not raw_pairs:
        raise ManifestError(f"{path}: 'pairs' must be a non-empty list of {{wav, bvh, ...}} entries")
    synthetic = data.get("synthetic", False)
    if not isinstance(synthetic, bool):
        raise ManifestError(f"{path}: 'synthetic' must be true or false, got {synthetic!r}")
    tolerance = data.get("duration_tolerance_s")
    if tolerance is not None and (isinstance(tolerance, bool) or not isinstance(tolerance, int | float)
                                  or not tolerance >= 0):
        raise ManifestError(f"{path}: 'duration_tolerance_s' must be a number >= 0, got {tolerance!r}")
    pairs = []
    names: set[str] = set()
    for i, entry in enumerate(raw_pairs):
        where = f"{path}: pairs[{i}]"
        if not isinstance(entry, Mapping) or not isinstance(entry.get("wav"), str) or not isinstance(
                entry.get("bvh"), str):
            raise ManifestError(f"{where}: expected a mapping with 'wav' and 'bvh' paths, got {entry!r}")
        bad = sorted(set(entry) - {"name", "wav", "bvh", "skeleton", "audio_offset_s", "split", "speaker"})
        if bad:
            raise ManifestError(f"{where}: unknown keys {bad}")
        wav, bvh = path.parent / entry["wav"], path.parent / entry["bvh"]
        for file in (wav, bvh):
            if not file.is_file():
                raise MissingPartnerError(f"{file}: listed in {where} but not found")
        name = str(entry.get("name", wav.stem))
        if name in names:
            raise ManifestError(f"{where}: duplicate name {name!r}")
        names.add(name)
        offset = entry.get("audio_offset_s", 0.0)
        if isinstance(offset, bool) or not isinstance(offset, int | float) or not math.isfinite(offset):
            raise ManifestError(f"{where}: audio_offset_s must be a number (seconds), got {offset!r}")
        split = entry.get("split")
        if split is not None and split not in SPLITS:
            raise ManifestError(f"{where}: split must be one of {SPLITS}, got {split!r}")
        skeleton = entry.get("skeleton")
        pairs.append(PairSpec(name, wav, bvh, _skeleton_ref(skeleton, path.parent) if skeleton else None,
                              float(offset), split, None if entry.get("speaker") is None else str(entry["speaker"])))
    default_skeleton = data.get("skeleton")
    return CorpusSource(
        path.parent, tuple(pairs), synthetic, str(data.get("description", "")),
        _skeleton_ref(default_skeleton, path.parent) if default_skeleton else None,
        None if tolerance is None else float(tolerance), path,
    )


def _skeleton_ref(value: object, base: Path) -> str:
    """A shipped skeleton name stays a name; a YAML path is made relative to the manifest's folder."""
    text = str(value)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        return str((base / text).resolve())
    return text


# ---------------------------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class BuildSettings:
    """Everything that changes the cached arrays (it is part of each sequence's cache key)."""

    steps_per_second: float = DEFAULT_STEPS_PER_SECOND
    test_fraction: float = DEFAULT_TEST_FRACTION
    #: largest |WAV duration - offset - BVH duration| accepted, seconds
    duration_tolerance_s: float = 0.5
    min_fps: float = 10.0
    max_fps: float = 1000.0
    #: skeleton map for every pair (name or YAML path); None: manifest, else detected per file
    skeleton: str | None = None
    motion_grid_method: GridMethod = "centre"
    segmenter: Mapping[str, float] = field(default_factory=dict)
    #: ProsodyConfig fields to override (checked by ProsodyConfig.validate)
    prosody: Mapping[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        if not (self.steps_per_second > 0 and math.isfinite(self.steps_per_second)):
            raise ValueError(f"steps_per_second must be positive, got {self.steps_per_second}")
        if not 0 <= self.test_fraction < 1:
            raise ValueError(f"test_fraction must be in [0, 1), got {self.test_fraction}")
        if not self.duration_tolerance_s >= 0:
            raise ValueError(f"duration_tolerance_s must be >= 0, got {self.duration_tolerance_s}")
        if not 0 < self.min_fps < self.max_fps:
            raise ValueError(f"need 0 < min_fps < max_fps, got {self.min_fps}, {self.max_fps}")
        self.prosody_config().validate()
        GesturePhaseSegmenter(**self.segmenter)._check_params()

    def prosody_config(self) -> ProsodyConfig:
        return ProsodyConfig(**self.prosody)

    def as_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["prosody"] = asdict(self.prosody_config())
        data["segmenter"] = dict(self.segmenter)
        return data


def _versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("numpy", "scipy", "soundfile", "pyyaml"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = "not installed"
    versions["analysis_code_sha256"] = _code_hash()
    return versions


def _code_hash() -> str:
    """sha256 over the source of every module whose output is cached, so a code change rebuilds."""
    import gesture_model
    import gesture_motion
    import prosody_audio

    digest = hashlib.sha256()
    motion = Path(gesture_motion.__file__).parent
    model = Path(gesture_model.__file__).parent
    files = [motion / f"{m}.py" for m in ("bvh", "skeleton", "kinematics", "segmentation", "motion_parameters")]
    files += [model / f"{m}.py" for m in ("time_grid", "corpus")]
    files += sorted(Path(prosody_audio.__file__).parent.glob("*.py"))
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ---------------------------------------------------------------------------------------------- checks
def check_frame_rate(motion: BvhMotion, min_fps: float, max_fps: float) -> None:
    """FrameRateError naming the file unless ``min_fps <= 1 / frame_time <= max_fps``."""
    fps = 1.0 / motion.frame_time
    if fps < min_fps:
        hint = " (is 'Frame Time' written in milliseconds?)" if motion.frame_time >= 1.0 else ""
        raise FrameRateError(
            f"{motion.source}: frame rate {fps:.4g} fps (Frame Time {motion.frame_time:g} s) is below the supported "
            f"minimum {min_fps:g} fps{hint}; finite-difference accelerations and gesture phases need finer sampling")
    if fps > max_fps:
        raise FrameRateError(
            f"{motion.source}: frame rate {fps:.4g} fps (Frame Time {motion.frame_time:g} s) is above the supported "
            f"maximum {max_fps:g} fps; is 'Frame Time' in seconds?")


def check_durations(wav: Path, audio_s: float, motion: BvhMotion, offset_s: float, tolerance_s: float) -> None:
    """DurationMismatchError when WAV and BVH durations differ by more than ``tolerance_s``."""
    motion_s = motion.n_frames * motion.frame_time
    mismatch = audio_s - offset_s - motion_s
    if abs(mismatch) > tolerance_s:
        longer = "WAV" if mismatch > 0 else "BVH"
        raise DurationMismatchError(
            f"{wav} lasts {audio_s:.3f} s but {motion.source} lasts {motion_s:.3f} s ({motion.n_frames} frames at "
            f"{1 / motion.frame_time:.4g} fps, audio offset {offset_s:g} s): the {longer} is {abs(mismatch):.3f} s "
            f"longer, beyond the tolerance of {tolerance_s:g} s")


# ---------------------------------------------------------------------------------------------- ingestion
@dataclass(frozen=True)
class _Job:
    pair: PairSpec
    skeleton: str | None
    tolerance_s: float
    settings: BuildSettings
    out_path: Path


def _resolve_skeleton(ref: str | None, motion: BvhMotion) -> SkeletonMap:
    return load_skeleton_map(ref) if ref is not None else detect_skeleton_map(motion)


def speaker_normalized_table(syllables: list[Syllable], silence_floor_db: float) -> tuple[SyllableTable, float]:
    """Syllables as z-scores of :class:`prosody_audio.normalization.SpeakerNormalizer` (section 4.1's per-speaker
    normalisation: F0 in semitones, dF0/dt and I in their units, each against the running speaker mean and
    spread, exactly as the prosody node publishes them), and the silence floor in the same units (against
    the intensity statistics at the end of the recording). One recording is taken as one speaker."""
    normalizer = SpeakerNormalizer()
    rows = [normalizer.update(s) for s in syllables]
    stat = normalizer.intensity_db_
    floor = (silence_floor_db - stat.mean) / max(stat.std, MIN_STD["intensity_db"]) if stat.count else 0.0
    raw = SyllableTable.from_syllables(syllables)
    table = SyllableTable(raw.start_s, raw.end_s, np.array([r.f0 for r in rows]), np.array([r.df0_dt for r in rows]),
                          np.array([r.intensity for r in rows]), raw.voiced_fraction)
    return table, float(floor)


def ingest_pair(job: _Job) -> dict[str, Any]:
    """Analyse one pair and write its npz; returns the facts for the manifest. Raises CorpusError subclasses,
    AudioFormatError, BvhFormatError or SkeletonMapError naming the file."""
    pair, settings = job.pair, job.settings
    audio = read_audio(pair.wav)
    samples, sample_rate = audio.samples, audio.sample_rate
    audio_s = samples.size / sample_rate
    motion = read_bvh(pair.bvh)
    check_frame_rate(motion, settings.min_fps, settings.max_fps)
    check_durations(pair.wav, audio_s, motion, pair.audio_offset_s, job.tolerance_s)
    skeleton = _resolve_skeleton(job.skeleton, motion)
    resolved = skeleton.resolve(motion)

    config = settings.prosody_config()
    try:
        analysis = analyze(samples, sample_rate, config)
    except ValueError as error:
        raise AudioFormatError(f"{pair.wav}: cannot be analysed ({error})") from None
    syllables = SyllableTable.from_syllables(analysis.syllables)
    peak = float(np.max(analysis.frames.intensity_db)) if len(analysis.frames) else 0.0
    silence_floor_db = peak - config.silence_threshold_db

    pose = forward_kinematics(motion, skeleton.scale_to_metres)
    _, omega = report_angular_velocities(motion, resolved, pose)
    z = motion_energy(omega, resolved.weights)
    segments = GesturePhaseSegmenter(**settings.segmenter).segment(z, motion.frame_time)
    hands = hand_positions(motion, resolved, pose)
    try:
        segments, n_merged = merge_undefined_segments(hands, segments)
    except ValueError as error:
        raise CorpusError(f"{pair.bvh}: {error}") from None
    grid = common_grid(motion.n_frames * motion.frame_time, audio_s, pair.audio_offset_s, settings.steps_per_second,
                       slack_s=0.5 * motion.frame_time)
    prosody = prosody_on_grid(syllables, grid, silence_floor_db)
    normalized_table, normalized_floor = speaker_normalized_table(analysis.syllables, silence_floor_db)
    normalized = prosody_on_grid(normalized_table, grid, normalized_floor)
    readings: dict[str, np.ndarray] = {}
    per_segment: dict[str, np.ndarray] = {}
    for reading in ("printed", "magnitude"):
        params = segment_parameters(hands, segments, reading, log_floor=None)  # all defined after the merge
        readings[reading] = motion_on_grid(segments, params, grid, settings.motion_grid_method)
        per_segment[reading] = np.array([p.as_array() for p in params]).reshape(-1, 5)

    arrays: dict[str, Any] = {
        "times_s": grid.starts_s,
        "x_raw": prosody.x,
        "x_speaker_normalized": normalized.x,
        "y_printed": readings["printed"],
        "y_magnitude": readings["magnitude"],
        "speech_fraction": prosody.speech_fraction,
        "voiced_fraction": prosody.voiced_fraction,
        **{f"syllable_{k}": v for k, v in syllables.as_arrays().items()},
        "segment_start_s": np.array([s.start_s for s in segments]),
        "segment_end_s": np.array([s.end_s for s in segments]),
        "segment_printed": per_segment["printed"],
        "segment_magnitude": per_segment["magnitude"],
        "motion_energy": z.astype(np.float32),
    }
    job.out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = job.out_path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, job.out_path)
    return {
        "n_steps": grid.n_steps,
        "first_step": grid.first_step,
        "audio": {"sample_rate": int(sample_rate), "duration_s": round(audio_s, 6),
                  "channels": audio.source_channels, "problems": audio.quality.problems(),
                  "n_syllables": len(syllables), "silence_floor_db": round(silence_floor_db, 4)},
        "motion": {"frame_time_s": motion.frame_time, "n_frames": motion.n_frames,
                   "duration_s": round(motion.n_frames * motion.frame_time, 6), "n_segments": len(segments),
                   "n_undefined_merged": n_merged},
        "skeleton": {"name": skeleton.name, "source": skeleton.source,
                     "sha256": _skeleton_hash(skeleton), "missing_optional": list(resolved.missing_optional)},
        "npz_sha256": sha256_of(job.out_path),
    }


def _skeleton_hash(skeleton: SkeletonMap) -> str:
    path = Path(skeleton.source)
    return sha256_of(path) if path.is_file() else hashlib.sha256(skeleton.source.encode()).hexdigest()


def _ingest_or_message(job: _Job) -> tuple[str, dict[str, Any] | str]:
    """Run :func:`ingest_pair`; a bad pair becomes its message (every error class here is a ValueError or a
    KeyError and names the file; one that does not is prefixed with the pair's files)."""
    try:
        return job.pair.name, ingest_pair(job)
    except (ValueError, KeyError) as error:
        message = str(error.args[0]) if isinstance(error, KeyError) and error.args else str(error)
        if str(job.pair.wav) not in message and str(job.pair.bvh) not in message:
            message = f"{job.pair.wav} + {job.pair.bvh}: {message}"
        return job.pair.name, message


def _file_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name) + ".npz"


def assign_splits(names: Iterable[str], given: Mapping[str, Split | None], test_fraction: float) -> dict[str, Split]:
    """Split per sequence: given ones kept; the rest by sha256 of the name (see module docstring)."""
    names = list(names)
    free = sorted((n for n in names if given.get(n) is None), key=lambda n: hashlib.sha256(n.encode()).hexdigest())
    n_test = round(test_fraction * len(free))
    if test_fraction > 0 and len(free) >= 2:
        n_test = min(max(n_test, 1), len(free) - 1)
    splits: dict[str, Split] = {n: s for n, s in given.items() if s is not None}
    for i, name in enumerate(free):
        splits[name] = "test" if i < n_test else "train"
    return {n: splits[n] for n in names}


@dataclass(frozen=True)
class BuildReport:
    """What :func:`build_corpus` did."""

    cache_dir: Path
    built: tuple[str, ...]
    reused: tuple[str, ...]
    removed: tuple[str, ...]
    #: how the pairs were found ("manifest" or a layout of gesture_model.corpus_layouts)
    layout: str = "manifest"
    #: :func:`corpus_warnings` and the files the layout skipped
    warnings: tuple[str, ...] = ()

    @property
    def manifest_path(self) -> Path:
        return self.cache_dir / CACHE_MANIFEST_NAME


def default_cache_dir(root: str | Path) -> Path:
    return Path(root) / DEFAULT_CACHE_NAME


def build_corpus(
    root: str | Path,
    cache_dir: str | Path | None = None,
    settings: BuildSettings | None = None,
    jobs: int = 1,
    progress: Callable[[str], None] | None = None,
    show_bar: bool = False,
) -> BuildReport:
    """Ingest the corpus in ``root`` into ``cache_dir`` (default ``root/corpus_cache``); see module docstring.

    ``progress`` receives a line per built pair (with k/N) and each warning; ``show_bar`` adds a tqdm bar
    (k/N, ETA) on a terminal's stderr.
    """
    settings = settings or BuildSettings()
    settings.validate()
    source = discover_pairs(root)
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir(root)
    try:
        (cache / "sequences").mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CorpusError(f"{cache}: cannot create the cache directory ({error.strerror}); pass -o DIR") from None
    say = progress or (lambda _message: None)
    versions = _versions()
    settings_json = settings.as_json()
    tolerance = source.duration_tolerance_s if source.duration_tolerance_s is not None else (
        settings.duration_tolerance_s)
    previous = _previous_entries(cache / CACHE_MANIFEST_NAME)

    file_names: dict[str, str] = {}
    for pair in source.pairs:
        other = file_names.setdefault(_file_name(pair.name), pair.name)
        if other != pair.name:
            raise CorpusError(f"{pair.wav}: sequence names {other!r} and {pair.name!r} map to the same cache file "
                              f"{_file_name(pair.name)}; rename one (manifest 'name')")
    entries: dict[str, dict[str, Any]] = {}
    todo: list[_Job] = []
    for pair in source.pairs:
        skeleton_ref = pair.skeleton or settings.skeleton or source.skeleton
        wav_hash, bvh_hash = sha256_of(pair.wav), sha256_of(pair.bvh)
        skeleton_hash = _skeleton_ref_hash(skeleton_ref)
        key_material = {"wav": wav_hash, "bvh": bvh_hash, "skeleton": skeleton_ref, "skeleton_sha256": skeleton_hash,
                        "audio_offset_s": pair.audio_offset_s, "tolerance_s": tolerance,
                        "settings": {k: v for k, v in settings_json.items() if k != "test_fraction"},
                        "versions": versions}
        key = hashlib.sha256(json.dumps(key_material, sort_keys=True).encode()).hexdigest()
        npz = cache / "sequences" / _file_name(pair.name)
        entry: dict[str, Any] = {
            "name": pair.name,
            "wav": {"path": str(pair.wav.resolve()), "sha256": wav_hash, "bytes": pair.wav.stat().st_size},
            "bvh": {"path": str(pair.bvh.resolve()), "sha256": bvh_hash, "bytes": pair.bvh.stat().st_size},
            "skeleton_ref": skeleton_ref,
            "audio_offset_s": pair.audio_offset_s,
            "speaker": pair.speaker,
            "role": pair.role,
            "npz": f"sequences/{npz.name}",
            "cache_key": key,
        }
        old = previous.get(pair.name)
        if old is not None and old.get("cache_key") == key and npz.is_file() and (
                sha256_of(npz) == old.get("npz_sha256")):
            entry.update({k: old[k] for k in ("n_steps", "first_step", "audio", "motion", "skeleton", "npz_sha256")})
            entry["reused"] = True
        else:
            todo.append(_Job(pair, skeleton_ref, tolerance, settings, npz))
        entries[pair.name] = entry

    problems: list[str] = []
    say(f"{len(todo)} of {len(entries)} sequences to build, {len(entries) - len(todo)} reused from {cache}")
    bar = progress_bar(len(todo), "gesture-corpus build", quiet=not show_bar, unit="pair")

    def finish(k: int, name: str, result: dict[str, Any] | str) -> None:
        bar.update(1)
        if isinstance(result, str):
            problems.append(result)
            return
        entries[name].update(result)
        entries[name]["reused"] = False
        message = f"built {name}: {result['n_steps']} steps ({k}/{len(todo)})"
        if bar.disable:
            say(message)
        else:
            bar.write(message)

    with bar:
        if jobs > 1 and len(todo) > 1:
            with ProcessPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
                for k, (name, result) in enumerate(pool.map(_ingest_or_message, todo), 1):
                    finish(k, name, result)
        else:
            for k, job in enumerate(todo, 1):
                finish(k, *_ingest_or_message(job))
    if problems:
        raise CorpusBuildError(problems)

    splits = assign_splits(entries, {p.name: p.split for p in source.pairs}, settings.test_fraction)
    for name, entry in entries.items():
        entry["split"] = splits[name]
    warnings = [*source.skipped, *corpus_warnings(list(entries.values()), settings.steps_per_second)]
    for warning in warnings:
        say(f"warning: {warning}")
    removed = []
    keep = {Path(e["npz"]).name for e in entries.values()}
    for stale in (cache / "sequences").glob("*.npz"):
        if stale.name not in keep:
            stale.unlink()
            removed.append(stale.stem)
    manifest = {
        "format": CACHE_FORMAT,
        "synthetic": source.synthetic,
        "note": SYNTHETIC_NOTE if source.synthetic else "recorded corpus",
        "description": source.description,
        "source_dir": str(source.root.resolve()),
        "source_manifest": str(source.manifest.resolve()) if source.manifest else None,
        "layout": source.layout,
        "skipped": list(source.skipped),
        "settings": settings_json,
        "duration_tolerance_s": tolerance,
        "versions": versions,
        "x_columns": {"raw": ["f0_hz", "df0_dt_hz_per_s", "intensity_db"],
                      "speaker_normalized": ["z_f0_semitones", "z_df0_dt", "z_intensity"]},
        "y_columns": ["T", "V", "D", "A", "C"],
        "split_rule": "the layout's or manifest's 'split' where given, else the first round(test_fraction * n) "
                      "names in sha256 order are test",
        "splits": {s: [n for n in entries if splits[n] == s] for s in SPLITS},
        "warnings": warnings,
        "undefined_segments_merged": sum(int(e["motion"].get("n_undefined_merged", 0)) for e in entries.values()),
        "sequences": list(entries.values()),
    }
    tmp = cache / (CACHE_MANIFEST_NAME + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, cache / CACHE_MANIFEST_NAME)
    built = tuple(j.pair.name for j in todo)
    return BuildReport(cache, built, tuple(n for n in entries if n not in built), tuple(sorted(removed)),
                       source.layout, tuple(warnings))


#: the report's training corpus: 12 minutes (section 2.1)
REPORT_TRAIN_MINUTES = 12.0
#: the report's continuous HMMs have 48 states; fewer than this many training steps per state leaves most
#: states with a handful of steps (hmmlearn then reports degenerate solutions)
MIN_STEPS_PER_STATE = 10
REPORT_STATES = 48


def corpus_warnings(entries: Sequence[Mapping[str, Any]], steps_per_second: float) -> list[str]:
    """What a user should know before training on these built sequences (their ``corpus.json`` entries with
    ``split``): tiny splits (with their step counts and the floor they miss, naming the files), mixed skeletons,
    mixed sample rates, downmixed audio, audio fixed on loading, and merged undefined segments."""

    warnings = []
    for split, floor, why in (
            ("train", MIN_STEPS_PER_STATE * REPORT_STATES,
             f"{MIN_STEPS_PER_STATE} steps per state of the report's {REPORT_STATES}-state HMMs"),
            ("test", 1, "one step: gesture-eval needs a test split")):
        members = [e for e in entries if e.get("split") == split]
        steps = sum(int(e["n_steps"]) for e in members)
        if steps < floor:
            files = ", ".join(f"{Path(e['wav']['path']).name} ({e['n_steps']} steps)" for e in members[:6])
            warnings.append(f"the {split} split has {steps} steps ({steps / steps_per_second / 60:.2f} min) in "
                            f"{len(members)} sequence(s), below the floor of {floor} steps ({why})"
                            + (f": {files}" if files else ""))
    train_minutes = sum(int(e["n_steps"]) for e in entries if e.get("split") == "train") / steps_per_second / 60
    if 0 < train_minutes < REPORT_TRAIN_MINUTES:
        warnings.append(f"{train_minutes:.1f} training minutes, fewer than the report's {REPORT_TRAIN_MINUTES:g} "
                        f"(section 2.1): expect weaker models than its tables")
    warnings += consistency_warnings([(str(e["name"]), str(e["skeleton"]["name"]), int(e["audio"]["sample_rate"]),
                                       int(e["audio"].get("channels", 1))) for e in entries])
    for e in entries:
        for problem in e["audio"].get("problems", []):
            warnings.append(f"{e['wav']['path']}: {problem}")
    merged = [(str(e["name"]), int(e["motion"].get("n_undefined_merged", 0))) for e in entries]
    if any(n for _, n in merged):
        warnings.append(f"{sum(n for _, n in merged)} segment(s) with an undefined motion parameter (no hand motion) "
                        f"merged into a neighbour: " + ", ".join(f"{name} {n}" for name, n in merged if n))
    return warnings


def _skeleton_ref_hash(ref: str | None) -> str | None:
    if ref is None:
        return None
    try:
        return _skeleton_hash(load_skeleton_map(ref))
    except SkeletonMapError:
        return None  # reported with the file when the pair is ingested


def _previous_entries(path: Path) -> dict[str, dict[str, Any]]:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {}  # a damaged cache is rebuilt
    if not isinstance(data, dict) or data.get("format") != CACHE_FORMAT:
        return {}
    return {e["name"]: e for e in data.get("sequences", []) if isinstance(e, dict) and "name" in e}


# ---------------------------------------------------------------------------------------------- loading
@dataclass(frozen=True)
class CorpusSequence:
    """One pair on the grid: what the models of chapter 5 consume, plus what it was made from."""

    name: str
    split: Split
    #: (T,) step start times, seconds on the motion clock
    times_s: np.ndarray
    #: (T, 3) x_t = (F0, dF0/dt, I) of section 5.1 in the features chosen at load time
    x: np.ndarray
    #: (T, 3) in Hz, Hz/s, dB
    x_raw: np.ndarray
    #: (T, 3) per-speaker z-scores (F0 in semitones): against all the speaker's syllables where the speaker
    #: is known, else :attr:`x_recording_normalized`
    x_speaker_normalized: np.ndarray
    #: (T, 5) y_t = (T, V, D, A, C) in the reading chosen at load time, section 5.1
    y: np.ndarray
    y_printed: np.ndarray
    y_magnitude: np.ndarray
    #: (T,) fraction of each step covered by syllables / by voiced speech
    speech_fraction: np.ndarray
    voiced_fraction: np.ndarray
    syllables: SyllableTable
    #: (K, 2) segment start and end, seconds
    segments_s: np.ndarray
    speaker: str | None
    synthetic: bool
    #: the sequence's entry of corpus.json (sources, hashes, sizes)
    info: Mapping[str, Any]
    #: (T, 3) z-scores against the recording's own running statistics (:func:`speaker_normalized_table`)
    x_recording_normalized: np.ndarray | None = None

    @property
    def n_steps(self) -> int:
        return int(self.x.shape[0])


@dataclass(frozen=True)
class Corpus:
    """A loaded corpus cache."""

    sequences: tuple[CorpusSequence, ...]
    manifest: Mapping[str, Any]
    reading: Reading
    cache_dir: Path
    features: Features = "raw"

    @property
    def synthetic(self) -> bool:
        return bool(self.manifest.get("synthetic", False))

    @property
    def train(self) -> list[CorpusSequence]:
        return [s for s in self.sequences if s.split == "train"]

    @property
    def val(self) -> list[CorpusSequence]:
        """The validation split (GENEA's ``val``, a layout's ``dev``/``validation`` folder, or the manifest's)."""
        return [s for s in self.sequences if s.split == "val"]

    @property
    def test(self) -> list[CorpusSequence]:
        return [s for s in self.sequences if s.split == "test"]

    @property
    def steps_per_second(self) -> float:
        return float(self.manifest["settings"]["steps_per_second"])

    def xy(self, split: Split) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Lists of x (T, 3) and y (T, 5) arrays of one split, as the models' ``fit(X_list, Y_list)`` takes."""
        chosen = {"train": self.train, "val": self.val, "test": self.test}[split]
        return [s.x for s in chosen], [s.y for s in chosen]


def load_corpus(cache_dir: str | Path, reading: Reading = DEFAULT_READING, features: Features = DEFAULT_FEATURES,
                verify: bool = True) -> Corpus:
    """Load a cache written by :func:`build_corpus`; ``reading`` picks y (section 3.3, printed or magnitude),
    ``features`` picks x: ``raw`` (Hz, Hz/s, dB) or ``speaker_normalized`` (z-scores, as the prosody node's
    ``normalized_*`` fields).

    With ``verify`` each npz is checked against its sha256 in ``corpus.json``.
    """
    if reading not in ("printed", "magnitude"):
        raise ValueError(f"reading must be 'printed' or 'magnitude', got {reading!r}")
    if features not in FEATURES:
        raise ValueError(f"features must be one of {FEATURES}, got {features!r}")
    cache = Path(cache_dir)
    path = cache / CACHE_MANIFEST_NAME
    if not path.is_file():
        raise CorpusError(f"{path}: no corpus manifest; run 'gesture-corpus build DIR -o {cache}' first")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ManifestError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != CACHE_FORMAT:
        raise ManifestError(f"{path}: format {manifest.get('format') if isinstance(manifest, dict) else None!r} "
                            f"is not {CACHE_FORMAT!r}; rebuild the cache")
    loaded: list[tuple[dict[str, Any], dict[str, np.ndarray]]] = []
    for entry in manifest["sequences"]:
        npz = cache / entry["npz"]
        if not npz.is_file():
            raise CorpusError(f"{npz}: listed in {path} but missing; rebuild the cache")
        if verify and sha256_of(npz) != entry["npz_sha256"]:
            raise CorpusError(f"{npz}: sha256 differs from {path}; the cache was modified, rebuild it")
        with np.load(npz, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        loaded.append((entry, arrays))
    pooled = _speaker_pooled_x(loaded, float(manifest["settings"]["steps_per_second"]))
    sequences = []
    for entry, arrays in loaded:
        syllables = SyllableTable(*(arrays[f"syllable_{k}"] for k in (
            "start_s", "end_s", "mean_f0_hz", "mean_df0_dt_hz_per_s", "mean_intensity_db", "voiced_fraction")))
        arrays["x_recording_normalized"] = arrays["x_speaker_normalized"]
        if entry["name"] in pooled:
            arrays["x_speaker_normalized"] = pooled[entry["name"]]
        sequences.append(CorpusSequence(
            name=entry["name"], split=entry["split"], times_s=arrays["times_s"], x=arrays[f"x_{features}"],
            x_raw=arrays["x_raw"], x_speaker_normalized=arrays["x_speaker_normalized"],
            y=arrays[f"y_{reading}"], y_printed=arrays["y_printed"], y_magnitude=arrays["y_magnitude"],
            speech_fraction=arrays["speech_fraction"], voiced_fraction=arrays["voiced_fraction"],
            syllables=syllables,
            segments_s=np.stack([arrays["segment_start_s"], arrays["segment_end_s"]], axis=1).reshape(-1, 2),
            speaker=entry.get("speaker"), synthetic=bool(manifest.get("synthetic", False)), info=entry,
            x_recording_normalized=arrays["x_recording_normalized"],
        ))
    return Corpus(tuple(sequences), manifest, reading, cache, features)


def _speaker_pooled_x(loaded: Sequence[tuple[Mapping[str, Any], Mapping[str, np.ndarray]]],
                      steps_per_second: float) -> dict[str, np.ndarray]:
    """Per-speaker normalised x of every sequence whose speaker is known: z-scores against the statistics of
    all that speaker's syllables (F0 in semitones, dF0/dt, I), as a prosody node calibrated on the speaker
    publishes them. Sequences without a speaker keep the per-recording running z-scores of the build."""
    by_speaker: dict[str, list[tuple[Mapping[str, Any], Mapping[str, np.ndarray]]]] = {}
    for entry, arrays in loaded:
        if entry.get("speaker"):
            by_speaker.setdefault(str(entry["speaker"]), []).append((entry, arrays))
    pooled: dict[str, np.ndarray] = {}
    for members in by_speaker.values():
        f0 = np.concatenate([a["syllable_mean_f0_hz"] for _, a in members])
        with np.errstate(divide="ignore", invalid="ignore"):
            semitones = np.where(f0 > 0, 12.0 * np.log2(f0), np.nan)
        columns = (semitones, np.concatenate([a["syllable_mean_df0_dt_hz_per_s"] for _, a in members]),
                   np.concatenate([a["syllable_mean_intensity_db"] for _, a in members]))
        stats = []
        for values, floor in zip(columns, (MIN_STD["f0_st"], MIN_STD["df0_dt"], MIN_STD["intensity_db"]), strict=True):
            finite = values[np.isfinite(values)]
            stats.append((float(finite.mean()), max(float(finite.std()), floor)) if finite.size else (0.0, floor))
        (f0_mean, f0_std), (slope_mean, slope_std), (int_mean, int_std) = stats
        for entry, arrays in members:
            with np.errstate(divide="ignore", invalid="ignore"):
                st = np.where(arrays["syllable_mean_f0_hz"] > 0, 12.0 * np.log2(arrays["syllable_mean_f0_hz"]), np.nan)
            table = SyllableTable(
                arrays["syllable_start_s"], arrays["syllable_end_s"], (st - f0_mean) / f0_std,
                (arrays["syllable_mean_df0_dt_hz_per_s"] - slope_mean) / slope_std,
                (arrays["syllable_mean_intensity_db"] - int_mean) / int_std, arrays["syllable_voiced_fraction"])
            grid = TimeGrid(steps_per_second, int(entry["first_step"]), int(entry["n_steps"]),
                            float(entry.get("audio_offset_s", 0.0)))
            floor_z = (float(entry["audio"]["silence_floor_db"]) - int_mean) / int_std
            pooled[str(entry["name"])] = prosody_on_grid(table, grid, floor_z).x
    return pooled
