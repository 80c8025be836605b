"""The planner node's state and decisions without ROS: horizons and joint states in, chunks out.

One :class:`StreamSession` holds what the node keeps between callbacks -- the latest horizon, the start
pose, the safe stream once it runs, the safety supervisor, the closed loop and the stream clock -- and
makes every decision of a stream tick (:meth:`StreamSession.tick`): the supervisor's mode, a stall
restart or a closed-loop re-plan, then the next chunk. The node converts messages and publishes.
Problems are reported through ``warn(kind, text, now)`` (the node throttles them per kind).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from gesture_motion.limits import JointLimitArrays
from motion_planner.closed_loop import ClosedLoop, ReceiverSilence, Replan
from motion_planner.joint_map import JointMap
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.scale_matching import QuantileMatcher
from motion_planner.segment_library import SegmentLibrary
from motion_planner.stream_clock import StreamClock
from motion_planner.trajectory_stream import Chunk, HorizonLimits, SafeStream, validate_horizon
from motion_planner.watchdog import SafetySupervisor

Warn = Callable[[str, str, float], object]


class StreamSession:
    """The stream from its start pose on (module docstring)."""

    def __init__(self, library: SegmentLibrary, joint_map: JointMap, limits: JointLimitArrays,
                 config: PlannerConfig, points_per_chunk: int, supervisor: SafetySupervisor,
                 closed_loop: ClosedLoop, clock: StreamClock, horizon_limits: HorizonLimits,
                 rest_speed_rad_s: float, warn: Warn, horizon_matcher: QuantileMatcher | None = None) -> None:
        self.library, self.joint_map, self.limits, self.config = library, joint_map, limits, config
        self.points_per_chunk = points_per_chunk
        self.supervisor, self.closed_loop, self.clock = supervisor, closed_loop, clock
        self.horizon_limits = horizon_limits
        self.rest_speed_rad_s = rest_speed_rad_s
        self.warn = warn
        #: maps validated horizons onto the library's parameter scale (None: horizons as they come)
        self.horizon_matcher = horizon_matcher
        # built now, not when the stream starts (40-170 ms of library summaries): under use_sim_time the
        # stream starts when the replay's /clock does, and a fast clock would run past it meanwhile
        self._prebuilt: AnimationStream | None = AnimationStream(
            library, joint_map, limits, config, 0.0, joint_map.rest_pose)
        self.safe: SafeStream | None = None
        self.latest_horizon: tuple[np.ndarray, np.ndarray, float, float, bool] | None = None
        self.start_pose: dict[str, float] = {}
        self.joint_index = {name: j for j, name in enumerate(joint_map.joint_names)}

    # ---- inputs ------------------------------------------------------------------------------------
    def on_horizon(self, means: np.ndarray, stddevs: np.ndarray, first: float, period: float, now: float,
                   in_silence: bool = False) -> None:
        """A horizon (stream times; ``in_silence``: the model says the speaker is silent, so the stream
        rests); raises HorizonRejected/HorizonError naming the problem."""
        means, stddevs = validate_horizon(means, stddevs, first, period, now,
                                          self.clock.horizon_limits(self.horizon_limits))
        if self.horizon_matcher is not None:
            means, stddevs = self.horizon_matcher.match_horizon(means, stddevs)
        self.latest_horizon = (means, stddevs, first, period, bool(in_silence))
        if self.safe is not None:
            self.safe.update_horizon(*self.latest_horizon)
        self.supervisor.on_horizon(now)

    def on_emphasis_onset(self) -> bool:
        """A loud syllable begins now (:meth:`AnimationStream.emphasis_onset`); False when ignored (no stream
        yet, or the stream ignores it)."""
        return self.safe is not None and self.safe.emphasis_onset()

    def observe_start_pose(self, names: Sequence[str], positions: Sequence[float]) -> None:
        """Joint positions heard before the stream starts (non-finite ones are ignored)."""
        for name, position in zip(names, positions, strict=False):
            if math.isfinite(position):
                self.start_pose[name] = float(position)

    @property
    def has_start_pose(self) -> bool:
        return all(name in self.start_pose for name in self.joint_map.joint_names)

    # ---- the stream --------------------------------------------------------------------------------
    def _make_stream(self, start_time: float, positions: np.ndarray) -> AnimationStream:
        stream, self._prebuilt = self._prebuilt, None
        if stream is None:
            return AnimationStream(self.library, self.joint_map, self.limits, self.config, start_time, positions)
        stream.restart(start_time, positions)  # what a stream built here would be (AnimationStream.restart)
        return stream

    def start(self, now: float, epoch_ns: int) -> str:
        """Start the stream from the start pose (the rest pose for joints never heard); returns its source."""
        rest = self.joint_map.rest_pose
        q0 = np.array([self.start_pose.get(n, rest[j]) for j, n in enumerate(self.joint_map.joint_names)])
        self.safe = SafeStream(self._make_stream, self.limits, self.config.point_period, self.points_per_chunk,
                               self.clock.start_time(now, epoch_ns), q0, rest_speed_rad_s=self.rest_speed_rad_s)
        if self.latest_horizon is not None:
            self.safe.update_horizon(*self.latest_horizon)
        return "joint_states" if self.start_pose else "the rest pose (no joint_states)"

    def tick(self, now: float) -> Chunk | None:
        """The chunk to send at ``now`` (None: nothing due, or no point passed the limits check)."""
        safe = self.safe
        assert safe is not None, "tick before start"
        safe.set_mode(self.supervisor.update(now), now)
        if safe.recover_if_stalled(now):
            self.warn("stall", "stream period missed by more than lookahead_s: the robot followed the last "
                      "message's braking tail; re-planning from there", now)
        else:
            event = self.closed_loop.update(safe, now)
            if isinstance(event, Replan):
                self.warn("replan", f"arm {event.off_rad:.3f} rad off the commanded motion at "
                          f"{self.joint_map.joint_names[event.joint]!r}: re-planning from the measured state", now)
            elif isinstance(event, ReceiverSilence) and not event.resumed:
                self.warn("receiver_silence", f"no joint_states for {event.silent_s:.3f} s (the receiver may have "
                          "stopped executing): holding where it is without new motion until they return", now)
            elif isinstance(event, ReceiverSilence):
                how = ("the arm is off the hold, re-planning from the measured state" if event.from_measured
                       else "the motion resumes")
                self.warn("receiver_silence", f"joint_states back after {event.silent_s:.3f} s: {how}", now)
        rejected = safe.rejected_points
        if self.clock.catches_up:
            chunk = safe.catch_up_chunk(now, self.clock.lookahead_s())
        else:
            chunk = safe.next_chunk(now)
        if safe.rejected_points > rejected:
            self.warn("limits", "points withheld (they would violate a limit): " + "; ".join(safe.last_problems[:3]),
                      now)
        return chunk

    def after_send(self, now: float) -> None:
        """Real time: plan and verify the next period's points now, so the next tick only sends them."""
        if self.safe is not None and not self.clock.catches_up:
            self.safe.prepare(now)

    def summary(self) -> str:
        safe = self.safe
        if safe is None:
            return "the stream never started"
        return (f"{safe.rejected_points} points withheld by the limits check; {safe.stalls} stalls longer than the "
                f"look-ahead; {self.closed_loop.replans} re-plans from the measured state "
                f"({self.closed_loop.stale_checks} checks without a fresh joint state); "
                f"{self.closed_loop.silent_holds} holds while joint_states were silent")
