"""A vocabulary of conversational gestures for the project's character, as key poses (report sections 1.2, 2.2).

The motion library the planner chooses from (report section 7.2) should offer what people do while they
talk and listen: beats of either hand or both, small and large; open-palm presentations; two-handed
spreads and pushes; sweeps, raised-hand points and cyclic rolls; the torso leaning and turning with the
gesture and the head nodding on strokes, turning and tilting; and, between phrases, rest and listening
poses. :func:`generate_character_motion` composes such motion for the character
(``urdf/gesture_humanoid.urdf``): "phrases" of one to three gestures alternate with pauses in which the
character rests (arms down) or listens (hands loosely together in front, head tilted, small nods).

Every pose is a key of all the character's hinges; between keys the joints follow minimum-jerk profiles
(:func:`gesture_motion.keyframes.render_keyframes`) whose durations are stretched so that no hinge
exceeds :data:`LIMIT_SHARE` of its URDF velocity limit or of its acceleration limit
(``gesture_humanoid_limits.yaml``), and every key is clamped into the position limits. A key whose
forearm or hand would enter the body (pelvis, torso, head, thighs) or the other arm
(:class:`gesture_motion.self_collision.SelfCollisionChecker`) is moved out: the offending arm is turned
outward and raised sideways step by step until it clears. The frames between keys are checked again by
whoever builds a library (:func:`gesture_motion.self_collision.SelfCollisionChecker.colliding_frames`).

Arm joint vectors are written in the *left-arm convention* (columns :data:`ARM_JOINTS`); the right arm
mirrors them with :data:`MIRROR` (the URDF mirrors hinges about x and z, not those about y or the elbow).
Axes (URDF): x forward, y left, z up; ``shoulder_x`` lifts the arm sideways (-1.4 hangs it down),
``shoulder_z`` < 0 swings it forward, ``shoulder_y`` > 0 turns the forearm inward, ``elbow`` flexes;
``abdomen_y`` > 0 leans forward, ``abdomen_z`` > 0 turns the torso to the left, ``neck_y`` > 0 nods down,
``neck_z`` > 0 turns the head left, ``neck_x`` tilts it.

Everything is drawn from ``numpy.random.default_rng([seed, index])``: the same seed gives the same motion.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gesture_motion.joint_limits import JointLimits, load_joint_limits
from gesture_motion.keyframes import idle_track, render_keyframes

if TYPE_CHECKING:
    from gesture_motion.self_collision import SelfCollisionChecker

ARM_JOINTS: tuple[str, ...] = ("shoulder_x", "shoulder_y", "shoulder_z", "elbow", "wrist_x", "wrist_y", "wrist_z")
#: right-arm angle = MIRROR * left-convention angle
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
TRUNK_JOINTS: tuple[str, ...] = ("abdomen_x", "abdomen_y", "abdomen_z", "neck_x", "neck_y", "neck_z")
#: share of the URDF velocity and acceleration limits a key-to-key move may use at its peak
LIMIT_SHARE = 0.8
#: peak acceleration of a minimum-jerk move of amplitude 1 over 1 s (10 sqrt(3) / 3)
MIN_JERK_PEAK_ACCELERATION = 10.0 * math.sqrt(3.0) / 3.0
#: hands in front of the lower chest, left convention (upper arm forward and in, elbow bent)
READY = np.array([-1.30, 0.20, -0.55, 1.35, 0.0, 0.0, 0.0])
#: the kinds of motion :func:`generate_character_motion` labels; REST_KINDS are the low-energy ones
GESTURE_KINDS: tuple[str, ...] = ("beat", "present", "spread", "push", "sweep", "point", "roll", "shrug")
REST_KINDS: tuple[str, ...] = ("rest", "listen")


@dataclass(frozen=True)
class CharacterMotion:
    """Generated motion: (F, H) hinge angles (columns ``joint_names``) and labelled spans of time."""

    joint_names: tuple[str, ...]
    frame_time: float
    angles: np.ndarray
    #: (start_s, end_s, kind) spans covering the motion; kind in GESTURE_KINDS or REST_KINDS
    spans: tuple[tuple[float, float, str], ...]
    #: stroke apex times (s): where the head nods and beats land
    strokes: tuple[float, ...]
    #: keys moved out of a self-collision while composing
    keys_fixed: int = 0


@dataclass(frozen=True)
class GestureStyle:
    """How often each gesture and rest kind is drawn, and how long phrases and pauses last (seconds)."""

    gesture_weights: Mapping[str, float] = field(default_factory=lambda: {
        "beat": 3.0, "present": 1.6, "spread": 1.0, "push": 0.7, "sweep": 0.9, "point": 0.6, "roll": 0.8,
        "shrug": 0.5})
    gestures_per_phrase: tuple[int, int] = (1, 3)
    pause_s: tuple[float, float] = (0.8, 3.5)
    #: probability that a pause is spent listening (else resting)
    listen_share: float = 0.45
    #: probability of the right (dominant) hand for one-handed gestures
    right_share: float = 0.6
    #: probability that a beat or presentation uses both hands
    both_share: float = 0.3
    #: RMS of the slow sway of trunk and head, and of the arms' tremor (rad)
    sway_rad: float = 0.012
    tremor_rad: float = 0.004


class _Composer:
    """Builds the key list of one file: the current full pose, moves with limit-respecting durations."""

    def __init__(self, limits: JointLimits, rest: np.ndarray, checker: SelfCollisionChecker | None) -> None:
        self.limits = limits
        self.names = limits.names
        self.rest = rest
        self.checker = checker
        self.pose = rest.copy()
        self.time = 0.0
        self.keys: list[tuple[float, np.ndarray]] = [(0.0, rest.copy())]
        self.spans: list[tuple[float, float, str]] = []
        self.strokes: list[float] = []
        self.keys_fixed = 0
        self.arm = {side: np.array([self.names.index(f"{side}_{j}") for j in ARM_JOINTS]) for side in ("left", "right")}
        self.trunk = {name: self.names.index(name) for name in TRUNK_JOINTS}

    def target(self, arms: Mapping[str, np.ndarray] | None = None, **trunk: float) -> np.ndarray:
        pose = self.pose.copy()
        for side, left_convention in (arms or {}).items():
            pose[self.arm[side]] = left_convention if side == "left" else left_convention * MIRROR
        for name, value in trunk.items():
            pose[self.trunk[name]] = value
        return pose

    def _free(self, pose: np.ndarray) -> np.ndarray:
        """``pose`` clamped into the limits and, if a forearm or hand enters the body, moved out of it."""
        pose = np.clip(pose, self.limits.lower + 0.01, self.limits.upper - 0.01)
        if self.checker is None:
            return pose
        cleared, steps = clear_of_body(pose, self.limits, self.checker)
        self.keys_fixed += steps > 0
        return cleared

    def move(self, target: np.ndarray, duration_s: float) -> float:
        """Append a key reached after at least ``duration_s`` (longer if a limit needs it); returns the time."""
        target = self._free(target)
        delta = np.abs(target - self.pose)
        needed = max(
            float(np.max(1.875 * delta / (LIMIT_SHARE * self.limits.velocity))),
            float(np.max(np.sqrt(MIN_JERK_PEAK_ACCELERATION * delta / (LIMIT_SHARE * self.limits.acceleration)))),
            1.0 / 30.0,
        )
        self.time += max(duration_s, needed)
        self.pose = target
        self.keys.append((self.time, target.copy()))
        return self.time

    def hold(self, duration_s: float) -> float:
        self.time += max(duration_s, 1.0 / 30.0)
        self.keys.append((self.time, self.pose.copy()))
        return self.time

    def span(self, start: float, kind: str) -> None:
        if self.time > start:
            self.spans.append((start, self.time, kind))


def clear_of_body(pose: np.ndarray, limits: JointLimits, checker: SelfCollisionChecker,
                  max_steps: int = 25) -> tuple[np.ndarray, int]:
    """``pose`` (hinges in ``limits.names`` order) with each arm whose forearm or hand is closer than the
    checker's clearance to the body or the other arm turned outward, lifted sideways, brought forward and
    its elbow opened, a little per step, until it clears; returns the pose and the number of steps (0: it was clear).
    After ``max_steps`` the last pose is returned, still colliding (the caller checks the frames again)."""
    names = limits.names
    arm = {side: np.array([names.index(f"{side}_{j}") for j in ARM_JOINTS]) for side in ("left", "right")}
    to_checker = np.array([names.index(n) for n in checker.joint_names])
    pose = np.array(pose, dtype=float)
    step_out = np.array([0.05, -0.08, -0.03, -0.04, 0.0, 0.0, 0.0])  # left convention: out, outward, forward, open
    for step in range(max_steps + 1):
        contact = checker.closest(pose[to_checker])
        if contact.distance_m >= checker.clearance_m or step == max_steps:
            return pose, step
        for side in ("left", "right"):
            if contact.limb_link.startswith(side) or contact.body_link.startswith(side):
                sign = 1.0 if side == "left" else MIRROR
                pose[arm[side]] = (pose[arm[side]] * sign + step_out) * sign
        pose = np.clip(pose, limits.lower + 0.01, limits.upper - 0.01)
    return pose, max_steps


def _hands(style: GestureStyle, rng: np.random.Generator, allow_both: bool = True) -> tuple[str, ...]:
    draw = rng.random()
    if allow_both and draw < style.both_share:
        return ("left", "right")
    return ("right",) if rng.random() < style.right_share else ("left",)


def _lean(rng: np.random.Generator, energy: float, hands: tuple[str, ...]) -> dict[str, float]:
    """Trunk and head for a gesture: lean with its energy, turn toward a one-handed gesture's side."""
    toward = 0.0 if len(hands) == 2 else (1.0 if hands[0] == "left" else -1.0)
    return {
        "abdomen_y": float(rng.uniform(0.02, 0.16) * energy),
        "abdomen_z": float(toward * rng.uniform(0.05, 0.25) + rng.normal(0, 0.04)),
        "abdomen_x": float(rng.normal(0, 0.05)),
        "neck_z": float(toward * rng.uniform(0.0, 0.35) + rng.normal(0, 0.12)),
        "neck_x": float(rng.normal(0, 0.08)),
        "neck_y": float(rng.uniform(-0.05, 0.12)),
    }


def _ready(rng: np.random.Generator, height: float, spread: float = 0.0) -> np.ndarray:
    """A ready pose: ``height`` 0 (lower chest) .. 1 (upper chest), ``spread`` > 0 moves the hand outward."""
    pose = READY + height * np.array([0.10, 0.05, -0.30, 0.25, 0, 0, 0])
    pose = pose + spread * np.array([0.25, -0.35, 0.05, -0.2, 0, 0, 0])
    return pose + np.array([rng.normal(0, 0.05), rng.normal(0, 0.08), rng.normal(0, 0.06), rng.normal(0, 0.08),
                            0, 0, 0])


def _gesture(c: _Composer, kind: str, style: GestureStyle, rng: np.random.Generator) -> None:
    """Append one gesture of ``kind``: preparation, stroke(s) with holds; the trunk and head move with it."""
    size = float(rng.choice([rng.uniform(0.35, 0.7), rng.uniform(0.8, 1.35)]))  # small or large
    start = c.time
    if kind == "beat":
        hands = _hands(style, rng)
        height = float(rng.uniform(0.0, 1.0))
        centre = {h: _ready(rng, height, rng.uniform(-0.1, 0.5)) for h in hands}
        raise_ = size * np.array([0.0, 0.0, 0.10, 0.45, 0.0, 0.0, -0.30])
        c.move(c.target({h: centre[h] + raise_ for h in hands}, **_lean(rng, size, hands)), rng.uniform(0.35, 0.6))
        for _ in range(int(rng.integers(1, 5))):
            stroke = rng.uniform(0.12, 0.25)
            apex = c.move(c.target({h: centre[h] - 0.35 * raise_ for h in hands}), stroke)
            c.strokes.append(apex)
            c.hold(rng.uniform(0.05, 0.25))
            c.move(c.target({h: centre[h] + raise_ * rng.uniform(0.6, 1.0) for h in hands}), rng.uniform(0.18, 0.35))
    elif kind in ("present", "shrug"):
        hands = ("left", "right") if kind == "shrug" else _hands(style, rng)
        base = {h: _ready(rng, rng.uniform(0.0, 0.6), 0.2) for h in hands}
        c.move(c.target({h: base[h] for h in hands}, **_lean(rng, 0.6, hands)), rng.uniform(0.35, 0.55))
        open_palm = size * np.array([0.25, -0.45, -0.30, -0.40, 0.0, 1.0, -0.25])
        if kind == "shrug":
            open_palm = size * np.array([0.35, -0.55, 0.0, -0.10, 0.0, 1.1, -0.40])
        trunk = {"neck_x": float(rng.choice([-1, 1]) * rng.uniform(0.1, 0.2))} if kind == "shrug" else {}
        apex = c.move(c.target({h: base[h] + open_palm for h in hands}, **trunk), rng.uniform(0.3, 0.5))
        c.strokes.append(apex)
        c.hold(rng.uniform(0.3, 0.8))
        if rng.random() < 0.5:  # a second presentation further out
            apex = c.move(c.target({h: base[h] + 1.25 * open_palm for h in hands}), rng.uniform(0.25, 0.4))
            c.strokes.append(apex)
            c.hold(rng.uniform(0.2, 0.5))
    elif kind in ("spread", "push"):
        hands = ("left", "right")
        together = {h: _ready(rng, rng.uniform(0.2, 0.8), -0.15) for h in hands}
        c.move(c.target(together, **_lean(rng, size, hands)), rng.uniform(0.4, 0.6))
        c.hold(rng.uniform(0.05, 0.2))
        if kind == "spread":
            out = size * np.array([0.30, -0.55, 0.05, -0.35, 0.0, 0.5, 0.0])
        else:  # both palms pushed forward and down
            out = size * np.array([0.05, 0.0, -0.45, -0.60, 0.0, 0.0, -0.6])
        apex = c.move(c.target({h: together[h] + out for h in hands}, abdomen_y=float(rng.uniform(0.05, 0.2))),
                      rng.uniform(0.25, 0.45))
        c.strokes.append(apex)
        c.hold(rng.uniform(0.2, 0.6))
    elif kind == "sweep":
        hands = _hands(style, rng, allow_both=False)
        inner = _ready(rng, rng.uniform(0.2, 0.9), -0.2)
        outer = inner + size * np.array([0.45, -0.7, 0.1, -0.3, 0.0, 0.6, 0.0])
        c.move(c.target({hands[0]: inner}, **_lean(rng, size, hands)), rng.uniform(0.35, 0.55))
        toward = 1.0 if hands[0] == "left" else -1.0
        apex = c.move(c.target({hands[0]: outer}, abdomen_z=toward * float(rng.uniform(0.1, 0.3)),
                               neck_z=toward * float(rng.uniform(0.15, 0.45))), rng.uniform(0.4, 0.7))
        c.strokes.append(apex)
        c.hold(rng.uniform(0.2, 0.5))
    elif kind == "point":
        hands = _hands(style, rng, allow_both=False)
        raised = np.array([-1.0, 0.05, -1.05, 0.55, 0.0, 0.0, -0.2]) + np.array(
            [rng.normal(0, 0.12), rng.normal(0, 0.15), -0.3 * size, rng.normal(0, 0.12), 0, 0, 0])
        c.move(c.target({hands[0]: raised}, **_lean(rng, size, hands)), rng.uniform(0.4, 0.6))
        for _ in range(int(rng.integers(1, 3))):
            apex = c.move(c.target({hands[0]: raised + size * np.array([0, 0, 0.15, 0.3, 0, 0, -0.3])}),
                          rng.uniform(0.15, 0.25))
            c.strokes.append(apex)
            c.hold(rng.uniform(0.1, 0.25))
            c.move(c.target({hands[0]: raised}), rng.uniform(0.2, 0.3))
    elif kind == "roll":
        hands = _hands(style, rng)
        centre = {h: _ready(rng, rng.uniform(0.2, 0.8), 0.1) for h in hands}
        c.move(c.target(centre, **_lean(rng, 0.5, hands)), rng.uniform(0.35, 0.5))
        radius = 0.25 * size
        quarter = rng.uniform(0.12, 0.2)
        for k in range(1, 4 * int(rng.integers(2, 4)) + 1):
            phase = k * math.pi / 2
            offset = radius * np.array([0.0, 0.0, -math.sin(phase), 1.0 - math.cos(phase), 0.0,
                                        0.3 * math.sin(phase), 0.0])
            c.move(c.target({h: centre[h] + offset for h in hands}), quarter)
            if k % 4 == 2:
                c.strokes.append(c.time)
    c.span(start, kind)


def _pause(c: _Composer, style: GestureStyle, rng: np.random.Generator) -> None:
    """Rest (arms down, trunk upright) or listen (hands loosely together in front, head tilted, small nods)."""
    start = c.time
    length = float(rng.uniform(*style.pause_s))
    listen = rng.random() < style.listen_share
    rest_arm = c.rest[c.arm["left"]]
    if listen:
        low = np.array([-1.38, 0.30, -0.45, 1.0, 0.0, 0.3, 0.0]) + np.array(
            [rng.normal(0, 0.03), rng.normal(0, 0.05), rng.normal(0, 0.05), rng.normal(0, 0.1), 0, 0, 0])
        arms = {"left": low, "right": low} if rng.random() < 0.6 else {"left": rest_arm, "right": rest_arm}
        trunk = {"abdomen_y": float(rng.uniform(0.0, 0.06)), "abdomen_z": float(rng.normal(0, 0.05)),
                 "abdomen_x": float(rng.normal(0, 0.03)),
                 "neck_x": float(rng.choice([-1, 1]) * rng.uniform(0.05, 0.18)),
                 "neck_y": float(rng.uniform(0.0, 0.1)), "neck_z": float(rng.normal(0, 0.2))}
    else:
        arm = rest_arm + np.array([rng.normal(0, 0.03), 0.0, rng.normal(0, 0.04), abs(rng.normal(0, 0.08)), 0, 0, 0])
        arms = {"left": arm, "right": arm}
        trunk = {"abdomen_y": float(rng.uniform(-0.02, 0.03)), "abdomen_z": float(rng.normal(0, 0.03)),
                 "abdomen_x": 0.0, "neck_x": 0.0, "neck_y": float(rng.uniform(-0.03, 0.06)),
                 "neck_z": float(rng.normal(0, 0.1))}
    settle = rng.uniform(0.5, 0.8)
    c.move(c.target(arms, **trunk), settle)
    remaining = max(0.2, length - (c.time - start))
    if listen and remaining > 1.2:
        for _ in range(int(rng.integers(1, 3))):  # slow listener nods
            base = c.pose[c.trunk["neck_y"]]
            c.move(c.target(neck_y=base + float(rng.uniform(0.08, 0.15))), rng.uniform(0.25, 0.4))
            c.move(c.target(neck_y=base), rng.uniform(0.3, 0.45))
    c.hold(max(0.2, length - (c.time - start)))
    c.span(start, "listen" if listen else "rest")


def generate_character_motion(
    duration_s: float, seed: int = 0, index: int = 0, urdf_path: str | Path | None = None,
    fps: float = 30.0, style: GestureStyle | None = None, check_collisions: bool = True,
) -> CharacterMotion:
    """``duration_s`` of conversational motion of the character: phrases of gestures and pauses of rest.

    Columns follow the URDF's revolute joints (:func:`gesture_motion.joint_limits.load_joint_limits` order).
    """
    from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose

    if not duration_s > 0:
        raise ValueError(f"duration_s must be positive, got {duration_s}")
    style = style or GestureStyle()
    urdf = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    accel = urdf.with_name("gesture_humanoid_limits.yaml") if urdf_path is not None else default_limits_path()
    limits = load_joint_limits(urdf, accel if accel.is_file() else None)
    rest_file = urdf.with_name("gesture_humanoid_rest_pose.yaml")
    rest_map = load_rest_pose(rest_file if rest_file.is_file() else None)
    rest = np.array([rest_map.get(name, 0.0) for name in limits.names])
    checker = None
    if check_collisions:
        from gesture_motion.self_collision import SelfCollisionChecker

        checker = SelfCollisionChecker(urdf)
    rng = np.random.default_rng([seed, index])
    c = _Composer(limits, rest, checker)
    kinds = list(style.gesture_weights)
    weights = np.array([style.gesture_weights[k] for k in kinds], dtype=float)
    weights /= weights.sum()
    c.hold(rng.uniform(0.3, 1.0))
    c.span(0.0, "rest")
    while c.time < duration_s - 1.0:
        for _ in range(int(rng.integers(style.gestures_per_phrase[0], style.gestures_per_phrase[1] + 1))):
            _gesture(c, str(rng.choice(kinds, p=weights)), style, rng)
        _pause(c, style, rng)
    n_frames = round(duration_s * fps)
    times = np.arange(n_frames) / fps
    angles = render_keyframes(c.keys, rest, times)
    # head nods on strokes (a Gaussian dip 30 ms before the apex), slow trunk sway and arm tremor on top
    neck_y = c.trunk["neck_y"]
    for apex in c.strokes:
        angles[:, neck_y] += rng.uniform(0.05, 0.15) * np.exp(-0.5 * ((times - apex + 0.03) / 0.1) ** 2)
    for name in TRUNK_JOINTS:
        angles[:, c.trunk[name]] += idle_track(n_frames, 1 / fps, style.sway_rad, rng, 1.0)
    for side in ("left", "right"):
        for column in c.arm[side]:
            angles[:, column] += idle_track(n_frames, 1 / fps, style.tremor_rad, rng, 0.15)
    angles = np.clip(angles, limits.lower, limits.upper)
    spans = tuple((s, min(e, duration_s), k) for s, e, k in c.spans if s < duration_s)
    return CharacterMotion(limits.names, 1.0 / fps, angles, spans, tuple(t for t in c.strokes if t < duration_s),
                           c.keys_fixed)


def span_kinds(spans: tuple[tuple[float, float, str], ...], starts_s: np.ndarray, durations_s: np.ndarray) -> list[str]:
    """The kind covering most of each interval ``[start, start + duration]`` ("rest" where no span does)."""
    kinds = []
    for start, length in zip(np.asarray(starts_s, dtype=float), np.asarray(durations_s, dtype=float), strict=True):
        end = start + max(length, 1e-9)
        best, best_overlap = "rest", 0.0
        for s, e, kind in spans:
            overlap = min(end, e) - max(start, s)
            if overlap > best_overlap:
                best, best_overlap = kind, overlap
        kinds.append(best)
    return kinds
