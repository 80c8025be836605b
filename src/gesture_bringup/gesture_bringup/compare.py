"""What each tile of a section-7.5 comparison shows: one test take, six ways of driving the character.

Levine (2009), section 7.5, shows for each utterance "in order, the original motion capture accompanying each
utterance, a synthesized animation generated from the ground truth motion parameters of the motion capture
sequence to evaluate the motion planner, a synthesized animation generated from parameters synthesized offline
with the Viterbi algorithm, and synthesized animations from parameters synthesized with each of the three
online synthesis techniques described in Section 5.5". :data:`CONDITIONS` are those six, and this module
turns each into robot joint angles of the character at given times, ROS-free (numpy in, numpy out):

* ``mocap``: the take's own BVH, retargeted as the planner retargets library motion (report joints'
  rotations without the pelvis yaw, mapped by the joint map, :meth:`AnimationStream.source_joint_positions`),
  clipped into the joint limits;
* ``truth``: the planner (:class:`motion_planner.planner.AnimationStream`: selection of section 7.2, blending
  of 7.4, limits) fed the take's ground-truth parameters y_t as one horizon covering the whole take;
* ``viterbi``: the same, fed the model's offline Viterbi synthesis of the whole take (section 5.5);
* ``alpha``, ``gamma``, ``alpha_gamma``: fed online, as the model node feeds the planner: after each grid step
  t is complete, its x_t goes to an :class:`gesture_model.inference.OnlineDecoder` in that mode, and a horizon
  of the next ``horizon_steps`` steps from the transition model (:meth:`OnlineDecoder.predict_horizon`) starts
  at step t + 1. This is strictly causal: a step's speech changes the plan only once the step has been heard
  (the node also feeds partly heard steps, so it reacts up to one step, 1/3 s, sooner). Each step is read as
  the model file's ``online_output`` says (the expectation over states by default, or the selected state's
  mean, the report's choice).

The planner motion comes from a library of other takes (by default the corpus's training split, as the report
built its library from the training data), never from the test take itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gesture_model.inference import ONLINE_MODES, OnlineDecoder, StateSpaceModel
from gesture_model.models import LatentStateModel
from motion_planner.joint_map import JointMap
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import SegmentSelector

if TYPE_CHECKING:
    from gesture_model.corpus import CorpusSequence

#: (key, tile label), in the report's order (section 7.5)
CONDITIONS: tuple[tuple[str, str], ...] = (
    ("mocap", "motion capture"),
    ("truth", "true parameters"),
    ("viterbi", "Viterbi (offline)"),
    ("alpha", "α_t (online)"),
    ("gamma", "γ_t (online)"),
    ("alpha_gamma", "α_t × γ_t (online)"),
)
#: the model node's default horizon (``horizon_steps``: 9 steps = 3 s at 3 steps/s)
HORIZON_STEPS = 9


@dataclass(frozen=True)
class HorizonUpdate:
    """A horizon handed to the planner at ``time_s``: (H, 5) means and stddevs of (T, V, D, A, C)."""

    time_s: float
    means: np.ndarray
    stddevs: np.ndarray
    first_step_time_s: float
    step_s: float


def offline_schedule(parameters: np.ndarray, first_step_time_s: float, step_s: float) -> list[HorizonUpdate]:
    """One horizon with the whole take's (T, 5) parameters, known from the start (truth, Viterbi)."""
    values = np.asarray(parameters, dtype=float)
    if values.ndim != 2 or values.shape[1] != 5 or values.shape[0] < 1:
        raise ValueError(f"parameters: expected (steps >= 1, 5) in order T V D A C, got {values.shape}")
    return [HorizonUpdate(min(0.0, first_step_time_s), values, np.zeros_like(values), first_step_time_s, step_s)]


def online_schedule(model: StateSpaceModel, x: np.ndarray, first_step_time_s: float, step_s: float, mode: str,
                    output: str, horizon_steps: int = HORIZON_STEPS) -> list[HorizonUpdate]:
    """The horizons an online decoder in ``mode`` gives after each complete step of the (T, 3) prosody ``x``."""
    if mode not in ONLINE_MODES:
        raise ValueError(f"online mode must be one of {ONLINE_MODES}, got {mode!r}")
    decoder = OnlineDecoder(model, mode=mode, output=output)
    updates = []
    for k, x_t in enumerate(np.asarray(x, dtype=float)):
        decoder.step(x_t)
        start = first_step_time_s + (k + 1) * step_s  # step k is complete: the horizon starts at step k + 1
        horizon = decoder.predict_horizon(horizon_steps, output)
        updates.append(HorizonUpdate(start, horizon.means, np.sqrt(horizon.variances), start, step_s))
    return updates


def planned_positions(library: SegmentLibrary, joint_map: JointMap, schedule: Sequence[HorizonUpdate],
                      times_s: np.ndarray, config: PlannerConfig | None = None,
                      selector: SegmentSelector | None = None) -> np.ndarray:
    """(len(times_s), J) joint angles the planner streams at ``times_s`` (increasing, >= 0) given the horizons
    of ``schedule`` as they arrive; the stream starts at time 0 from the joint map's rest pose."""
    times = np.asarray(times_s, dtype=float)
    if times.size and (times[0] < 0 or np.any(np.diff(times) <= 0)):
        raise ValueError("times_s must be increasing and non-negative")
    stream = AnimationStream(library, joint_map, config=config, start_time=0.0,
                             initial_positions=joint_map.rest_pose, selector=selector)
    pending = sorted(schedule, key=lambda update: update.time_s)
    positions = np.empty((times.size, len(joint_map.joint_names)))
    k = 0
    for i, t in enumerate(times):
        # plan up to each horizon's arrival before handing it over, as the node does between ticks
        while k < len(pending) and pending[k].time_s <= t:
            if pending[k].time_s > 0:
                stream.next_points(pending[k].time_s, 1)
            update = pending[k]
            stream.update_horizon(update.means, update.stddevs, update.first_step_time_s, update.step_s)
            k += 1
        _, q, _ = stream.next_points(float(t), 1)
        positions[i] = q[0]
    return positions


def retargeted_positions(take_library: SegmentLibrary, joint_map: JointMap, times_s: np.ndarray) -> np.ndarray:
    """(len(times_s), J) joint angles of a take played as recorded: ``take_library`` is the library of that one
    take (its segments in order), mapped to the robot exactly as the planner maps library frames, linearly
    interpolated at ``times_s`` and clipped into the joint map's position limits."""
    if len(take_library.take_names) != 1:
        raise ValueError(f"take_library must hold one take, got {len(take_library.take_names)}")
    stream = AnimationStream(take_library, joint_map)
    n = take_library.n_segments
    # segment k stores its frames and the next segment's first one: drop that duplicate except at the end
    parts = [stream.source_joint_positions(k)[: None if k == n - 1 else -1] for k in range(n)]
    frames = np.concatenate(parts)
    frame_times = np.arange(frames.shape[0]) * take_library.frame_time
    times = np.asarray(times_s, dtype=float)
    sampled = np.stack([np.interp(times, frame_times, frames[:, j]) for j in range(frames.shape[1])], axis=1)
    limits = joint_map.limits.subset(joint_map.joint_names)
    return np.asarray(np.clip(sampled, limits.lower, limits.upper))


def condition_positions(model: LatentStateModel, take: CorpusSequence, take_library: SegmentLibrary,
                        library: SegmentLibrary, joint_map: JointMap, times_s: np.ndarray, steps_per_second: float,
                        online_output: str, horizon_steps: int) -> list[np.ndarray]:
    """Joint angles (len(times_s), J) of every condition of :data:`CONDITIONS`, in that order, for a test ``take``
    of a corpus loaded in the model's reading and features: its y_t is the truth, its x_t the model's input; one
    selector (greedy, the planner's default weights) serves every planner condition."""
    step_s = 1.0 / steps_per_second
    first = float(take.times_s[0])
    x = np.asarray(take.x, dtype=float)
    schedules = {
        "truth": offline_schedule(take.y, first, step_s),
        "viterbi": offline_schedule(model.predict(x, mode="viterbi"), first, step_s),
        **{mode: online_schedule(model, x, first, step_s, mode, online_output, horizon_steps)
           for mode in ONLINE_MODES},
    }
    config = PlannerConfig()
    selector = SegmentSelector(library, smoothness_weight=config.smoothness_weight,
                               parameter_weight=config.parameter_weight)
    positions = []
    for key, _ in CONDITIONS:
        if key == "mocap":
            positions.append(retargeted_positions(take_library, joint_map, times_s))
        else:
            positions.append(planned_positions(library, joint_map, schedules[key], times_s, config, selector))
    return positions
