"""Standard corpus layouts: WAV+BVH pairs, their splits and speakers, found from the folders alone.

:func:`find_layout` recognises, in this order (a ``manifest.yaml`` at the top overrides all of them,
see :mod:`gesture_model.corpus`):

``genea2023``
    split folders ``trn``/``val``/``tst`` (GENEA Challenge 2023), each with ``main-agent/`` and
    ``interloctr/`` role folders holding ``wav/`` and ``bvh/``. Speech and motion are per role: the
    main agent's WAV goes with the main agent's BVH. The role is kept (``PairSpec.role``); the files do
    not name the person, so the speaker is unknown.
``genea2022``
    split folders ``trn``/``val``/``tst`` with ``wav/`` and ``bvh/`` inside (GENEA Challenge 2022).
``split-folders``
    split folders ``train``/``test`` (also ``training``, ``validation``/``valid``/``dev``, ``testing``)
    with ``wav/`` and ``bvh/`` (or ``Audio/`` and ``Motion/``, or pairs side by side) inside.
``trinity``
    ``Audio/`` and ``Motion/`` folders (Trinity Speech-Gesture), at the top or inside split folders.
``beat``
    BEAT-style takes ``NAME.wav`` + ``NAME.bvh`` side by side, named ``<id>_<speaker>_<kind>_<a>_<b>``
    (e.g. ``2_scott_0_1_1``), at the top or in one folder per speaker; the speaker is ``<id>_<speaker>``.
``flat``
    ``X.wav`` + ``X.bvh`` side by side, or in ``wav/`` and ``bvh/``.

Split folders give each pair its split: ``trn``/``train`` -> train, ``val``/``dev`` -> val, ``tst``/``test``
-> test. In the challenge layouts (``trn``/``val``/``tst``) the test motion is often withheld: a ``tst`` WAV
without its BVH is skipped (listed in :attr:`CorpusSource.skipped`); everywhere else a file without its
partner is an error. Pair names are the file stems, prefixed with their folder (``test/x``) where two
folders hold the same stem.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from gesture_model.corpus_source import CorpusError, CorpusSource, MissingPartnerError, PairSpec, Split

#: folder name (lower case) -> split
SPLIT_FOLDERS: dict[str, Split] = {
    "train": "train", "training": "train", "trn": "train",
    "val": "val", "valid": "val", "validation": "val", "dev": "val",
    "test": "test", "testing": "test", "tst": "test",
}
#: the GENEA challenges' split folder names
CHALLENGE_SPLITS = frozenset({"trn", "val", "tst"})
#: GENEA 2023's per-role folders
ROLE_FOLDERS = ("main-agent", "interloctr")
AUDIO_FOLDERS = ("wav", "audio")
MOTION_FOLDERS = ("bvh", "motion")
#: BEAT take names: speaker id, speaker name, then three numbers (kind, session, take)
BEAT_NAME = re.compile(r"^(?P<id>\d+)_(?P<name>[A-Za-z]+)_\d+_\d+_\d+$")


def _subfolders(folder: Path) -> dict[str, Path]:
    return {p.name.lower(): p for p in sorted(folder.iterdir()) if p.is_dir()} if folder.is_dir() else {}


def _files(folder: Path, suffix: str) -> list[Path]:
    return [p for p in sorted(folder.iterdir()) if p.is_file() and p.suffix.lower() == suffix]


@dataclass(frozen=True)
class _Unit:
    """A folder whose WAV and BVH files pair by stem."""

    folder: Path
    split: Split | None
    role: str | None
    withheld_motion_ok: bool


def _pair_folders(unit: Path) -> tuple[list[Path], list[Path], bool]:
    """The folders holding a unit's WAVs and BVHs (the unit itself and its audio/motion folders)."""
    sub = _subfolders(unit)
    audio = [sub[n] for n in AUDIO_FOLDERS if n in sub]
    motion = [sub[n] for n in MOTION_FOLDERS if n in sub]
    trinity = any(p.name == "Audio" for p in audio) or any(p.name == "Motion" for p in motion)
    return [unit, *audio], [unit, *motion], trinity


def find_layout(root: str | Path) -> CorpusSource:
    """The pairs of ``root`` with their layout's name and the files skipped (see the module docstring);
    CorpusError naming what is wrong."""
    root = Path(root)
    if not root.is_dir():
        raise CorpusError(f"{root}: not a directory")
    top = _subfolders(root)
    splits: dict[Split, Path] = {}
    for name, folder in top.items():
        split = SPLIT_FOLDERS.get(name)
        if split is None:
            continue
        if split in splits:
            raise CorpusError(f"{root}: folders {splits[split].name!r} and {folder.name!r} are both the {split} split; "
                              f"keep one or write a manifest.yaml")
        splits[split] = folder
    challenge = bool(splits) and {p.name.lower() for p in splits.values()} <= CHALLENGE_SPLITS
    bases: list[tuple[Path, Split | None]] = [(f, s) for s, f in splits.items()] if splits else [(root, None)]
    units: list[_Unit] = []
    roles_seen = False
    for base, split in bases:
        sub = _subfolders(base)
        roles = [r for r in ROLE_FOLDERS if r in sub]
        if roles:
            roles_seen = True
            units += [_Unit(sub[r], split, r, challenge and split == "test") for r in roles]
            continue
        units.append(_Unit(base, split, None, challenge and split == "test"))
        if split is None and not _has_pairs(base):
            # BEAT: one folder per speaker, takes side by side inside
            units += [_Unit(f, None, None, False) for f in sub.values() if _files(f, ".wav") and
                      all(BEAT_NAME.match(w.stem) for w in _files(f, ".wav"))]

    found: list[tuple[_Unit, str, Path, Path]] = []
    problems: list[str] = []
    skipped: list[str] = []
    trinity = False
    for unit in units:
        wav_dirs, bvh_dirs, is_trinity = _pair_folders(unit.folder)
        trinity |= is_trinity
        wavs = _by_stem(wav_dirs, ".wav")
        bvhs = _by_stem(bvh_dirs, ".bvh")
        for stem, wav in wavs.items():
            if stem in bvhs:
                found.append((unit, stem, wav, bvhs[stem]))
            elif unit.withheld_motion_ok:
                skipped.append(f"{wav}: no {stem}.bvh (test motion withheld, as in the GENEA challenges); skipped")
            else:
                problems.append(f"{wav}: no matching {stem}.bvh (looked in {', '.join(map(str, bvh_dirs))})")
        problems += [f"{bvh}: no matching {stem}.wav (looked in {', '.join(map(str, wav_dirs))})"
                     for stem, bvh in bvhs.items() if stem not in wavs]
    if problems:
        if len(problems) == 1:
            raise MissingPartnerError(problems[0])
        raise MissingPartnerError(f"{len(problems)} files without a partner:\n  " + "\n  ".join(problems))
    if not found:
        raise CorpusError(
            f"{root}: no WAV+BVH pairs found (looked for X.wav + X.bvh side by side or in wav/ and bvh/ or Audio/ "
            f"and Motion/, optionally inside train/test or trn/val/tst split folders with main-agent/interloctr "
            f"role folders; or write a manifest.yaml)" + (f"; {len(skipped)} WAV(s) without motion skipped"
                                                          if skipped else ""))

    beat = all(BEAT_NAME.match(stem) for _, stem, _, _ in found)
    counts = Counter(stem for _, stem, _, _ in found)
    pairs = []
    for unit, stem, wav, bvh in found:
        name = stem if counts[stem] == 1 else f"{unit.folder.relative_to(root).as_posix()}/{stem}"
        match = BEAT_NAME.match(stem) if beat else None
        speaker = f"{match['id']}_{match['name']}" if match else None
        pairs.append(PairSpec(name, wav, bvh, split=unit.split, speaker=speaker, role=unit.role))
    if roles_seen:
        layout = "genea2023"
    elif challenge:
        layout = "genea2022"
    elif trinity:
        layout = "trinity"
    elif splits:
        layout = "split-folders"
    elif beat:
        layout = "beat"
    else:
        layout = "flat"
    return CorpusSource(root, tuple(sorted(pairs, key=lambda p: p.name)), layout=layout, skipped=tuple(skipped))


def _has_pairs(folder: Path) -> bool:
    wav_dirs, bvh_dirs, _ = _pair_folders(folder)
    return bool(set(_by_stem(wav_dirs, ".wav")) & set(_by_stem(bvh_dirs, ".bvh")))


def _by_stem(folders: list[Path], suffix: str) -> dict[str, Path]:
    found: dict[str, Path] = {}
    for folder in folders:
        for path in _files(folder, suffix):
            if path.stem in found:
                raise CorpusError(f"{path}: a second {suffix} file for {path.stem!r} (first: {found[path.stem]})")
            found[path.stem] = path
    return found


@dataclass(frozen=True)
class PairFacts:
    """What ``gesture-corpus inspect`` reports of one pair, read from the file headers and the BVH."""

    pair: PairSpec
    audio_s: float
    sample_rate: int
    channels: int
    motion_s: float
    fps: float
    #: the skeleton map that fits (detected, or the one given), or why none does
    skeleton: str


def inspect_pairs(source: CorpusSource, skeleton: str | None = None) -> list[PairFacts]:
    """Durations, sample rates, channels, frame rates and skeleton maps of every pair (nothing is analysed)."""
    import soundfile as sf

    from gesture_motion.bvh import read_bvh
    from gesture_motion.skeleton import SkeletonMapError, detect_skeleton_map, load_skeleton_map

    facts = []
    for pair in source.pairs:
        try:
            info = sf.info(str(pair.wav))
        except (sf.LibsndfileError, RuntimeError) as error:
            raise CorpusError(f"{pair.wav}: not a readable audio file ({error})") from None
        motion = read_bvh(pair.bvh)
        ref = pair.skeleton or skeleton or source.skeleton
        try:
            name = load_skeleton_map(ref).name if ref else detect_skeleton_map(motion).name
        except SkeletonMapError as error:
            name = f"none fits ({str(error).split(';')[0]})"
        facts.append(PairFacts(pair, float(info.frames) / info.samplerate, int(info.samplerate), int(info.channels),
                               motion.n_frames * motion.frame_time, 1.0 / motion.frame_time, name))
    return facts


def consistency_warnings(facts: list[tuple[str, str, int, int]]) -> list[str]:
    """Warnings over a corpus's (pair name, skeleton name, sample rate, channels): mixed skeletons, mixed
    sample rates, and multi-channel audio that the analysis downmixes to mono."""
    warnings = []
    by_skeleton = Counter(skeleton for _, skeleton, _, _ in facts)
    if len(by_skeleton) > 1:
        minority = min(by_skeleton, key=lambda k: by_skeleton[k])
        names = [n for n, s, _, _ in facts if s == minority]
        warnings.append(f"mixed skeletons: {dict(by_skeleton)}; the {minority} pair(s) {names[:5]} are measured on "
                        f"another body, so their motion parameters are on another scale; pass --skeleton or split "
                        f"the corpus")
    by_rate = Counter(rate for _, _, rate, _ in facts)
    if len(by_rate) > 1:
        warnings.append(f"mixed sample rates {dict(sorted(by_rate.items()))} (Hz): each file is analysed at its own "
                        f"rate (nothing is resampled); intensity and pitch are comparable, check the recordings "
                        f"came from the same channel")
    downmixed = [n for n, _, _, channels in facts if channels > 1]
    if downmixed:
        warnings.append(f"{len(downmixed)} WAV(s) with more than one channel are downmixed to mono (mean of the "
                        f"channels): {downmixed[:5]}{' ...' if len(downmixed) > 5 else ''}; if the channels hold "
                        f"different speakers, split them first")
    return warnings
