"""Exact reader and writer of Biovision Hierarchy (BVH) motion-capture files (report section 2.1).

A BVH file has two parts:

``HIERARCHY``
    a tree of ``ROOT`` / ``JOINT`` blocks, each with an ``OFFSET x y z`` (translation from the parent in the
    parent's frame, in file units) and ``CHANNELS n name...`` (3 or 6 channels, any of ``X/Y/Z position``
    and ``X/Y/Z rotation`` in any order), and leaf ``End Site`` blocks with an ``OFFSET`` only;
``MOTION``
    ``Frames: N``, ``Frame Time: dt`` (seconds), then N lines of numbers, one value per channel, in the
    order the channels were declared (depth-first over the hierarchy).

Conventions used by :mod:`gesture_motion.kinematics` (they are the ones of the Biovision format and of the
GENEA/Trinity/Talking-With-Hands exports): rotation channels are Euler angles in degrees, applied as
*intrinsic* rotations in the order they are listed (``Zrotation Xrotation Yrotation`` means
``R = Rz @ Rx @ Ry``); position channels, when a joint has them, *replace* the corresponding component of
the joint's OFFSET (the GENEA files repeat each joint's offset in its position channels).

:func:`read_bvh` returns a :class:`BvhMotion`; :func:`write_bvh` writes one back (round-trip exact up to
the printed precision). Malformed files raise :class:`BvhFormatError` naming the file, the line, what was
expected and what was found.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Canonical channel names; BVH files spell them with varying case ("Xrotation", "XROTATION").
CHANNEL_NAMES: tuple[str, ...] = (
    "Xposition",
    "Yposition",
    "Zposition",
    "Xrotation",
    "Yrotation",
    "Zrotation",
)
_CHANNEL_BY_LOWER = {name.lower(): name for name in CHANNEL_NAMES}


class BvhFormatError(ValueError):
    """A BVH file does not follow the format; the message names file, line, expected and found."""

    def __init__(self, source: str, line: int | None, expected: str, got: str) -> None:
        where = f"{source}, line {line}" if line is not None else source
        super().__init__(f"{where}: expected {expected}, got {got}")
        self.source = source
        self.line = line
        self.expected = expected
        self.got = got


@dataclass
class BvhMotion:
    """A BVH skeleton and its motion, exactly as stored in the file (file units, degrees).

    Joints are in file (depth-first) order, so every parent precedes its children. End sites are kept
    separately: they carry no channels and are only needed to draw or write the skeleton.
    """

    joint_names: list[str]
    #: index of each joint's parent in ``joint_names``; -1 for the root(s)
    parents: np.ndarray
    #: (J, 3) OFFSET of each joint from its parent, file units
    offsets: np.ndarray
    #: channel names of each joint, in file order (canonical spelling, e.g. "Zrotation")
    channels: list[tuple[str, ...]]
    #: seconds between frames ("Frame Time")
    frame_time: float
    #: (F, C) channel values, C = sum of channel counts, columns in file order
    frames: np.ndarray
    #: joint index that owns each End Site
    end_site_parents: list[int] = field(default_factory=list)
    #: (E, 3) OFFSET of each End Site from its joint, file units
    end_site_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: where the motion came from (file path or a description), used in error messages
    source: str = "<memory>"

    def __post_init__(self) -> None:
        self.parents = np.asarray(self.parents, dtype=int)
        self.offsets = np.asarray(self.offsets, dtype=float).reshape(-1, 3)
        self.frames = np.asarray(self.frames, dtype=float)
        self.end_site_offsets = np.asarray(self.end_site_offsets, dtype=float).reshape(-1, 3)
        n_joints = len(self.joint_names)
        if self.parents.shape != (n_joints,) or self.offsets.shape != (n_joints, 3):
            raise ValueError(
                f"{self.source}: parents/offsets must have one entry per joint ({n_joints}), "
                f"got {self.parents.shape} and {self.offsets.shape}"
            )
        if len(self.channels) != n_joints:
            raise ValueError(f"{self.source}: {len(self.channels)} channel lists for {n_joints} joints")
        for name, channels in zip(self.joint_names, self.channels, strict=True):
            rotations = [c for c in channels if c.endswith("rotation")]
            if (len(channels) not in (3, 6) or set(channels) - set(CHANNEL_NAMES) or len(set(channels)) != len(channels)
                    or len(rotations) != 3):
                raise ValueError(f"{self.source}: joint {name} has channels {channels}; expected 3 or 6 distinct "
                                 f"names from {CHANNEL_NAMES} including X, Y and Z rotation")
        for j, parent in enumerate(self.parents):
            if not -1 <= parent < j:
                raise ValueError(f"{self.source}: joint {self.joint_names[j]} has parent {parent}, "
                                 "expected an earlier joint index or -1")
        if self.frames.ndim != 2 or self.frames.shape[1] != self.n_channels:
            raise ValueError(
                f"{self.source}: frames must be (n_frames, {self.n_channels}), got {self.frames.shape}"
            )
        if len(self.end_site_parents) != len(self.end_site_offsets):
            raise ValueError(f"{self.source}: end_site_parents and end_site_offsets differ in length")
        if not (self.frame_time > 0 and math.isfinite(self.frame_time)):
            raise ValueError(f"{self.source}: frame_time must be a positive number, got {self.frame_time}")

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame, seconds."""
        return max(self.n_frames - 1, 0) * self.frame_time

    @property
    def channel_starts(self) -> np.ndarray:
        """(J,) column of each joint's first channel in :attr:`frames`."""
        counts = [len(c) for c in self.channels]
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int) if counts else np.zeros(0, int)

    def joint_index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"{self.source}: no joint named {name!r}; joints are {self.joint_names}") from None

    def joint_channels(self, joint: int | str) -> np.ndarray:
        """(F, n) values of one joint's channels, in the joint's channel order."""
        j = self.joint_index(joint) if isinstance(joint, str) else joint
        start = int(self.channel_starts[j])
        return self.frames[:, start : start + len(self.channels[j])]


@dataclass
class _Token:
    text: str
    line: int


def _tokens(lines: Sequence[str], first_line: int) -> Iterator[_Token]:
    for number, line in enumerate(lines, start=first_line):
        for text in line.split():
            yield _Token(text, number)


class _HierarchyParser:
    """Recursive-descent parser over whitespace-separated tokens of the HIERARCHY section."""

    def __init__(self, source: str, lines: Sequence[str]) -> None:
        self.source = source
        self.tokens = list(_tokens(lines, 1))
        self.pos = 0
        self.last_line = len(lines)
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_parents: list[int] = []
        self.end_offsets: list[list[float]] = []

    def _error(self, expected: str, token: _Token | None) -> BvhFormatError:
        if token is None:
            return BvhFormatError(self.source, self.last_line, expected, "end of file")
        return BvhFormatError(self.source, token.line, expected, repr(token.text))

    def _next(self, expected: str) -> _Token:
        if self.pos >= len(self.tokens):
            raise self._error(expected, None)
        token = self.tokens[self.pos]
        self.pos += 1
        return token

    def _peek(self) -> _Token | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def _keyword(self, word: str) -> _Token:
        token = self._next(f"'{word}'")
        if token.text.upper() != word.upper():
            raise self._error(f"'{word}'", token)
        return token

    def _number(self, what: str) -> float:
        token = self._next(what)
        try:
            value = float(token.text)
        except ValueError:
            raise self._error(what, token) from None
        if not math.isfinite(value):
            raise self._error(what + " (finite)", token)
        return value

    def _offset(self) -> list[float]:
        self._keyword("OFFSET")
        return [self._number(f"OFFSET {axis} value (a number)") for axis in "xyz"]

    def parse(self) -> None:
        """Parse the ROOT blocks; stop at MOTION or at the end of the given lines."""
        self._keyword("HIERARCHY")
        token = self._peek()
        if token is None or token.text.upper() != "ROOT":
            raise self._error("'ROOT'", token)
        while (token := self._peek()) is not None and token.text.upper() == "ROOT":
            self.pos += 1
            self._joint(-1)
        token = self._peek()
        if token is not None and token.text.upper() != "MOTION":
            raise self._error("'ROOT' or 'MOTION'", token)

    def _joint(self, parent: int) -> None:
        name_token = self._next("a joint name")
        if name_token.text in ("{", "}"):
            raise self._error("a joint name", name_token)
        if name_token.text in self.names:
            raise self._error("a unique joint name", name_token)
        index = len(self.names)
        self.names.append(name_token.text)
        self.parents.append(parent)
        self._keyword("{")
        self.offsets.append(self._offset())
        self._keyword("CHANNELS")
        count_token = self._next("a channel count (3 or 6)")
        if count_token.text not in ("3", "6"):
            raise self._error("a channel count (3 or 6)", count_token)
        names = []
        for _ in range(int(count_token.text)):
            channel = self._next("a channel name (Xposition ... Zrotation)")
            canonical = _CHANNEL_BY_LOWER.get(channel.text.lower())
            if canonical is None:
                raise self._error("a channel name (Xposition ... Zrotation)", channel)
            if canonical in names:
                raise self._error(f"channels of {name_token.text} without repetition", channel)
            names.append(canonical)
        if sum(n.endswith("rotation") for n in names) != 3:
            raise self._error(f"three rotation channels for joint {name_token.text}", count_token)
        self.channels.append(tuple(names))
        while True:
            token = self._next("'JOINT', 'End Site' or '}'")
            word = token.text.upper()
            if word == "}":
                return
            if word == "JOINT":
                self._joint(index)
            elif word == "END":
                site = self._next("'Site' after 'End'")
                if site.text.upper() != "SITE":
                    raise self._error("'Site' after 'End'", site)
                self._keyword("{")
                self.end_parents.append(index)
                self.end_offsets.append(self._offset())
                self._keyword("}")
            else:
                raise self._error("'JOINT', 'End Site' or '}'", token)


def _header_value(source: str, line_no: int, line: str, key: str) -> str:
    """Value after 'Frames:' or 'Frame Time:' (case and whitespace tolerant)."""
    text = line.strip()
    if not text.lower().startswith(key.lower()):
        raise BvhFormatError(source, line_no, f"'{key} <value>'", repr(text[:60]) if text else "an empty line")
    value = text[len(key) :].strip()
    if not value:
        raise BvhFormatError(source, line_no, f"a value after '{key}'", "nothing")
    return value


def parse_bvh(text: str, source: str = "<string>") -> BvhMotion:
    """Parse the text of a BVH file. ``source`` names it in error messages."""
    lines = text.splitlines()
    motion_index = next((i for i, line in enumerate(lines) if line.strip().upper() == "MOTION"), None)
    hierarchy_lines = lines if motion_index is None else lines[:motion_index]
    parser = _HierarchyParser(source, hierarchy_lines)
    parser.parse()  # reports errors inside the hierarchy, or a stray token where MOTION should be
    if motion_index is None:
        raise BvhFormatError(source, len(lines), "'MOTION'", "end of file")

    # MOTION section: "Frames: N", "Frame Time: dt", then N lines of numbers
    body = [(i + 1, line) for i, line in enumerate(lines[motion_index + 1 :], start=motion_index + 1)]
    body_nonempty = [(n, line) for n, line in body if line.strip()]
    if len(body_nonempty) < 2:
        got_line = body_nonempty[0][0] if body_nonempty else len(lines)
        raise BvhFormatError(source, got_line, "'Frames:' and 'Frame Time:' lines", "end of file")
    (frames_line, frames_text), (time_line, time_text) = body_nonempty[:2]
    frames_value = _header_value(source, frames_line, frames_text, "Frames:")
    try:
        n_frames = int(frames_value)
    except ValueError:
        raise BvhFormatError(source, frames_line, "an integer frame count", repr(frames_value)) from None
    if n_frames < 0:
        raise BvhFormatError(source, frames_line, "a non-negative frame count", str(n_frames))
    time_value = _header_value(source, time_line, time_text, "Frame Time:")
    try:
        frame_time = float(time_value)
    except ValueError:
        raise BvhFormatError(source, time_line, "a frame time in seconds", repr(time_value)) from None
    if not (frame_time > 0 and math.isfinite(frame_time)):
        raise BvhFormatError(source, time_line, "a positive frame time", time_value)

    n_channels = sum(len(c) for c in parser.channels)
    data_lines = body_nonempty[2:]
    if len(data_lines) < n_frames:
        last = data_lines[-1][0] if data_lines else time_line
        raise BvhFormatError(
            source, last, f"{n_frames} frame lines (header 'Frames: {n_frames}')",
            f"{len(data_lines)} (file truncated?)",
        )
    if len(data_lines) > n_frames:
        raise BvhFormatError(
            source, data_lines[n_frames][0], f"only {n_frames} frame lines (header 'Frames: {n_frames}')",
            f"{len(data_lines)} lines",
        )
    frames = np.empty((n_frames, n_channels))
    for row, (line_no, line) in enumerate(data_lines):
        values = line.split()
        if len(values) != n_channels:
            raise BvhFormatError(source, line_no, f"{n_channels} channel values in frame {row}",
                                 f"{len(values)}")
        try:
            frames[row] = np.array(values, dtype=float)
        except ValueError:
            bad = next(v for v in values if not _is_float(v))
            raise BvhFormatError(source, line_no, f"numeric channel values in frame {row}", repr(bad)) from None
    if not np.all(np.isfinite(frames)):
        row = int(np.argwhere(~np.isfinite(frames))[0, 0])
        raise BvhFormatError(source, data_lines[row][0], f"finite channel values in frame {row}", "nan/inf")

    return BvhMotion(
        joint_names=parser.names,
        parents=np.array(parser.parents, dtype=int),
        offsets=np.array(parser.offsets, dtype=float).reshape(-1, 3),
        channels=parser.channels,
        frame_time=frame_time,
        frames=frames,
        end_site_parents=parser.end_parents,
        end_site_offsets=np.array(parser.end_offsets, dtype=float).reshape(-1, 3),
        source=source,
    )


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_bvh(path: str | Path) -> BvhMotion:
    """Read a BVH file; raises :class:`BvhFormatError` (file, line, expected, got) if it is malformed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise BvhFormatError(str(path), None, "UTF-8/ASCII text", f"undecodable bytes ({exc.reason})") from None
    return parse_bvh(text, source=str(path))


def format_bvh(motion: BvhMotion, precision: int = 6) -> str:
    """The BVH text of ``motion``; values printed with ``precision`` decimals."""
    children: dict[int, list[int]] = {j: [] for j in range(-1, motion.n_joints)}
    for j, parent in enumerate(motion.parents):
        children[int(parent)].append(j)
    sites: dict[int, list[int]] = {j: [] for j in range(motion.n_joints)}
    for e, parent in enumerate(motion.end_site_parents):
        sites[parent].append(e)

    def number(value: float) -> str:
        text = f"{value:.{precision}f}"
        return "0." + "0" * precision if text.lstrip("-").strip("0.") == "" else text

    out = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        keyword = "ROOT" if motion.parents[j] < 0 else "JOINT"
        out.append(f"{pad}{keyword} {motion.joint_names[j]}")
        out.append(f"{pad}{{")
        out.append(f"{pad}\tOFFSET " + " ".join(number(v) for v in motion.offsets[j]))
        out.append(f"{pad}\tCHANNELS {len(motion.channels[j])} " + " ".join(motion.channels[j]))
        for child in children[j]:
            emit(child, depth + 1)
        for e in sites[j]:
            out.append(f"{pad}\tEnd Site")
            out.append(f"{pad}\t{{")
            out.append(f"{pad}\t\tOFFSET " + " ".join(number(v) for v in motion.end_site_offsets[e]))
            out.append(f"{pad}\t}}")
        out.append(f"{pad}}}")

    for root in children[-1]:
        emit(root, 0)
    emitted = [line.split()[1] for line in out if line.lstrip().startswith(("ROOT ", "JOINT "))]
    if emitted != motion.joint_names:
        # frame columns follow joint index order, the file follows depth-first order: they must agree
        raise ValueError(f"{motion.source}: joints are not in depth-first order (parents before children, "
                         f"each subtree contiguous); cannot write them as BVH")
    out.append("MOTION")
    out.append(f"Frames: {motion.n_frames}")
    out.append(f"Frame Time: {motion.frame_time:.{max(precision, 8)}g}")
    out.extend(" ".join(number(v) for v in row) for row in motion.frames)
    return "\n".join(out) + "\n"


def write_bvh(motion: BvhMotion, path: str | Path, precision: int = 6) -> None:
    """Write ``motion`` as a BVH file (tabs for indentation, one frame per line).

    Joints must be in depth-first order (parents before children), as :func:`read_bvh` returns them;
    the writer emits children in index order, so a motion read from a file is written back in the
    same channel order.
    """
    Path(path).write_text(format_bvh(motion, precision), encoding="utf-8")
