"""Scheduling segments in time (Levine 2009, section 7.2) and the streamed animation (section 7.4).

:class:`SegmentPlanner` keeps the timeline: the segment playing now, when it started, and the next one,
chosen "whenever the current one nears its end" (``selection_lead_s`` before it) with the latest
horizon by :class:`motion_planner.selection.SegmentSelector`; the new segment starts where the previous
one ends, so the parameter cost uses ``t'`` = that end time on the horizon's clock.

Idle behaviour, when there is no horizon or the latest one has ended more than ``horizon_timeout_s``
ago: ``idle_mode="low_energy"`` keeps selecting segments against a constant *rest horizon* (the
library's ``idle_quantile`` of every log parameter, i.e. small, slow motions, with the median length),
``idle_mode="rest"`` stops selecting and the stream moves toward the rest pose, each robot joint at
(at most) ``idle_speed_rad_s``. :meth:`AnimationStream.rest` does the same on demand (a supervisor's REST
mode) until :meth:`AnimationStream.resume`, whatever the horizon.

Speech and silence (what section 7.5's characters do: rest while not speaking, beat on stressed syllables):

* *silence is rest*: a horizon that says the speaker is silent (the model's ``in_silence``, published as
  the silence begins) cuts the segment playing at once and no segment is selected while the silence
  lasts: for ``silence_hold_s`` the joints brake from the gesture at their acceleration limits and hold
  where they stop (a post-stroke hold), then the stream settles toward the rest pose on a minimum-jerk path, the
  joints together in ``silence_settle_s``, each at no more than ``silence_rest_speed_rad_s``. The next
  speech horizon starts a segment at once, blended from wherever the joints are.
* *emphasis is a beat*: a horizon whose predicted ``log_velocity`` at the time it arrives exceeds the
  previous horizon's prediction for that time by ``emphasis_threshold`` library standard deviations (a
  syllable louder or higher than the model expected) cuts the playing segment ``selection_lead_s`` later
  (unless it ends sooner) and asks the selector for a stroke where it ends: the
  next segment is chosen with the stroke-timing term of :class:`motion_planner.selection.SegmentSelector`,
  so its stroke lands soon after the syllable, not at the end of the gesture then playing.
* *an emphasis onset is a beat at once*: the prosody node sees a loud syllable rise on its intensity frames
  before the syllable ends (:mod:`prosody_audio.emphasis`, at about the syllable's intensity peak);
  :meth:`AnimationStream.emphasis_onset` cuts the playing segment at the onset (the node's safe stream
  re-plans the look-ahead it already sent, from what the arm was sent there) and enters the next segment
  (chosen with the latest horizon, faster strokes preferred) ``stroke_rise_s`` before its stroke, so the
  stroke comes that long after the onset rather than after the look-ahead, a selection lead and the
  segment's approach. Segments starting within ``stroke_hold_s`` after it are chosen with strokes no faster
  than it (the beat stands out from what follows). An onset in a silence ends it (a loud syllable is the
  voice, which the model's horizon reports a latency later).
* *a stroke is what the arms do*: each segment's stroke is the speed peak of the robot's arm joints as this
  stream maps the segment (:func:`motion_planner.selection.joint_stroke_summary`), the motion a viewer sees.
* *no immediate repeats*: every selection passes the segments played lately to the selector's recency
  term (``recent_window``, ``recent_weight``).

:class:`AnimationStream` (the ROS-free object the planner node calls) runs, for every output point
``point_period`` apart: desired world rotations of the scheduled segment (heading-normalised, see
:mod:`motion_planner.segment_library`) -> velocity-based blending (:mod:`motion_planner.blending`) ->
local rotations -> robot joint angles (:mod:`motion_planner.joint_map`) -> limits filter
(:mod:`gesture_motion.limits`). Points are committed once planned: :meth:`AnimationStream.next_points`
returns the planned points at or after ``now`` and plans further ones as needed, so overlapping
look-ahead windows always agree. A new horizon affects the first segment selected after it arrives.
A run of points is planned as a block (:meth:`AnimationStream._plan_block`): what depends on the desired
animation only is computed once for the block, the 7.4 blend recursion and the limits filter per point;
the floats are those of planning point by point (a sim-time replay asks for ~20 points per call at 20x).

Two additions to the report's blend, both measured on GENEA joins (see ``PlannerConfig``):

* world-space blending moves each joint's world orientation at the desired animation's speed; along a
  chain those speeds add up in the parent-relative rotations a robot executes (2.5-3x the fastest source
  joint at some joins). ``local_speed_cap`` caps each joint's parent-relative step at the desired
  animation's fastest parent-relative step of the frame, and ``joint_speed_cap`` (a governor passed to
  the limits filter as a per-step velocity bound) keeps every hinge below the fastest hinge speed of the
  desired animation over the last ``governor_window_s``; with both, streamed joint speeds at joins stay
  within 1.0x the source speeds (tests assert <= 1.5x);
* ``blend_space="heading"`` (default) blends world orientations with each frame's pelvis *yaw* removed
  (speakers turn; the character's pelvis is fixed and cannot) and hands the robot the pelvis-free view:
  joints attached to the pelvis (the abdomen) carry their world tilt, so a speaker's pelvis tilt plus
  spine bend gives the character the same torso orientation instead of an exaggerated lean.
  ``"pelvis"`` removes the whole pelvis rotation; ``"world"`` keeps it (floating-base characters).
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from gesture_motion.body_parts import joint_groups
from gesture_motion.limits import JointLimitArrays, LimitsFilter
from motion_planner.blending import (
    blend_recursion,
    desired_step_angle,
    local_to_world,
    quat_conjugate,
    quat_multiply,
    quat_multiply_conjugate,
    robot_view_local,
    rotation_angle,
)
from motion_planner.compiled import kernels as _kernels
from motion_planner.joint_map import JointMap
from motion_planner.segment_library import PARAMETER_NAMES, SegmentLibrary
from motion_planner.selection import Horizon, SegmentSelector, Selection, joint_stroke_summary


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :class:`SegmentPlanner` and :class:`AnimationStream` (seconds, radians)."""

    #: time between streamed points (>= 50 points/s means <= 0.02)
    point_period: float = 0.01
    #: select the next segment when the current one has less than this left
    selection_lead_s: float = 0.1
    #: a horizon counts as absent once it ended this long ago
    horizon_timeout_s: float = 1.0
    #: "low_energy" (calm segments) or "rest" (return to the rest pose) when there is no horizon
    idle_mode: str = "low_energy"
    #: quantile of the library's parameters used as the idle horizon
    idle_quantile: float = 0.1
    #: speed toward the rest pose, per robot joint (rad/s, or m/s for a prismatic joint): in idle_mode
    #: "rest" and in :meth:`AnimationStream.rest` without an explicit speed, every streamed joint moves
    #: toward its rest angle at no more than this (less while accelerating/braking at its limits)
    idle_speed_rad_s: float = 0.5
    #: while the horizon says the speaker is silent the joints settle toward the rest pose together, in
    #: this long, each at no more than ``silence_rest_speed_rad_s``
    silence_settle_s: float = 0.6
    silence_rest_speed_rad_s: float = 3.0
    #: ... after braking from the gesture and holding where it stopped this long: a short pause is a held
    #: pose (pauses between phrases last 0.3-1.1 s on jfk.wav and the project's utterance)
    silence_hold_s: float = 0.8
    #: rise of the predicted log velocity at arrival over the previous horizon's, in library standard
    #: deviations, that makes a stroke (None: strokes only at segment ends, as in the report)
    emphasis_threshold: float | None = 0.5
    #: recency term of the selector: segments excluded / penalised after playing, and the penalty's weight
    recent_window: int = 8
    recent_weight: float = 1.0
    #: weight of the selector's stroke-timing term on an emphasis
    stroke_weight: float = 1.0
    #: an emphasis onset (:meth:`AnimationStream.emphasis_onset`, a loud syllable beginning) cuts the playing
    #: segment at once and enters the next one this long before its arm joints' speed peak (its stroke), so the
    #: stroke comes this long after the onset instead of after the segment's whole approach
    stroke_rise_s: float = 0.05
    #: segments starting this soon after an onset's stroke are chosen calmer than it (the beat stands out)
    stroke_hold_s: float = 0.8
    smoothness_weight: float = 1.0
    parameter_weight: float = 1.0
    stochastic: bool = False
    k_best: int = 8
    temperature: float = 1.0
    seed: int | None = None
    #: orientations blended (section 7.4): "heading" = world rotations without the pelvis yaw of each
    #: frame, the robot sees them from a fixed pelvis; "pelvis" = expressed in the pelvis frame;
    #: "world" = the report's world space including the pelvis (see the module docstring)
    blend_space: str = "heading"
    #: world-space blending turns each joint's *world* orientation at the animation's speed; along a chain
    #: these add up, so a joint's parent-relative speed can reach the sum of its ancestors' (measured on
    #: GENEA joins: 2.5-3x the fastest source joint). Each joint's parent-relative step is therefore
    #: capped at ``local_speed_cap`` x the desired animation's fastest parent-relative step of the same
    #: frame. None = the report's blend unchanged.
    local_speed_cap: float | None = 1.0
    #: speed governor in joint space: every joint's streamed speed is kept below ``joint_speed_cap`` x
    #: the fastest hinge speed of the desired animation over the last ``governor_window_s`` (floored at
    #: ``governor_floor_rad_s``), so joins and catch-ups never move faster than the source motion does
    #: (the joins' check: <= 1.5x the source's speed). None disables it.
    joint_speed_cap: float | None = 1.0
    governor_window_s: float = 0.15
    governor_floor_rad_s: float = 0.1
    #: safety margins on the robot's velocity/acceleration limits, in (0, 1]
    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0

    def __post_init__(self) -> None:
        if not (0 < self.point_period <= 0.1):
            raise ValueError(f"point_period must be in (0, 0.1] s, got {self.point_period}")
        if self.idle_mode not in ("low_energy", "rest"):
            raise ValueError(f"idle_mode must be 'low_energy' or 'rest', got {self.idle_mode!r}")
        if self.blend_space not in ("heading", "pelvis", "world"):
            raise ValueError(f"blend_space must be 'heading', 'pelvis' or 'world', got {self.blend_space!r}")
        if not 0 < self.idle_quantile < 1:
            raise ValueError(f"idle_quantile must be in (0, 1), got {self.idle_quantile}")
        if self.selection_lead_s < 0 or self.horizon_timeout_s < 0 or self.idle_speed_rad_s <= 0:
            raise ValueError("selection_lead_s and horizon_timeout_s must be >= 0, idle_speed_rad_s > 0")
        if not self.silence_hold_s >= 0:
            raise ValueError(f"silence_hold_s must be >= 0, got {self.silence_hold_s}")
        if not (self.silence_rest_speed_rad_s > 0 and self.silence_settle_s > 0):
            raise ValueError(f"silence_rest_speed_rad_s and silence_settle_s must be > 0, got "
                             f"{self.silence_rest_speed_rad_s}, {self.silence_settle_s}")
        if not (self.stroke_rise_s >= 0 and self.stroke_hold_s >= 0):
            raise ValueError(f"stroke_rise_s and stroke_hold_s must be >= 0 s, got {self.stroke_rise_s}, "
                             f"{self.stroke_hold_s}")
        if self.emphasis_threshold is not None and not self.emphasis_threshold > 0:
            raise ValueError(f"emphasis_threshold must be > 0 or None, got {self.emphasis_threshold}")
        for name in ("local_speed_cap", "joint_speed_cap"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"{name} must be positive or None, got {value}")
        if not (self.governor_window_s > 0 and self.governor_floor_rad_s > 0):
            raise ValueError("governor_window_s and governor_floor_rad_s must be positive")


@dataclass
class ScheduledSegment:
    index: int
    start_time: float
    selection: Selection | None = None
    #: chosen without a horizon (idle behaviour): cut short when speech arrives
    idle: bool = False
    #: when set, the segment ends here instead of at its natural end
    cut_time: float | None = None
    #: the library's duration of segment ``index`` (None: looked up in the library at each call); the
    #: planner sets it, as end_time runs at every streamed point
    duration_s: float | None = None
    #: when the segment's stroke (arm joints' speed peak) comes, for a segment entered on an emphasis onset
    stroke_time: float | None = None

    def end_time(self, library: SegmentLibrary) -> float:
        duration = float(library.duration_s[self.index]) if self.duration_s is None else self.duration_s
        natural = self.start_time + duration
        return natural if self.cut_time is None else min(natural, self.cut_time)


class SegmentPlanner:
    """Which segment plays when (see module docstring)."""

    def __init__(self, library: SegmentLibrary, config: PlannerConfig | None = None,
                 selector: SegmentSelector | None = None) -> None:
        self.library = library
        self.config = config or PlannerConfig()
        c = self.config
        self.selector = selector or SegmentSelector(
            library, smoothness_weight=c.smoothness_weight, parameter_weight=c.parameter_weight,
            stochastic=c.stochastic, k_best=c.k_best, temperature=c.temperature, seed=c.seed,
            recent_window=c.recent_window, recent_weight=c.recent_weight, stroke_weight=c.stroke_weight)
        rest = np.quantile(library.parameters, c.idle_quantile, axis=0)
        rest[0] = float(np.median(library.parameters[:, 0]))  # T: typical length, not the shortest
        self.idle_parameters = rest
        self._durations = library.duration_s  # (N,) computed once, not at every end_time
        self.horizon: Horizon | None = None
        #: the latest horizon says the speaker is silent: no segment is selected (the stream rests)
        self.silent = False
        #: the latest horizon that did not say silence
        self._speech_horizon: Horizon | None = None
        #: the next selection is asked for a stroke at this time (an emphasis), then it is cleared
        self.stroke_at: float | None = None
        #: strokes asked for so far (emphases that cut a segment)
        self.strokes = 0
        #: the next selection is entered part-way, ``stroke_rise_s`` before its stroke (an emphasis onset)
        self._enter_at_stroke = False
        #: (time, segment) of the latest onset's stroke
        self._last_stroke: tuple[float, int] | None = None
        self._velocity_column = PARAMETER_NAMES.index("log_velocity")
        self._velocity_scale = float(self.selector.parameter_scale[self._velocity_column])
        self.current: ScheduledSegment | None = None
        self.next: ScheduledSegment | None = None
        #: segments played so far, oldest first (the last ``HISTORY_LENGTH`` of them: a node runs for hours)
        self.history: list[ScheduledSegment] = []
        #: the last ``recent_window`` segment indices played since the start or :meth:`forget_recent`
        self.recent: deque[int] = deque(maxlen=max(self.config.recent_window, 1))

    def forget_recent(self) -> None:
        """Start the selection's memory afresh (the recency term and a pending stroke), as a new planner would."""
        self.recent.clear()
        self.stroke_at = None
        self._enter_at_stroke = False

    HISTORY_LENGTH = 1000

    def _remember(self, segment: ScheduledSegment) -> None:
        self.recent.append(segment.index)
        self.history.append(segment)
        if len(self.history) > 2 * self.HISTORY_LENGTH:
            del self.history[: -self.HISTORY_LENGTH]

    def update_horizon(self, horizon: Horizon, now: float | None = None, in_silence: bool = False) -> None:
        """Use ``horizon`` from the next selection on. The segment playing at ``now`` is cut
        ``selection_lead_s`` after ``now`` when it is an idle one (the speech-driven gesture starts without
        waiting for the idle motion to finish), when the horizon says the speaker is silent
        (``in_silence``: the stream rests until speech returns), or when the horizon raises the predicted
        velocity at ``now`` by an emphasis (the next segment is asked for a stroke). Otherwise gesturing
        segments play to their end, as in the report (module docstring)."""
        previous, self.horizon, self.silent = self.horizon, horizon, bool(in_silence)
        if not self.silent:
            self._speech_horizon = horizon
        if now is None or self.active_horizon(now) is None:
            return
        if self.current is None:  # resting: speech resumes with a stroke when it comes in with emphasis
            if not self.silent and self._emphasis(previous, horizon, now):
                self.stroke_at = now
                self.strokes += 1
            return
        if self.silent:  # nothing to select: the rest begins with the next point, or after an onset's stroke
            stroke = self.current.stroke_time
            self._cut(now, lead=0.0 if stroke is None else max(stroke - now, 0.0))
        elif self.current.idle:
            self._cut(now)
        elif self._emphasis(previous, horizon, now):
            self._cut(now)  # unless it ends before the cut anyway
            self.next = None  # chosen again, for the stroke
            self.stroke_at = self.current.end_time(self.library)
            self.strokes += 1

    def emphasis_onset(self, now: float, replan: bool = False) -> bool:
        """A loud syllable begins at ``now`` (the prosody node's emphasis onset, seen before the syllable's
        intensity peak): the playing segment ends at ``now`` and the next one, chosen with the latest horizon,
        is entered ``stroke_rise_s`` before its stroke. ``replan``: ``now`` lies before the end of what was
        planned (the caller re-plans its look-ahead from there), so the segment playing is the one playing at
        ``now`` and segments the look-ahead started after it are forgotten, as never played. A loud syllable is
        the voice: an onset while the latest horizon says silence (the model's voice activity comes a horizon's
        latency after the voice returns, and short unvoiced gaps inside speech read as silence) ends the silence
        until the next horizon, the stroke chosen with the last speech horizon. Ignored (False) without a
        horizon, or while the stroke of the previous onset is still to come."""
        if self._enter_at_stroke or self.active_horizon(now) is None:
            return False
        current = self._playing_at(now) if replan else self.current
        if current is not None and current.stroke_time is not None and now < current.stroke_time:
            return False
        if self.silent:  # the stroke is chosen with the last speech horizon (the silent one predicts rest)
            self.silent = False
            speech = self._speech_horizon
            if speech is not None and now <= speech.end_time + self.config.horizon_timeout_s:
                self.horizon = speech
        if replan:
            self._forget_after(now)
            self.current = current
        if current is not None and current.end_time(self.library) > now:
            current.cut_time = max(now, current.start_time)
        self.next = None
        self.stroke_at = None
        self._enter_at_stroke = True
        self.strokes += 1
        return True

    def _playing_at(self, time_s: float) -> ScheduledSegment | None:
        """The segment of the timeline playing at ``time_s`` (None: none, the stream rests there)."""
        for segment in reversed(self.history):
            if segment.start_time <= time_s + 1e-9:
                return segment if segment.end_time(self.library) > time_s + 1e-9 else None
        return None

    def _forget_after(self, time_s: float) -> None:
        """Drop the segments that start after ``time_s`` from the history and the recency memory."""
        while self.history and self.history[-1].start_time > time_s + 1e-9:
            dropped = self.history.pop()
            if self.recent and self.recent[-1] == dropped.index:
                self.recent.pop()

    def _emphasis(self, previous: Horizon | None, horizon: Horizon, now: float) -> bool:
        """The new horizon predicts a faster motion at ``now`` than the previous one did (module docstring)."""
        threshold = self.config.emphasis_threshold
        if threshold is None or previous is None or not previous.first_step_time <= now < previous.end_time:
            return False
        column = self._velocity_column
        rise = horizon.value_at(now)[column] - previous.value_at(now)[column]
        return bool(rise > threshold * self._velocity_scale)

    def _cut(self, now: float, lead: float | None = None) -> None:
        """End the playing segment ``lead`` (default ``selection_lead_s``) after ``now`` and not before it has
        played that long, unless it ends by then, and forget the next one (it is chosen again)."""
        assert self.current is not None
        lead = self.config.selection_lead_s if lead is None else lead
        cut = max(now + lead, self.current.start_time + lead)
        if cut < self.current.end_time(self.library):
            self.current.cut_time = cut
            self.next = None

    def active_horizon(self, time_s: float) -> Horizon | None:
        """The latest horizon, or None when absent / ended more than ``horizon_timeout_s`` before ``time_s``."""
        h = self.horizon
        if h is None or time_s > h.end_time + self.config.horizon_timeout_s:
            return None
        return h

    def _idle_horizon(self, time_s: float) -> Horizon:
        steps = 8
        return Horizon(np.tile(self.idle_parameters, (steps, 1)), np.zeros((steps, 5)), time_s, 1.0 / 3.0)

    def _choose(self, after: int | None, start_time: float) -> ScheduledSegment | None:
        horizon = self.active_horizon(start_time)
        idle = horizon is None
        if horizon is None:
            if self.config.idle_mode == "rest":
                return None
            horizon = self._idle_horizon(start_time)
        elif self.silent:
            return None  # the speaker is silent: rest (AnimationStream settles toward the rest pose)
        recent = list(self.recent) if self.config.recent_window else []
        stroke_at, self.stroke_at = self.stroke_at, None
        enter, self._enter_at_stroke = self._enter_at_stroke and not idle, False
        if enter:  # every candidate entered before its stroke: the stroke comes at start + rise at the latest
            rise = self.config.stroke_rise_s
            selection = self.selector.select(after, horizon, start_time, recent, start_time + rise,
                                             stroke_entry_s=rise)
            offset = float(self.selector.stroke_offsets_s[selection.index])
            entry = max(0.0, offset - rise)
            self._last_stroke = (start_time - entry + offset, selection.index)
            return ScheduledSegment(selection.index, start_time - entry, selection,
                                    duration_s=float(self._durations[selection.index]),
                                    stroke_time=start_time - entry + offset)
        calmer_than = None
        if self._last_stroke is not None and start_time < self._last_stroke[0] + self.config.stroke_hold_s:
            calmer_than = self._last_stroke[1]
        selection = self.selector.select(after, horizon, start_time, recent, stroke_at, calmer_than=calmer_than)
        return ScheduledSegment(selection.index, start_time, selection, idle=idle,
                                duration_s=float(self._durations[selection.index]))

    def segment_at(self, time_s: float) -> tuple[ScheduledSegment | None, bool]:
        """(segment playing at ``time_s`` or None when resting, whether it started since the last call)."""
        lib = self.library
        started = False
        if self.current is None:
            self.current = self._choose(None, time_s)
            if self.current is not None:
                self._remember(self.current)
            return self.current, self.current is not None
        end = self.current.end_time(lib)
        if self.next is None and time_s >= end - self.config.selection_lead_s:
            self.next = self._choose(self.current.index, end)
        while time_s >= end:
            if self.next is None:
                self.current = None  # rest mode with no horizon: the timeline stops here
                return None, False
            self.current, self.next = self.next, None
            self._remember(self.current)
            started = True
            end = self.current.end_time(lib)
            if time_s >= end - self.config.selection_lead_s:
                self.next = self._choose(self.current.index, end)
        return self.current, started

    def unchanged_before(self) -> float:
        """Until this time :meth:`segment_at` gives the current segment again, not started, and chooses
        nothing (-inf when no segment plays): a run of points before it needs no call per point."""
        if self.current is None:
            return -math.inf
        end = self.current.end_time(self.library)
        return end if self.next is not None else end - self.config.selection_lead_s


class AnimationStream:
    """Streams limit-respecting joint points that follow the planned segments (see module docstring).

    ``library`` gives the motion, ``joint_map`` the robot joints, ``limits`` (default: the map's) the
    limits enforced on every point. Times are seconds on the caller's clock (ROS time in the node).
    ``selector`` reuses a prebuilt :class:`SegmentSelector` of the same library (building one computes
    the segment summaries and distance calibration: 0.2-0.3 s for the default library).

    Control: :meth:`stop` (ramp to zero velocity, hold), :meth:`rest` (to the rest pose at a per-joint
    speed), :meth:`resume` (play the animation again), :meth:`restart` (forget the plan, continue from a
    given state: recovery after the caller stalled).
    """

    def __init__(self, library: SegmentLibrary, joint_map: JointMap, limits: JointLimitArrays | None = None,
                 config: PlannerConfig | None = None, start_time: float = 0.0,
                 initial_positions: np.ndarray | None = None, selector: SegmentSelector | None = None) -> None:
        self.config = config or PlannerConfig()
        self.library = library
        self.joint_map = joint_map
        joint_map.check_library_joints(library.joint_names)
        base = limits if limits is not None else joint_map.limits
        self.limits = base.subset(joint_map.joint_names).scaled(self.config.velocity_scale,
                                                                  self.config.acceleration_scale)
        self.planner = SegmentPlanner(library, self.config, selector)
        q0 = joint_map.rest_pose if initial_positions is None else np.asarray(initial_positions, dtype=float)
        self.filter = LimitsFilter(self.limits, q0)
        # rotations of joints the robot does not have (pelvis, legs) follow the library's mean pose
        self._neutral_local = _mean_rotations(library.local_rotations)
        self._root = int(np.flatnonzero(library.joint_parents < 0)[0])
        if self.config.blend_space in ("heading", "pelvis"):
            self._neutral_local[self._root] = [0.0, 0.0, 0.0, 1.0]
        self._up = np.eye(3)["xyz".index(library.up_axis)]
        self._forward = np.eye(3)["xyz".index(library.forward_axis)]
        self._world = self._world_from_joints(self.filter.positions)
        self._local = self._robot_local(self._world)
        self._desired_previous: tuple[np.ndarray, np.ndarray] | None = None
        self._time = float(start_time)  # time of the last planned point
        self._points: deque[tuple[float, np.ndarray, np.ndarray]] = deque()
        # the last point dropped from the queue (or the start state): where a rewind restarts
        self._anchor: tuple[float, np.ndarray, np.ndarray] = (self._time, self.filter.positions.copy(),
                                                              self.filter.velocities.copy())
        self.stopped = False
        self._stopping = False
        #: per-joint speed toward the rest pose while :meth:`rest` is in force (None: animation plays)
        self._rest_speed: float | None = None
        self._rest_positions = np.clip(joint_map.rest_pose, self.limits.lower, self.limits.upper)
        self._world_stale = False  # _world/_local lag the joints (after resting in joint space)
        #: the rest in silence: (time it began, pose its path starts from, share of the profile done there)
        self._settle_from: tuple[float, np.ndarray, float] | None = None
        window = max(1, round(self.config.governor_window_s / self.config.point_period))
        self._desired_speeds: deque[float] = deque(maxlen=window)
        #: plan runs of points as blocks (:meth:`_plan_block`); False: point by point (the reference path)
        self.vectorised = True
        self._time_strokes_on_the_arms()

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.joint_map.joint_names

    def _world_from_joints(self, positions: np.ndarray) -> np.ndarray:
        local = self.joint_map.to_rotations(positions, self.library.joint_names, self._neutral_local)
        return local_to_world(local, self.library.joint_parents)  # root: neutral (identity unless "world")

    # ---- inputs ------------------------------------------------------------------------------------
    def update_horizon(self, horizon_means: np.ndarray, horizon_stddevs: np.ndarray, first_step_time: float,
                       step_period: float, in_silence: bool = False) -> None:
        """Latest prediction (H, 5) means and stddevs in order (T, V, D, A, C); raises HorizonError if bad.
        ``in_silence``: the model says the speaker is silent (the stream settles toward the rest pose)."""
        self.planner.update_horizon(Horizon(horizon_means, horizon_stddevs, first_step_time, step_period),
                                    now=self._time, in_silence=in_silence)

    def emphasis_onset(self, now: float | None = None, positions: np.ndarray | None = None,
                       velocities: np.ndarray | None = None) -> bool:
        """A loud syllable begins (:meth:`SegmentPlanner.emphasis_onset`); False when ignored (and while stopped
        or resting). Without ``now`` its stroke is planned from the next point on (points already planned stay).
        With ``now`` the points planned after it are planned again, the stroke's segment entered at ``now``:
        from ``positions``/``velocities`` there (what a receiver was sent; default the planned point at or
        before ``now``), within the limits, blending from that pose, the selection's memory kept."""
        if now is None:
            return self.planner.emphasis_onset(self._time)
        if self._stopping or self._rest_speed is not None:
            return False
        if positions is None:  # the planned point at or before ``now`` is the start state
            now, positions, velocities = next((p for p in reversed(self._points) if p[0] <= now + 1e-9),
                                              self._anchor)
        if not self.planner.emphasis_onset(now, replan=True):
            return False
        self.filter.reset(np.asarray(positions, dtype=float), velocities)
        self._points.clear()
        self._time = float(now)
        self._anchor = (self._time, self.filter.positions.copy(), self.filter.velocities.copy())
        self._restart_blend(keep_plan=True)
        return True

    def stop(self, now: float) -> None:
        """From ``now`` on, ramp every joint to zero velocity within its acceleration limit, then hold.

        Used for the e-stop and the watchdog. Points planned for times >= ``now`` are re-planned. Ends a
        :meth:`rest` too (the stream then holds until :meth:`resume` or a new :meth:`rest`).
        """
        self._rewind(now)
        self._stopping = True
        self._rest_speed = None
        self._desired_speeds.clear()

    def resume(self, now: float) -> None:
        """Leave the stopped or resting state at ``now``: the animation plays again (segments selected with
        the latest horizon), blending from the pose where the stream is. The speed governor starts afresh:
        bounds measured before the stop do not apply after it."""
        self._rewind(now)
        self._stopping = False
        self.stopped = False
        self._rest_speed = None
        self._restart_blend()

    def rest(self, now: float, speed_rad_s: float | None = None) -> None:
        """From ``now`` on, move every joint toward the joint map's rest pose at no more than ``speed_rad_s``
        (default: the config's ``idle_speed_rad_s``) and stay there, ignoring horizons, until :meth:`resume`.

        The move is in joint space: each streamed joint's velocity is bounded by ``speed_rad_s`` (and by
        its velocity/acceleration limits, so it starts and ends at the acceleration limit, never faster).
        Meant to start from a standstill (after :meth:`stop`); from motion it decelerates at the limits.
        """
        speed = self.config.idle_speed_rad_s if speed_rad_s is None else float(speed_rad_s)
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"rest speed must be a positive number of rad/s, got {speed_rad_s}")
        self._rewind(now)
        self._stopping = False
        self.stopped = False
        self._rest_speed = speed
        self._restart_blend()

    @property
    def resting(self) -> bool:
        """True from :meth:`rest` until :meth:`resume`, :meth:`stop` or :meth:`restart` (rest in force)."""
        return self._rest_speed is not None

    def restart(self, now: float, positions: np.ndarray, velocities: np.ndarray | None = None) -> None:
        """Forget every planned point and continue from ``positions``/``velocities`` (default zero) at
        ``now``: the new plan's first point is ``point_period`` after ``now``. Playing (not stopped, not
        resting), the latest horizon kept. What a rebuilt stream would do, without recomputing the library
        summaries: used to recover after the caller missed its look-ahead."""
        q = np.asarray(positions, dtype=float)
        self.filter.reset(q, velocities)
        self._points.clear()
        self._time = float(now)
        self._anchor = (self._time, self.filter.positions.copy(), self.filter.velocities.copy())
        self._stopping = False
        self.stopped = False
        self._rest_speed = None
        settling = self.planner.silent and self._world_stale and self._settle_from is not None
        self._restart_blend()
        if settling:  # a re-plan while settling in silence continues the same settle from the measured pose
            assert self._settle_from is not None
            self._settle_from = (self._settle_from[0], self.filter.positions.copy(), self._settle_progress(now))
            self._world_stale = True

    def _restart_blend(self, keep_plan: bool = False) -> None:
        """Blending continues from the pose the joints are at, with a fresh governor and (unless ``keep_plan``)
        a fresh segment and selection memory."""
        self._world = self._world_from_joints(self.filter.positions)
        self._local = self._robot_local(self._world)
        self._world_stale = False
        self._desired_previous = None
        self._desired_speeds.clear()
        if keep_plan:
            return
        self.planner.current = None
        self.planner.next = None
        self.planner.forget_recent()

    @property
    def stopping(self) -> bool:
        return self._stopping

    def _rewind(self, now: float) -> None:
        """Forget planned points at or after ``now``; the filter restarts from the last point before it."""
        while self._points and self._points[-1][0] >= now - 1e-9:
            self._points.pop()
        t, q, v = self._points[-1] if self._points else self._anchor
        self.filter.reset(q, v)
        self._time = t

    # ---- planning ----------------------------------------------------------------------------------
    def _plan_one(self) -> None:
        dt = self.config.point_period
        t = self._time + dt
        if self._stopping:
            q, v = self.filter.stop_step(dt)
            self.stopped = self.filter.at_rest
        elif self._rest_speed is not None:
            q, v = self._rest_step(self._rest_speed, dt)
        else:
            target = self._target_at(t)
            if target is None:
                q, v = self._rest_point(t, dt)
            else:
                q, v = self.filter.step(target, dt, self._speed_bound())
        self._time = t
        self._points.append((t, q, v))

    def _rest_point(self, time_s: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The point at ``time_s`` when no segment plays. While the speaker is silent: for ``silence_hold_s``
        the joints brake from the gesture at their acceleration limits and hold where they stop, then a
        minimum-jerk path to the rest pose arrives ``silence_settle_s`` later, every joint together (arms drop
        as one, slowly at first: a short pause moves the arms little), each at no more than
        ``silence_rest_speed_rad_s``. Otherwise (no horizon, idle_mode "rest"): toward the rest pose at the
        idle speed."""
        c = self.config
        if not self.planner.silent:
            return self._rest_step(c.idle_speed_rad_s, dt)
        if self._settle_from is None or not self._world_stale:  # the first resting point since a segment
            self._settle_from = (time_s - dt, self.filter.positions.copy(), 0.0)
        began, origin, done = self._settle_from
        if done == 0.0 and time_s - began <= c.silence_hold_s:
            # the hold: brake at the acceleration limits and stay where the joints stop (no swing back to the
            # pose of the cut); the settle starts from there
            self._world_stale = True
            self._desired_previous = None
            self._desired_speeds.clear()
            q, v = self.filter.stop_step(dt)
            self._settle_from = (began, q.copy(), 0.0)
            return q, v
        # the path from ``origin`` covers what is left of the profile after ``done`` (re-anchored by restart)
        left = (self._settle_progress(time_s) - done) / (1.0 - done) if done < 1.0 else 1.0
        return self._rest_step(c.silence_rest_speed_rad_s, dt, origin + (self._rest_positions - origin) * left)

    def _settle_progress(self, time_s: float) -> float:
        """Share of the way to the rest pose at ``time_s`` on the settle's minimum-jerk profile (0 during the hold)."""
        assert self._settle_from is not None
        c = self.config
        tau = min(max(time_s - self._settle_from[0] - c.silence_hold_s, 0.0) / c.silence_settle_s, 1.0)
        return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)

    def _rest_step(self, speed: float, dt: float, target: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One point toward the rest pose: a target moving at ``speed`` per joint (or ``target``), and the same
        speed as the filter's bound (the catch-up correction never makes a joint faster)."""
        q = self.filter.positions
        if target is None:
            target = q + np.clip(self._rest_positions - q, -speed * dt, speed * dt)
        self._world_stale = True
        self._desired_previous = None
        self._desired_speeds.clear()
        return self.filter.step(target, dt, speed)

    def _speed_bound(self) -> float | None:
        if self.config.joint_speed_cap is None:
            return None
        recent = max(self._desired_speeds) if self._desired_speeds else 0.0
        return max(self.config.joint_speed_cap * recent, self.config.governor_floor_rad_s)

    def _desired_world(self, index: int, offset: float) -> np.ndarray:
        """(K, 4) desired world rotations of segment ``index`` at ``offset`` s into it, in the blend space."""
        return self._in_blend_space(self.library.world_at(index, offset)[None])[0]

    def _in_blend_space(self, world: np.ndarray) -> np.ndarray:
        """(N, K, 4) library world rotations of N frames as blended: without each frame's pelvis yaw
        ("heading"), in its pelvis frame ("pelvis") or unchanged ("world")."""
        if self.config.blend_space == "pelvis":
            world = quat_multiply(quat_conjugate(world[:, self._root])[:, None, :], world)
        elif self.config.blend_space == "heading":
            yaw = yaw_quaternions(world[:, self._root], self._up, self._forward)
            world = quat_multiply(quat_conjugate(yaw)[:, None, :], world)
        return np.asarray(world)

    @property
    def _heading_root(self) -> int | None:
        """The joint the robot's view takes as identity: the pelvis when blending in "heading" space (robot-view
        joints are then world orientations without the pelvis yaw; the pelvis keeps its tilt)."""
        return self._root if self.config.blend_space == "heading" else None

    def _robot_local(self, world: np.ndarray) -> np.ndarray:
        """Parent-relative rotations (..., K, 4) as the robot sees them: from a fixed pelvis unless blending in
        "world"."""
        return robot_view_local(world, self.library.joint_parents, self._heading_root)

    def source_joint_positions(self, index: int) -> np.ndarray:
        """(frames, J) robot joint angles of library segment ``index`` as this stream maps it (no blending)."""
        start = int(self.library.frame_start[index])
        return self.library_joint_positions(start, start + int(self.library.frame_count[index]))

    def library_joint_positions(self, start: int = 0, stop: int | None = None, block: int = 4096) -> np.ndarray:
        """(F, J) robot joint angles of the library's frames ``start:stop`` (all by default) as this stream maps
        them (no blending), computed ``block`` frames at a time."""
        lib = self.library
        stop = len(lib.world_rotations) if stop is None else stop
        parts = [self.joint_map.to_joint_positions(
                     self._robot_local(self._in_blend_space(lib.world_rotations[first : min(first + block, stop)])),
                     lib.joint_names)
                 for first in range(start, stop, block)]
        return np.concatenate(parts) if parts else np.empty((0, len(self.joint_names)))

    def _time_strokes_on_the_arms(self) -> None:
        """The selector's strokes from the speed peaks of the robot's arm joints as this stream maps each segment
        (:func:`motion_planner.selection.joint_stroke_summary`): the motion a viewer sees and the behaviour
        benchmark measures, where the hands' Cartesian peak can lie a large part of a segment away. All joints
        when none is named as an arm's (:mod:`gesture_motion.body_parts`)."""
        arm_names = joint_groups(self.joint_names)[0]
        arm = [j for j, name in enumerate(self.joint_names) if name in arm_names] or list(range(len(self.joint_names)))
        self.planner.selector.use_strokes(*joint_stroke_summary(self.library, self.library_joint_positions()[:, arm]))

    def _target_at(self, t: float) -> np.ndarray | None:
        """Robot joint targets at ``t``: desired frame -> 7.4 blend (+ local cap) -> joint map (None: no
        segment plays, i.e. resting in idle_mode "rest")."""
        lib = self.library
        segment, started = self.planner.segment_at(t)
        if segment is None:
            return None  # idle_mode "rest" with no horizon: the caller moves toward the rest pose
        if self._world_stale:  # speech after a rest in joint space: blend from where the joints are
            self._world = self._world_from_joints(self.filter.positions)
            self._local = self._robot_local(self._world)
            self._world_stale = False
        offset = t - segment.start_time
        desired = self._desired_world(segment.index, offset)
        desired_local = self._robot_local(desired)
        if started or self._desired_previous is None:
            previous = self._desired_world(segment.index, offset - self.config.point_period)
            previous_local = self._robot_local(previous)
        else:
            previous, previous_local = self._desired_previous
        cap = self.config.local_speed_cap
        local_limit = None
        if cap is not None:
            desired_step = rotation_angle(quat_multiply(desired_local, quat_conjugate(previous_local)))
            local_limit = np.array([cap * float(desired_step.max())])
        # one frame of the block's recursion (compiled or not, both paths compute the same)
        blended_locals, self._world, self._local = blend_recursion(
            self._world, self._local, desired[None], desired_step_angle(desired, previous)[None], local_limit,
            lib.joint_parents, self._heading_root)
        blended_local = blended_locals[0]
        self._desired_previous = (desired, desired_local)
        # one mapping call for the output and, for the speed governor, the desired frame and its predecessor
        q = self.joint_map.to_joint_positions(np.stack([blended_local, desired_local, previous_local]),
                                              lib.joint_names)
        self._desired_speeds.append(float(np.max(np.abs(q[1] - q[2]))) / self.config.point_period)
        return np.asarray(q[0])

    def _points_due(self, now: float, n: int) -> int:
        """How many points the point-by-point loop of :meth:`next_points` would plan (points before ``now``
        are planned and dropped), computed on the same float sums of the times."""
        kept = len(self._points)
        last = self._points[-1][0] if self._points else -math.inf
        t = self._time
        count = 0
        while kept < n or last < now:
            t = t + self.config.point_period
            count += 1
            if t >= now - 1e-9:
                kept += 1
            last = t
        return count

    def _plan_points(self, count: int) -> None:
        """Plan ``count`` points, the same as ``count`` calls of :meth:`_plan_one`: runs of animation points
        go through :meth:`_plan_block` (the desired animation's side vectorised over the run)."""
        dt = self.config.point_period
        while count > 0:
            if self._stopping or self._rest_speed is not None:
                self._plan_one()
                count -= 1
                continue
            times: list[float] = []
            frames: list[tuple[int, float, bool]] = []  # (segment, offset into it, started at this point)
            t = self._time
            resting_at: float | None = None
            while len(times) < count:
                t = t + dt
                segment, started = self.planner.segment_at(t)
                if segment is None:
                    resting_at = t
                    break
                times.append(t)
                frames.append((segment.index, t - segment.start_time, started))
                # the points segment_at would give this segment for anyway, without its call per point
                unchanged_before = self.planner.unchanged_before()
                while len(times) < count and t + dt < unchanged_before:
                    t = t + dt
                    times.append(t)
                    frames.append((segment.index, t - segment.start_time, False))
            if times:
                self._plan_block(times, frames)
            count -= len(times)
            if resting_at is not None:  # what _plan_one does when no segment plays (silence, idle_mode "rest")
                q, v = self._rest_point(resting_at, dt)
                self._time = resting_at
                self._points.append((resting_at, q, v))
                count -= 1

    def _plan_block(self, times: list[float], frames: list[tuple[int, float, bool]]) -> None:
        """Animation points at ``times`` (consecutive, one period apart): :meth:`_target_at` and the limits
        filter for each, with every step that depends on the desired animation only (its frames, their
        robot-view rotations, ``angle(Δd_t)``, the local cap's bound, the joint mapping and the governor's
        speeds) done once over the block; only the 7.4 blend recursion and the filter run per point. Gives
        the same floats as the point-by-point path (tests compare them)."""
        lib = self.library
        dt = self.config.point_period
        if self._world_stale:
            self._world = self._world_from_joints(self.filter.positions)
            self._local = self._robot_local(self._world)
            self._world_stale = False
        desired = self._in_blend_space(library_worlds_at(lib, [(index, offset) for index, offset, _ in frames]))
        desired_local = self._robot_local(desired)
        previous = np.empty_like(desired)
        previous_local = np.empty_like(desired)
        for i, (index, offset, started) in enumerate(frames):
            if started or (i == 0 and self._desired_previous is None):
                previous[i] = self._desired_world(index, offset - dt)
                previous_local[i] = self._robot_local(previous[i])
            elif i == 0:
                assert self._desired_previous is not None
                previous[i], previous_local[i] = self._desired_previous
            else:
                previous[i], previous_local[i] = desired[i - 1], desired_local[i - 1]
        step_angles = desired_step_angle(desired, previous)
        cap = self.config.local_speed_cap
        if cap is not None:
            local_steps = rotation_angle(quat_multiply_conjugate(desired_local, previous_local)).max(axis=-1)
        blended_locals, self._world, self._local = blend_recursion(
            self._world, self._local, desired, step_angles, None if cap is None else cap * local_steps,
            lib.joint_parents, self._heading_root)
        self._desired_previous = (desired[-1], desired_local[-1])
        n = len(times)
        q = self.joint_map.to_joint_positions(np.concatenate([blended_locals, desired_local, previous_local]),
                                              lib.joint_names)
        desired_speeds = np.max(np.abs(q[n:2 * n] - q[2 * n:]), axis=1)
        bounds = []  # the governor's bound at each point: the desired speeds up to and including it
        for speed in desired_speeds:
            self._desired_speeds.append(float(speed) / dt)
            bounds.append(self._speed_bound())
        positions, velocities = self.filter.step_block(q[:n], dt, bounds)
        self._points.extend(zip(times, positions, velocities, strict=True))
        self._time = times[-1]

    def _drop_before(self, now: float) -> None:
        while self._points and self._points[0][0] < now - 1e-9:
            self._anchor = self._points.popleft()

    def next_points(self, now: float, n: int, since: float | None = None,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``n`` planned points at or after ``now``: (times (n,), positions (n, J), velocities (n, J)).

        Planned points are never changed; points before ``now`` are dropped. If ``now`` is far ahead of
        the plan (the caller stalled for over a second), planning skips ahead without moving the robot.
        With ``since``, only those of the ``n`` points at or after ``since`` are returned (the plan is the
        same): a sim-time caller that already sent the earlier ones needs not have them copied again.
        """
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        dt = self.config.point_period
        self._drop_before(now)
        if not self._points and now - self._time > 1.0:
            self._time = now - dt  # a long stall: continue from here; the filter still bounds every step
        if not self.vectorised:
            while len(self._points) < n or self._points[-1][0] < now:
                self._plan_one()
                self._drop_before(now)
        else:
            self._plan_points(self._points_due(now, n))
            self._drop_before(now)
        chosen = list(itertools.islice(self._points, n))
        if since is not None:
            del chosen[: bisect.bisect_left(chosen, since - 1e-9, key=lambda point: point[0])]
            if not chosen:
                empty = np.empty((0, len(self.joint_names)))
                return np.empty(0), empty, empty.copy()
        times = np.array([p[0] for p in chosen])
        return times, np.stack([p[1] for p in chosen]), np.stack([p[2] for p in chosen])


def library_worlds_at(library: SegmentLibrary, frames: Sequence[tuple[int, float]]) -> np.ndarray:
    """(N, K, 4): :meth:`SegmentLibrary.world_at` of each (segment, offset) in one pass over the block (the
    same floats, elementwise: a test compares them; compiled when built, to a few ulps)."""
    if _kernels is not None and len(frames):
        out = np.empty((len(frames), library.world_rotations.shape[1], 4))
        _kernels.library_frames(np.ascontiguousarray(library.world_rotations, dtype=float),
                                np.ascontiguousarray(library.frame_start, dtype=np.int64),
                                np.ascontiguousarray(library.frame_count, dtype=np.int64), float(library.frame_time),
                                np.array([i for i, _ in frames], dtype=np.int64),
                                np.array([t for _, t in frames], dtype=float), out)
        return out
    index = np.array([i for i, _ in frames], dtype=int)
    count = library.frame_count[index].astype(int)
    position = np.minimum(np.maximum(np.array([t for _, t in frames], dtype=float) / library.frame_time, 0.0),
                          count - 1)
    k = np.minimum(position.astype(int), count - 1)
    fraction = position - k
    first = library.frame_start[index].astype(int) + k
    q0 = library.world_rotations[first]
    interpolate = (fraction > 0.0) & (k + 1 < count)
    q1 = library.world_rotations[np.where(interpolate, first + 1, first)]
    sign = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    weight = fraction[:, None, None]
    blended = (1.0 - weight) * q0 + weight * sign * q1
    blended = blended / np.linalg.norm(blended, axis=-1, keepdims=True)
    return np.where(interpolate[:, None, None], blended, q0)


def yaw_quaternions(roots: np.ndarray, up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(N, 4) rotations about ``up`` that turn ``forward`` to the heading of each orientation ``roots`` (N, 4)
    (identity where the heading is vertical). One pass over a planned block's frames (compiled when built)."""
    roots = np.asarray(roots, dtype=float)
    if _kernels is not None:
        out = np.empty((len(roots), 4))
        _kernels.yaw_quaternions(np.ascontiguousarray(roots), np.ascontiguousarray(up, dtype=float),
                                 np.ascontiguousarray(forward, dtype=float), out)
        return out
    x, y, z, w = (roots[:, c] for c in range(4))
    ux, uy, uz = (float(c) for c in up)
    fx, fy, fz = (float(c) for c in forward)
    # rotate ``forward`` by ``root``: v' = v + w t + u x t with t = 2 u x v, u = (x, y, z)
    tx, ty, tz = 2.0 * (y * fz - z * fy), 2.0 * (z * fx - x * fz), 2.0 * (x * fy - y * fx)
    hx = fx + w * tx + (y * tz - z * ty)
    hy = fy + w * ty + (z * tx - x * tz)
    hz = fz + w * tz + (x * ty - y * tx)
    along_up = hx * ux + hy * uy + hz * uz
    hx, hy, hz = hx - along_up * ux, hy - along_up * uy, hz - along_up * uz
    cross_x, cross_y, cross_z = fy * hz - fz * hy, fz * hx - fx * hz, fx * hy - fy * hx
    yaw = np.arctan2(ux * cross_x + uy * cross_y + uz * cross_z, fx * hx + fy * hy + fz * hz)
    yaw = np.where(np.sqrt(hx * hx + hy * hy + hz * hz) < 1e-9, 0.0, yaw)
    half_sin = np.sin(yaw / 2)
    return np.stack([ux * half_sin, uy * half_sin, uz * half_sin, np.cos(yaw / 2)], axis=-1)


def _mean_rotations(quaternions: np.ndarray) -> np.ndarray:
    """(K, 4) mean rotation of each joint over all frames (scipy's chordal mean)."""
    return np.stack([Rotation.from_quat(quaternions[:, k]).mean().as_quat() for k in range(quaternions.shape[1])])

