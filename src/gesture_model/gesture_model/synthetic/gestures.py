"""Beat gestures of the SYNTHETIC corpus as joint trajectories of the character (report sections 1.2, 2.2).

A beat (McNeill's "formless flicks meant to emphasize key phrases", report section 1.2) is a short
down-stroke of the hand timed so that the stroke ends on its syllable. Consecutive beats of one hand form a
gesture unit with the phases of section 2.2 (McNeill, Kita):

    rest -> preparation -> pre-stroke hold -> stroke -> post-stroke hold
         -> [recoil (preparation) to the next pre-stroke pose -> stroke -> post-stroke hold] x more beats
         -> retraction -> rest

:func:`schedule_hand` turns the beats of one hand into such units (dropping beats that come too soon after
the previous one, closing a unit and retracting when the next beat is far away);
:func:`gesture_motion.keyframes.render_keyframes` interpolates the key poses with minimum-jerk profiles
(10 s^3 - 15 s^4 + 6 s^5, whose peak speed is 1.875 x the mean). Stroke amplitudes are capped, and
preparations, recoils and retractions lengthened (or
the beat dropped), so that no hinge exceeds 85 % of its URDF velocity limit.

Joint vectors of one arm are in the *left-arm convention*, columns :data:`ARM_JOINTS`; the right arm
mirrors them with :data:`MIRROR` (the URDF mirrors hinges about x and z, not those about y or the elbow).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gesture_motion.keyframes import MIN_JERK_PEAK, min_jerk_duration

#: hands in front of the lower chest (space height 0) and of the upper chest (1), left convention, rad
READY_LOW = np.array([-1.30, 0.25, -0.35, 1.15, 0.0, 0.0, 0.0])
READY_HIGH = np.array([-1.15, 0.30, -0.55, 1.45, 0.0, 0.0, 0.0])
#: pre-stroke raise per unit amplitude (elbow flexes, upper arm lifts back, wrist extends: about 14 cm of
#: wrist travel at amplitude 1); the stroke goes from +1 to -STROKE_UNDERSHOOT times this vector
RAISE = np.array([0.0, 0.0, 0.10, 0.45, 0.0, 0.0, -0.30])
STROKE_UNDERSHOOT = 0.35
VELOCITY_SHARE = 0.85


@dataclass(frozen=True)
class Beat:
    """One beat: the stroke ends at ``apex_s`` (the stressed syllable's intensity peak)."""

    apex_s: float
    amplitude: float
    stroke_s: float
    hold_s: float
    #: "left", "right" or "both"
    hands: str
    #: discourse state index whose style produced it
    state: int
    #: space height of its state (0 low .. 1 high)
    space_height: float
    #: head nod amplitude, rad
    nod_rad: float
    #: "speech" (timed to this file's speech) or "independent" (from the independent process)
    source: str


@dataclass(frozen=True)
class UnitTiming:
    """Durations of the non-stroke phases (seconds)."""

    preparation_s: float = 0.5
    retraction_s: float = 0.65
    #: a hand stays in gesture space if the next stroke starts within this time after the hold
    max_gap_in_unit_s: float = 1.4
    #: minimum time from a hold's end to the next stroke's start (the recoil to the pre-stroke pose)
    min_recoil_s: float = 0.12
    min_hold_s: float = 0.06
    #: range of the pause between the end of a unit's preparation and its first stroke
    pre_stroke_hold_s: tuple[float, float] = (0.04, 0.15)


@dataclass(frozen=True)
class Phase:
    """A labelled span of one hand's motion (for the ground-truth record)."""

    hand: str
    phase: str
    start_s: float
    end_s: float


def cap_amplitude(amplitude: float, stroke_s: float, velocity_limits: np.ndarray) -> float:
    """Largest amplitude <= ``amplitude`` whose stroke keeps every hinge under 85 % of its velocity limit."""
    travel = (1.0 + STROKE_UNDERSHOOT) * np.abs(RAISE)
    moving = travel > 0
    cap = float(np.min(VELOCITY_SHARE * velocity_limits[moving] * stroke_s / (MIN_JERK_PEAK * travel[moving])))
    return min(amplitude, cap)


def ready_pose(space_height: float) -> np.ndarray:
    return READY_LOW + float(np.clip(space_height, 0.0, 1.0)) * (READY_HIGH - READY_LOW)


def min_duration(start: np.ndarray, end: np.ndarray, velocity_limits: np.ndarray) -> float:
    """Shortest minimum-jerk move from ``start`` to ``end`` that keeps every hinge under 85 % of its limit."""
    return min_jerk_duration(start, end, velocity_limits, VELOCITY_SHARE)


def schedule_hand(
    beats: Sequence[Beat], rest: np.ndarray, hand: str, rng: np.random.Generator, velocity_limits: np.ndarray,
    timing: UnitTiming | None = None,
) -> tuple[list[tuple[float, np.ndarray]], list[Phase], list[Beat]]:
    """Key poses (time, left-convention pose), labelled phases and the beats kept, for one hand.

    ``beats`` must be sorted by apex; ``velocity_limits`` are the arm's (left-convention order). A beat is
    dropped when the hand cannot reach its pre-stroke pose in time without exceeding 85 % of a velocity
    limit: after the previous stroke's shortest hold, or (first beat of a unit) after the previous retraction
    and a preparation. Preparation and retraction take at least ``preparation_s`` / ``retraction_s``.
    """
    timing = timing or UnitTiming()
    keys: list[tuple[float, np.ndarray]] = []
    phases: list[Phase] = []
    kept: list[Beat] = []
    unit: list[Beat] = []
    offset = np.zeros(7)
    free_at = -np.inf  # when the hand is back at rest

    def retraction_s(pose: np.ndarray) -> float:
        return max(timing.retraction_s, min_duration(pose, rest, velocity_limits))

    def close_unit() -> None:
        nonlocal free_at
        last = unit[-1]
        hold_end = last.apex_s + last.hold_s
        hold_pose = keys[-1][1] + 0.05 * (rest - keys[-1][1])
        phases.append(Phase(hand, "post_stroke_hold", last.apex_s, hold_end))
        keys.append((hold_end, hold_pose))
        back = retraction_s(hold_pose)
        keys.append((hold_end + back, rest.copy()))
        phases.append(Phase(hand, "retraction", hold_end, hold_end + back))
        free_at = hold_end + back
        unit.clear()

    for beat in beats:
        stroke_start = beat.apex_s - beat.stroke_s
        if unit:
            last = unit[-1]
            hold_end = last.apex_s + last.hold_s
            far = stroke_start - hold_end > timing.max_gap_in_unit_s
            if far and stroke_start - timing.preparation_s > hold_end + retraction_s(keys[-1][1]):
                close_unit()
        if not unit:
            unit_offset = np.zeros(7)
            unit_offset[[1, 2]] = rng.normal(0.0, [0.10, 0.08])  # each unit in a slightly different place
            pre_stroke = ready_pose(beat.space_height) + unit_offset + beat.amplitude * RAISE
            pre_hold = float(rng.uniform(*timing.pre_stroke_hold_s))
            prep_end = stroke_start - pre_hold
            prep_start = prep_end - max(timing.preparation_s, min_duration(rest, pre_stroke, velocity_limits))
            if prep_start <= free_at:
                continue  # still retracting
            offset = unit_offset
            keys.append((prep_start, rest.copy()))
            keys.append((prep_end, pre_stroke))
            phases.append(Phase(hand, "preparation", prep_start, prep_end))
            phases.append(Phase(hand, "pre_stroke_hold", prep_end, stroke_start))
        else:
            last = unit[-1]
            pre_stroke = ready_pose(beat.space_height) + offset + beat.amplitude * RAISE
            recoil = max(timing.min_recoil_s, min_duration(keys[-1][1], pre_stroke, velocity_limits))
            if stroke_start - recoil < last.apex_s + timing.min_hold_s:
                continue  # too soon after the previous stroke
            # shorten the previous hold so that the recoil to this beat's pre-stroke pose fits
            hold_end = last.apex_s + min(last.hold_s, stroke_start - recoil - last.apex_s)
            phases.append(Phase(hand, "post_stroke_hold", last.apex_s, hold_end))
            keys.append((hold_end, keys[-1][1].copy()))
            phases.append(Phase(hand, "preparation", hold_end, stroke_start))
        centre = ready_pose(beat.space_height) + offset
        keys.append((stroke_start, centre + beat.amplitude * RAISE))
        keys.append((beat.apex_s, centre - STROKE_UNDERSHOOT * beat.amplitude * RAISE))
        phases.append(Phase(hand, "stroke", stroke_start, beat.apex_s))
        unit.append(beat)
        kept.append(beat)
    if unit:
        close_unit()
    return keys, phases, kept


#: trunk engagement per unit of beat amplitude (rad): the torso leans into the stroke and turns, with the
#: head, toward the gesturing hand (a two-handed beat only leans). Speakers' torsos and heads take part in
#: their beats; without this the corpus's torso and head carried 4 % of its joint motion.
LEAN_RAD = 0.22
TWIST_RAD = 0.30
HEAD_TURN_RAD = 0.25
LEAN_WIDTH_S = 0.18
TWIST_WIDTH_S = 0.25


def _bumps(beats: Sequence[Beat], times: np.ndarray, gains: Sequence[float], width_s: float,
           lead_s: float) -> np.ndarray:
    """(F,) sum of Gaussian bumps ``gain * exp(-(t - apex + lead)^2 / 2 width^2)``, one per beat."""
    track = np.zeros(times.size)
    for beat, gain in zip(beats, gains, strict=True):
        track += gain * np.exp(-0.5 * ((times - beat.apex_s + lead_s) / width_s) ** 2)
    return track


def trunk_tracks(beats: Sequence[Beat], times: np.ndarray) -> dict[str, np.ndarray]:
    """(F,) tracks of ``abdomen_y`` (lean forward, rad), ``abdomen_z`` and ``neck_z`` (turn to the left > 0)
    that go with the kept beats: each peaks 50 ms before its apex, scaled by the beat's amplitude."""
    scale = [b.amplitude for b in beats]
    toward = [{"left": 1.0, "right": -1.0}.get(b.hands, 0.0) for b in beats]
    turn = [g * d for g, d in zip(scale, toward, strict=True)]
    return {"abdomen_y": _bumps(beats, times, [LEAN_RAD * g for g in scale], LEAN_WIDTH_S, 0.05),
            "abdomen_z": _bumps(beats, times, [TWIST_RAD * g for g in turn], TWIST_WIDTH_S, 0.05),
            "neck_z": _bumps(beats, times, [HEAD_TURN_RAD * g for g in turn], TWIST_WIDTH_S, 0.05)}


def nod_track(beats: Sequence[Beat], times: np.ndarray, width_s: float = 0.1) -> np.ndarray:
    """(F,) neck pitch (rad, positive = down): a Gaussian dip centred 30 ms before each kept beat's apex."""
    return _bumps(beats, times, [b.nod_rad * b.amplitude for b in beats], width_s, 0.03)
