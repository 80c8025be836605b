"""What a recorded pipeline run says: series, latencies and the audio/video alignment, read from its bag.

ROS-free (the bag is read with rosbags through :mod:`gesture_bag.bag_io`); used by :mod:`gesture_bringup.demo`,
:mod:`gesture_bringup.plot_run` and ``bench/bench_latency_e2e.py``. Every time is ROS time in integer nanoseconds
as the nodes stamped it (the recorder's receive time is kept next to it as ``receive_ns``).

Latency definitions:

- (a) :func:`syllable_to_horizon_latency_s`: a syllable's ``end`` (the ROS time of its closing boundary in
  the audio: the file source releases samples in real time, so this is when that sample was "heard") to the
  ``header.stamp`` of the first ``/gesture/horizon`` whose ``last_syllable_seq`` is at least its ``seq``
  (the model node stamps a horizon when it computes it, just before publishing).
- (b) is measured inside the planner (``~/timing``, :func:`planner_horizon_latency_s`): a horizon's arrival
  in the planner's callback to the first streamed chunk whose points were planned with it.
- (c) :func:`reflection_latency_s`: a syllable's end to the start of the first motion segment the planner
  chose after the first horizon holding that syllable reached it (Levine 2009, section 7.2: the next segment
  is chosen ``selection_lead_s`` before the current one ends, with the latest horizon), plus the servo lag
  of the simulated joints behind the commanded trajectory (:func:`servo_lag_s`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gesture_bag.bag_io import BagReader, MessageTypes

NS_PER_S = 1_000_000_000
SYLLABLES_TOPIC = "/speech/syllables"
HORIZON_TOPIC = "/gesture/horizon"
TRAJECTORY_TOPIC = "/joint_trajectory"
JOINT_STATES_TOPIC = "/joint_states"
TIMING_TOPIC = "/motion_planner/timing"
#: MotionParameters fields in the report's order (section 3.3: T, D, V, A, C)
PARAMETER_FIELDS = ("temporal_extent_s", "log_displacement", "log_velocity", "log_acceleration", "log_curvature")


def _time_ns(stamp: Any) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _duration_s(duration: Any) -> float:
    return int(duration.sec) + int(duration.nanosec) * 1e-9


@dataclass
class Syllables:
    seq: np.ndarray
    start_ns: np.ndarray
    end_ns: np.ndarray
    peak_ns: np.ndarray
    receive_ns: np.ndarray
    mean_f0_hz: np.ndarray
    mean_intensity_db: np.ndarray
    normalized_intensity: np.ndarray


@dataclass
class Horizons:
    stamp_ns: np.ndarray
    receive_ns: np.ndarray
    first_step_ns: np.ndarray
    step_period_s: np.ndarray
    #: (n, steps, 5) predicted means in PARAMETER_FIELDS order
    means: np.ndarray
    last_syllable_seq: np.ndarray
    in_silence: np.ndarray


@dataclass
class JointStates:
    names: tuple[str, ...]
    stamp_ns: np.ndarray
    receive_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray


@dataclass
class Trajectories:
    """Commanded points of every /joint_trajectory message, flattened: ROS time and velocities."""

    names: tuple[str, ...]
    stamp_ns: np.ndarray
    receive_ns: np.ndarray
    point_ns: np.ndarray
    point_velocities: np.ndarray
    #: index of the message each point came from
    point_message: np.ndarray


@dataclass
class RunData:
    """The pipeline topics of one bag as arrays."""

    bag: Path
    counts: dict[str, int]
    syllables: Syllables
    horizons: Horizons
    joint_states: JointStates
    trajectories: Trajectories
    #: planner ~/timing rows [callback start monotonic s, callback duration s, horizon latency s]
    planner_timing: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def start_ns(self) -> int:
        """Earliest stamp among the syllables and joint states (the time axis' natural zero)."""
        candidates = [int(a.min()) for a in (self.syllables.start_ns, self.joint_states.stamp_ns) if a.size]
        return min(candidates) if candidates else 0


def _decoded(reader: BagReader, types: MessageTypes, topic: str) -> Iterable[tuple[int, Any]]:
    if topic not in reader.topics:
        return
    msgtype = reader.topics[topic].msgtype
    types.ensure(msgtype)
    for message in reader.messages([topic]):
        yield message.timestamp_ns, types.typestore.deserialize_cdr(message.data, msgtype)


def load_run(bag: str | Path) -> RunData:
    """Read a pipeline bag (BagError naming the path if it cannot be read)."""
    types = MessageTypes()
    with BagReader(bag) as reader:
        counts = {name: info.message_count for name, info in reader.topics.items()}
        syl = [(r, m) for r, m in _decoded(reader, types, SYLLABLES_TOPIC)]
        hor = [(r, m) for r, m in _decoded(reader, types, HORIZON_TOPIC)]
        js = [(r, m) for r, m in _decoded(reader, types, JOINT_STATES_TOPIC)]
        traj = [(r, m) for r, m in _decoded(reader, types, TRAJECTORY_TOPIC)]
        timing = [np.asarray(m.data, dtype=float)[:3] for _, m in _decoded(reader, types, TIMING_TOPIC)]

    def column(rows: list[tuple[int, Any]], get: Any, dtype: Any = np.int64) -> np.ndarray:
        return np.array([get(r, m) for r, m in rows], dtype=dtype)

    syllables = Syllables(
        seq=column(syl, lambda r, m: m.seq),
        start_ns=column(syl, lambda r, m: _time_ns(m.start)),
        end_ns=column(syl, lambda r, m: _time_ns(m.end)),
        peak_ns=column(syl, lambda r, m: _time_ns(m.peak)),
        receive_ns=column(syl, lambda r, m: r),
        mean_f0_hz=column(syl, lambda r, m: m.mean_f0_hz, float),
        mean_intensity_db=column(syl, lambda r, m: m.mean_intensity_db, float),
        normalized_intensity=column(syl, lambda r, m: m.normalized_intensity, float),
    )
    steps = max((len(m.mean) for _, m in hor), default=0)
    means = np.full((len(hor), steps, len(PARAMETER_FIELDS)), np.nan)
    for i, (_, m) in enumerate(hor):
        for k, step in enumerate(m.mean):
            means[i, k] = [getattr(step, name) for name in PARAMETER_FIELDS]
    horizons = Horizons(
        stamp_ns=column(hor, lambda r, m: _time_ns(m.header.stamp)),
        receive_ns=column(hor, lambda r, m: r),
        first_step_ns=column(hor, lambda r, m: _time_ns(m.first_step_stamp)),
        step_period_s=column(hor, lambda r, m: _duration_s(m.step_period), float),
        means=means,
        last_syllable_seq=column(hor, lambda r, m: m.last_syllable_seq),
        in_silence=column(hor, lambda r, m: m.in_silence, bool),
    )
    names = tuple(js[0][1].name) if js else ()
    same = [(r, m) for r, m in js if tuple(m.name) == names and len(m.velocity) == len(names)]
    joint_states = JointStates(
        names=names,
        stamp_ns=column(same, lambda r, m: _time_ns(m.header.stamp)),
        receive_ns=column(same, lambda r, m: r),
        positions=np.array([list(m.position) for _, m in same], dtype=float).reshape(len(same), len(names)),
        velocities=np.array([list(m.velocity) for _, m in same], dtype=float).reshape(len(same), len(names)),
    )
    traj_names = tuple(traj[0][1].joint_names) if traj else ()
    point_ns, point_vel, point_msg = [], [], []
    kept = [(r, m) for r, m in traj if tuple(m.joint_names) == traj_names]
    for i, (_, m) in enumerate(kept):
        base = _time_ns(m.header.stamp)
        for point in m.points:
            if len(point.velocities) != len(traj_names):
                continue
            point_ns.append(base + round(_duration_s(point.time_from_start) * NS_PER_S))
            point_vel.append(list(point.velocities))
            point_msg.append(i)
    trajectories = Trajectories(
        names=traj_names,
        stamp_ns=column(kept, lambda r, m: _time_ns(m.header.stamp)),
        receive_ns=column(kept, lambda r, m: r),
        point_ns=np.array(point_ns, dtype=np.int64),
        point_velocities=np.array(point_vel, dtype=float).reshape(len(point_ns), len(traj_names)),
        point_message=np.array(point_msg, dtype=np.int64),
    )
    return RunData(Path(bag), counts, syllables, horizons, joint_states, trajectories,
                   np.array(timing, dtype=float).reshape(len(timing), 3))


# ----- latencies --------------------------------------------------------------------------------------


def first_horizon_with(syllables: Syllables, horizons: Horizons) -> np.ndarray:
    """Per syllable, the index of the first horizon (in stamp order) with last_syllable_seq >= its seq; -1 if none."""
    order = np.argsort(horizons.stamp_ns, kind="stable")
    # running maximum: a horizon "includes" every syllable up to the newest one it has seen
    seen = np.maximum.accumulate(horizons.last_syllable_seq[order]) if order.size else order
    result = np.full(syllables.seq.size, -1, dtype=np.int64)
    for i, seq in enumerate(syllables.seq):
        hit = np.searchsorted(seen, seq, side="left")
        if hit < seen.size:
            result[i] = order[hit]
    return result


def syllable_to_horizon_latency_s(run: RunData) -> np.ndarray:
    """(a): syllable end -> stamp of the first horizon that includes it, seconds (syllables never included: dropped)."""
    index = first_horizon_with(run.syllables, run.horizons)
    ok = index >= 0
    return (run.horizons.stamp_ns[index[ok]] - run.syllables.end_ns[ok]) / NS_PER_S


def planner_horizon_latency_s(run: RunData) -> np.ndarray:
    """(b): the planner's own measurement, horizon arrival -> first chunk planned with it (finite rows of ~/timing)."""
    latency = run.planner_timing[:, 2] if run.planner_timing.size else np.zeros(0)
    return latency[np.isfinite(latency)]


def reflection_latency_s(run: RunData, segment_starts_ns: np.ndarray, choice_lead_s: float) -> np.ndarray:
    """(c) without the servo lag: syllable end -> start of the first segment chosen after its horizon arrived.

    ``segment_starts_ns``: start times of the segments the planner played (ROS time), sorted; a segment
    starting at ``b`` was chosen at ``b - choice_lead_s`` with the latest horizon it had then. The horizon's
    arrival is the recorder's receive time (same host, same DDS hop as the planner's subscription).
    """
    index = first_horizon_with(run.syllables, run.horizons)
    starts = np.sort(np.asarray(segment_starts_ns, dtype=np.int64))
    lead_ns = round(choice_lead_s * NS_PER_S)
    out = []
    for i, h in enumerate(index):
        if h < 0:
            continue
        arrival = run.horizons.receive_ns[h]
        hit = np.searchsorted(starts - lead_ns, arrival, side="left")
        if hit < starts.size:
            out.append((starts[hit] - run.syllables.end_ns[i]) / NS_PER_S)
    return np.array(out, dtype=float)


def servo_lag_s(run: RunData, max_lag_s: float = 0.3, step_s: float = 0.005) -> float:
    """Delay of the executed joint velocities behind the commanded ones (peak of their cross-correlation).

    Commanded velocity at time t: the newest message's point at t (each message replaces the future).
    Both series are resampled every ``step_s`` over the joints the two share; NaN when there is no overlap.
    """
    js, tr = run.joint_states, run.trajectories
    shared = [n for n in tr.names if n in js.names]
    if not shared or js.stamp_ns.size < 10 or tr.point_ns.size < 10:
        return float("nan")
    # newest message wins for each commanded time: keep, per time, the point of the latest message
    order = np.lexsort((tr.point_message, tr.point_ns))
    t_cmd, msg = tr.point_ns[order], tr.point_message[order]
    last = np.r_[t_cmd[1:] != t_cmd[:-1], True]
    t_cmd, vel_cmd = t_cmd[last], tr.point_velocities[order][last]
    del msg
    cmd_cols = [tr.names.index(n) for n in shared]
    js_cols = [js.names.index(n) for n in shared]
    lo, hi = max(t_cmd[0], js.stamp_ns[0]), min(t_cmd[-1], js.stamp_ns[-1])
    if hi - lo < 2 * max_lag_s * NS_PER_S:
        return float("nan")
    grid = np.arange(lo, hi, step_s * NS_PER_S)
    commanded = np.stack([np.interp(grid, t_cmd, vel_cmd[:, c]) for c in cmd_cols], axis=1)
    executed = np.stack([np.interp(grid, js.stamp_ns, js.velocities[:, c]) for c in js_cols], axis=1)
    commanded -= commanded.mean(axis=0)
    executed -= executed.mean(axis=0)
    lags = np.arange(0, round(max_lag_s / step_s) + 1)
    n = grid.size
    scores = [float(np.sum(commanded[: n - k] * executed[k:])) for k in lags]
    return float(lags[int(np.argmax(scores))] * step_s)


def percentiles_ms(values_s: np.ndarray) -> str:
    """``n=.. p50=.. ms p99=.. ms max=.. ms`` (numpy's linear percentiles)."""
    if values_s.size == 0:
        return "n=0"
    v = np.asarray(values_s) * 1e3
    return (f"n={v.size:4d}  p50={np.percentile(v, 50):7.1f} ms  p99={np.percentile(v, 99):7.1f} ms  "
            f"max={v.max():7.1f} ms")


# ----- series for the plot ----------------------------------------------------------------------------


def joint_speed(states: JointStates, joints: Iterable[str] | None = None) -> np.ndarray:
    """Euclidean norm of the joint velocities (rad/s) over ``joints`` (default: every joint) per message."""
    names = list(states.names if joints is None else joints)
    cols = [states.names.index(n) for n in names if n in states.names]
    if not cols:
        return np.zeros(states.stamp_ns.size)
    return np.linalg.norm(states.velocities[:, cols], axis=1)


def current_step_prediction(horizons: Horizons) -> tuple[np.ndarray, np.ndarray]:
    """Per grid step, the last prediction made for it while it was step 0 of a horizon: (step start ns, (n, 5)).

    What the planner had for "now" as time went by (later horizons refine a step until it is over).
    """
    if horizons.stamp_ns.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, len(PARAMETER_FIELDS)))
    latest: dict[int, tuple[int, np.ndarray]] = {}
    for i in np.argsort(horizons.stamp_ns, kind="stable"):
        latest[int(horizons.first_step_ns[i])] = (int(horizons.stamp_ns[i]), horizons.means[i, 0])
    steps = np.array(sorted(latest), dtype=np.int64)
    return steps, np.array([latest[int(s)][1] for s in steps])


def audio_origin_ns(online_seq: np.ndarray, online_start_ns: np.ndarray, offline_seq: np.ndarray,
                    offline_start_s: np.ndarray) -> tuple[int, float]:
    """ROS time of audio t=0 from syllables stamped online and the same analysis replayed offline.

    The prosody node maps audio time to ROS time through one anchor (file source: audio 0 <-> the node clock
    when the file started), so start_ns - start_s is the same for every syllable of equal ``seq``. Returns
    (median of those differences, their largest deviation from it in seconds); ValueError if no seq matches.
    """
    offline = dict(zip(offline_seq.tolist(), offline_start_s.tolist(), strict=True))
    diffs = [int(ns) - round(offline[int(seq)] * NS_PER_S)
             for seq, ns in zip(online_seq, online_start_ns, strict=True) if int(seq) in offline]
    if not diffs:
        raise ValueError("audio origin: no syllable seq of the bag is among the offline analysis' syllables")
    relative = np.array(diffs, dtype=np.int64) - diffs[0]  # float64 cannot hold ROS times to the nanosecond
    origin = diffs[0] + round(float(np.median(relative)))
    return origin, float(np.max(np.abs(np.array(diffs, dtype=np.int64) - origin))) / NS_PER_S
