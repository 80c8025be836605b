"""The parameters of the ``motion_planner`` node: its table (``motion_planner --help`` prints it; each is
documented with its reasons in ``config/motion_planner.yaml``), the checks across rows, and the library
and limits they select."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gesture_motion.joint_limits import load_joint_limits
from gesture_motion.limits import JointLimitArrays, LimitsError
from gesture_ros.parameters import Param, ParameterError, ParameterTable
from motion_planner.closed_loop import ClosedLoop
from motion_planner.joint_map import JointMap, JointMapError
from motion_planner.planner import PlannerConfig
from motion_planner.scale_matching import MATCHING_MODES, ScaleMatchingError, check_scale
from motion_planner.segment_library import LibraryFormatError, SegmentLibrary
from motion_planner.stream_clock import Mode, StreamClock
from motion_planner.stream_session import StreamSession, Warn
from motion_planner.trajectory_stream import HorizonLimits
from motion_planner.watchdog import SafetySupervisor, read_latched_estop

#: what stops the node at start with one line naming the file or parameter (exit status 2)
STARTUP_ERRORS: tuple[type[Exception], ...] = (JointMapError, LimitsError, LibraryFormatError, FileNotFoundError,
                                               ScaleMatchingError)

def _check(p: Mapping[str, Any]) -> None:
    """Checks across parameters and of files (at start and on every set)."""
    if p["lookahead_s"] < 1.0 / p["stream_rate_hz"]:
        raise ParameterError(f"parameter 'lookahead_s': expected at least one stream period "
                             f"({1.0 / p['stream_rate_hz']:.4g} s), got {p['lookahead_s']!r}")
    for name in ("library_path", "urdf_path", "limits_path", "model_path"):
        if p[name] and not Path(p[name]).is_file():
            raise ParameterError(f"parameter '{name}': file {p[name]!r} does not exist")
    if p["library_bvh_dir"] and not Path(p["library_bvh_dir"]).is_dir():
        raise ParameterError(f"parameter 'library_bvh_dir': folder {p['library_bvh_dir']!r} does not exist")
    latest = p["lookahead_s"] - 1.0 / p["stream_rate_hz"]
    if p["joint_states_timeout_s"] > latest + 1e-9:
        raise ParameterError(f"parameter 'joint_states_timeout_s': expected at most lookahead_s minus one stream "
                             f"period ({latest:.4g} s; 0 for the default), got {p['joint_states_timeout_s']!r}: the "
                             "hold must come while a receiver that stopped hearing the planner runs the last message's "
                             "plan")
    if p["limits_path"] and not p["urdf_path"]:
        raise ParameterError("parameter 'limits_path': set, but 'urdf_path' is empty (they describe one robot)")


_POSITIVE = (1e-3, 1e6)
#: the speech behaviour's defaults are PlannerConfig's (one place)
_BEHAVIOUR = PlannerConfig()
#: every parameter, documented once more with its reasons in config/motion_planner.yaml
PARAMETERS = ParameterTable(
    Param("library_path", str, "", ".npz motion library; empty: library_bvh_dir, else the synthetic default"),
    Param("library_bvh_dir", str, "", "build the library at start from every *.bvh in this folder"),
    Param("library_skeleton", str, "", "skeleton map of those BVH files (name or YAML); empty: detect per file"),
    Param("model_path", str, "", "the gesture model file: its parameter distribution is compared with the library's "
          "at start; empty: no check"),
    Param("horizon_scale_matching", str, "off", "\"quantile\": map horizons onto the library's parameter scale "
          "(needs model_path)", choices=MATCHING_MODES),
    Param("joint_map", str, "character", "\"character\", \"arm6\" or a joint-map YAML path"),
    Param("urdf_path", str, "", "target robot URDF whose limits every point respects; empty: the joint map's"),
    Param("limits_path", str, "", "acceleration-limit YAML beside urdf_path"),
    Param("output_mode", str, "topic", "JointTrajectory on a topic, or FollowJointTrajectory goals",
          choices=("topic", "action")),
    Param("stream_rate_hz", float, 100.0, "messages per second (points 1/rate apart)", unit="Hz",
          range=(50.0, 1000.0)),
    Param("lookahead_s", float, 0.1, "plan carried by each message before its braking tail", unit="s",
          range=_POSITIVE),
    Param("watchdog_timeout_s", float, 0.5, "no horizon this long (after the first): brake and hold", unit="s",
          range=_POSITIVE),
    Param("watchdog_hold_s", float, 2.0, "held this long without a horizon: to the rest pose", unit="s",
          range=_POSITIVE),
    Param("rest_speed_rad_s", float, 0.3, "per-joint speed toward the rest pose", unit="rad/s", range=_POSITIVE),
    Param("initial_state_timeout_s", float, 1.0, "wait this long for joint_states before starting from the rest "
          "pose", unit="s", range=(0.0, 1e6)),
    Param("horizon_max_age_s", float, 2.0, "drop horizons that ended longer ago", unit="s", range=_POSITIVE),
    Param("horizon_max_lead_s", float, 2.0, "drop horizons that start further ahead", unit="s", range=_POSITIVE),
    Param("idle_mode", str, "low_energy", "before the first horizon and when it ran out: calm segments or rest",
          choices=("low_energy", "rest")),
    Param("smoothness_weight", float, 1.0, "weight of the successor (smoothness) cost, section 7.2",
          range=(0.0, 1e6)),
    Param("parameter_weight", float, 1.0, "weight of the parameter cost, section 7.2", range=(0.0, 1e6)),
    Param("stochastic", bool, False, "section 8.1's stochastic selection among the best candidates"),
    Param("silence_hold_s", float, _BEHAVIOUR.silence_hold_s, "in silence: hold the pose this long (a short pause "
          "is a held pose), then settle to the rest pose", unit="s", range=(0.0, 10.0)),
    Param("silence_settle_s", float, _BEHAVIOUR.silence_settle_s, "in silence: the settle to the rest pose takes "
          "this long (minimum-jerk, all joints together)", unit="s", range=(0.05, 10.0)),
    Param("silence_rest_speed_rad_s", float, _BEHAVIOUR.silence_rest_speed_rad_s, "in silence: no joint faster "
          "than this on the settle (and never beyond the URDF limits)", unit="rad/s", range=(0.01, 100.0)),
    Param("emphasis_threshold", float, _BEHAVIOUR.emphasis_threshold or 0.0, "a rise of the predicted log "
          "velocity by this many library standard deviations makes a stroke; 0: strokes only at segment ends "
          "(the report)", range=(0.0, 100.0)),
    Param("recent_window", int, _BEHAVIOUR.recent_window, "the last this many segments played are avoided; 0: the "
          "report's selector", range=(0, 1000)),
    Param("recent_weight", float, _BEHAVIOUR.recent_weight, "extra cost of a near-copy of a recent segment",
          range=(0.0, 1e6)),
    Param("stroke_weight", float, _BEHAVIOUR.stroke_weight, "weight of the stroke-timing cost on an emphasis",
          range=(0.0, 1e6)),
    Param("stroke_rise_s", float, _BEHAVIOUR.stroke_rise_s, "an emphasis onset enters the next segment this long "
          "before its stroke", unit="s", range=(0.0, 10.0)),
    Param("stroke_hold_s", float, _BEHAVIOUR.stroke_hold_s, "segments starting this soon after an onset's stroke "
          "(the next onset's too) have no faster stroke than it", unit="s", range=(0.0, 60.0)),
    Param("stroke_after_s", float, _BEHAVIOUR.stroke_after_s, "an onset's stroke segment has this much of itself "
          "after its stroke", unit="s", range=(0.0, 10.0)),
    Param("stroke_calm_floor", float, _BEHAVIOUR.stroke_calm_floor, "the next onset's beat in a beat's hold is no "
          "faster than it, down to this rank among the library's strokes (1: off)", range=(0.0, 1.0)),
    Param("seed", int, 0, "seed of the stochastic selection", range=(0, 2**31 - 1)),
    Param("velocity_scale", float, 0.9, "plan with the velocity limits x this", range=(0.01, 1.0)),
    Param("acceleration_scale", float, 0.8, "plan with the acceleration limits x this", range=(0.01, 1.0)),
    Param("warn_interval_s", float, 5.0, "at most one warning per kind per interval", unit="s", range=_POSITIVE,
          read_only=False),
    Param("publish_timing", bool, False, "publish ~/timing for bench/bench_planner_node.py"),
    Param("start_held_s", float, 1.0, "hold still at start until the e-stop state is heard, at most this long",
          unit="s", range=(0.0, 1e6)),
    Param("start_held_max_s", float, 10.0, "hold at start at most this long while an e-stop publisher is in the "
          "graph but not heard yet", unit="s", range=(0.0, 1e6)),
    Param("require_estop_release", bool, False, "hold at start until an explicit e-stop false (real arms)"),
    Param("estop_state_path", str, "", "file that keeps a latched e-stop across restarts; empty: not kept"),
    Param("deadman_timeout_s", float, 0.0, "> 0: a true std_msgs/Bool on 'deadman' must arrive this often, else "
          "brake", unit="s", range=(0.0, 1e6)),
    Param("replan_tolerance_rad", float, 0.1, "closed loop: re-plan from joint_states when the arm is this far "
          "off; 0: off", unit="rad", range=(0.0, 10.0)),
    Param("replan_lag_s", float, 0.1, "a measured pose matching the plan this long ago is on the plan", unit="s",
          range=(0.0, 10.0)),
    Param("joint_states_timeout_s", float, 0.0, "closed loop, real time: joint_states older than this hold the arm "
          "without new motion until fresh ones return; 0: half of lookahead_s; at most lookahead_s minus one stream "
          "period", unit="s", range=(0.0, 10.0)),
    Param("lockstep", bool, False, "lockstep replay (gesture-bag-lockstep, with use_sim_time): tick every lookahead_s "
          "of ROS time, horizons applied at the next tick, no wall-clock rate or start-up timeout"),
    checks=[_check],
)


def load_library(p: Mapping[str, Any]) -> SegmentLibrary:
    if p["library_path"]:
        return SegmentLibrary.load(p["library_path"])
    if p["library_bvh_dir"]:
        files = sorted(Path(p["library_bvh_dir"]).glob("*.bvh"))
        if not files:
            raise ParameterError(f"parameter 'library_bvh_dir': expected *.bvh files in {p['library_bvh_dir']!r}, "
                             "found none")
        from motion_planner.corpus_library import build_corpus_library

        # retargeted onto the character when it is the target (the joint map then reads the character's angles)
        return build_corpus_library(files, skeleton=p["library_skeleton"] or None,
                                    retarget=p["joint_map"] == "character")
    from motion_planner.default_library import load_default_library

    return load_default_library()


def load_limits(p: Mapping[str, Any], joint_map: JointMap) -> JointLimitArrays:
    if not p["urdf_path"]:
        return joint_map.limits
    table = load_joint_limits(p["urdf_path"], p["limits_path"] or None)
    return JointLimitArrays.from_joint_limits(table, joint_map.joint_names)


def planner_config(p: Mapping[str, Any]) -> PlannerConfig:
    return PlannerConfig(
        point_period=1.0 / float(p["stream_rate_hz"]), idle_mode=p["idle_mode"],
        smoothness_weight=float(p["smoothness_weight"]), parameter_weight=float(p["parameter_weight"]),
        stochastic=bool(p["stochastic"]), seed=int(p["seed"]), velocity_scale=float(p["velocity_scale"]),
        acceleration_scale=float(p["acceleration_scale"]), idle_speed_rad_s=float(p["rest_speed_rad_s"]),
        silence_hold_s=float(p["silence_hold_s"]), silence_settle_s=float(p["silence_settle_s"]),
        silence_rest_speed_rad_s=float(p["silence_rest_speed_rad_s"]),
        emphasis_threshold=float(p["emphasis_threshold"]) or None, recent_window=int(p["recent_window"]),
        recent_weight=float(p["recent_weight"]), stroke_weight=float(p["stroke_weight"]),
        stroke_rise_s=float(p["stroke_rise_s"]), stroke_hold_s=float(p["stroke_hold_s"]),
        stroke_after_s=float(p["stroke_after_s"]), stroke_calm_floor=float(p["stroke_calm_floor"]))


def estop_state_path(p: Mapping[str, Any]) -> str:
    """``estop_state_path`` with "~" and $VARS expanded (a real arm's config keeps the state under ~/.ros)."""
    return os.path.expandvars(os.path.expanduser(str(p["estop_state_path"])))


def safety_supervisor(p: Mapping[str, Any]) -> SafetySupervisor:
    """The supervisor the parameters describe, latched if the e-stop state file says so."""
    path = estop_state_path(p)
    try:
        latched = read_latched_estop(path) if path else False
    except ValueError as error:
        raise ParameterError(f"parameter 'estop_state_path': {error}") from None
    return SafetySupervisor(
        float(p["watchdog_timeout_s"]), float(p["watchdog_hold_s"]), start_held_s=float(p["start_held_s"]),
        require_release=bool(p["require_estop_release"]), deadman_timeout_s=float(p["deadman_timeout_s"]),
        estop_latched=latched, start_held_max_s=float(p["start_held_max_s"]))


def silence_timeout(p: Mapping[str, Any], mode: Mode) -> float | None:
    """Joint states older than this (s) hold the stream (:mod:`motion_planner.closed_loop`):
    ``joint_states_timeout_s``, by default half of lookahead_s (at least one period) -- the hold must begin
    while a receiver that stopped hearing the planner still runs the last message's plan (lookahead_s long),
    so that the hold brakes where that message's tail does; the half leaves room for the planner's own late
    ticks and for joint states in bursts (a hold that was not needed only slows the arm). Real time only: under
    use_sim_time the receiver is the simulator on the replay's clock, and a hold decided by wall-clock load
    would make a lockstep replay's output depend on more than the bag."""
    if mode != "ros":
        return None
    period_s = 1.0 / float(p["stream_rate_hz"])
    return float(p["joint_states_timeout_s"]) or max(float(p["lookahead_s"]) / 2, period_s)


def stream_session(p: Mapping[str, Any], library: SegmentLibrary, joint_map: JointMap, use_sim_time: bool,
                   warn: Warn) -> StreamSession:
    """The node's stream session as the parameters describe it (pacing: lockstep, sim time or real time)."""
    config = planner_config(p)
    period_s, lookahead_s = config.point_period, float(p["lookahead_s"])
    if p["lockstep"] and not use_sim_time:
        raise ParameterError("parameter 'lockstep': needs use_sim_time:=true (it ticks on the replay's ROS time)")
    mode: Mode = "lockstep" if p["lockstep"] else "sim" if use_sim_time else "ros"
    # model and library on one scale: warn at start when they do not overlap, match horizons when asked
    scale = check_scale(library, p["model_path"], p["horizon_scale_matching"])
    if scale.warnings or scale.matcher is not None:
        warn("model_library_scale", "; ".join(scale.warnings + scale.info), 0.0)
    return StreamSession(
        library, joint_map, load_limits(p, joint_map), config, round(lookahead_s / period_s) + 1,
        safety_supervisor(p), ClosedLoop(float(p["replan_tolerance_rad"]), float(p["replan_lag_s"]), period_s,
                                         silence_timeout(p, mode)),
        StreamClock(mode, period_s, lookahead_s),
        HorizonLimits(float(p["horizon_max_age_s"]), float(p["horizon_max_lead_s"])), float(p["rest_speed_rad_s"]),
        warn, horizon_matcher=scale.matcher)
