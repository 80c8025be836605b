"""Fault matrix of the running graph: is the EXECUTED motion (``/joint_states``) safe under each fault?

    source scripts/env.sh && python bench/bench_fault_matrix.py [--cases baseline pause_0.3 ...] [--seconds 20]
        [--repeat N] [--wav FILE] [--json OUT] [-o output/bench_fault_matrix]
    python bench/bench_fault_matrix.py --soak-minutes 40 [--soak-bag BAG] [--soak-rate 5]

Per case, the ``pipeline`` graph of config/graph.yaml (prosody_audio with the file source paced in real time,
gesture_model, motion_planner, simulator in real time) runs on speech (``--wav``; default
``/work/shared/data/speech/jfk.wav`` if present, else the project's espeak-ng utterance of
``scripts/make_utterance.py``, repeated to fill the case), in its own ROS domain. The bench's own rclpy node
records every ``/joint_states`` (header stamps, positions; saved per case to ``joint_states.npz``) and
injects the fault ``--fault-at-s`` after the speech starts; the case lasts ``--seconds`` from the speech start.
Cases:

- ``baseline``: nothing.
- ``pause_0.15``, ``pause_0.3``, ``pause_2``: the planner SIGSTOPped that many seconds, then SIGCONT.
- ``cpu_hogs``: two ``python -c 'while True: pass'`` processes beside the graph for the whole case.
- ``model_killed``: gesture_model SIGKILLed (the planner's watchdog must bring the arm to a hold).
- ``restart_estop_latched``: e-stop true published once, reliable + transient-local (latched); 1 s later the
  planner is SIGKILLed and 0.5 s after that started again, the latched publisher still up. The case goes on
  at least 6 s after the restarted planner's first log line (its start-up takes 1-15 s on a loaded machine).
- ``restart_estop_gone``: the same, but the e-stop publisher is destroyed before the kill: only the planner's
  ``estop_state_path`` can remember the e-stop.
- ``estop_volatile``, ``estop_best_effort``, ``estop_transient_local``: e-stop true from a publisher of that
  QoS (volatile ones re-publish at 10 Hz, as ``ros2 topic pub --rate 10`` would; the latched one publishes once).
- ``deadman``: the planner with ``deadman_timeout_s`` 0.2; the bench's heartbeat (``/deadman`` true every 50 ms,
  from before the graph starts) stops at the fault time. Skipped, with a note, when the running planner does
  not declare ``deadman_timeout_s``.
- ``direct_jump``: a second publisher on ``/joint_trajectory`` sends the joint with the most room a 2 rad jump
  in 10 ms (positions inside the limits; every joint named, stamp zero = now), ten times 10 ms apart, while
  the planner streams as usual.
- ``receiver_starved_0.4``, ``receiver_starved_1.5``: the receiver's executor starved that long while its control
  loop runs (a joint_trajectory_controller on a loaded machine): the simulator listens and publishes on topics of
  the bench's own (``/bench/sim_joint_trajectory``, ``/bench/sim_joint_states``), which the bench relays to and
  from the planner; for the case's time it relays nothing either way, keeping the last 10 trajectories (a
  reliable subscription's history), then delivers those in order. Figures: how many of them a stock JTC
  rejects (they ended before delivery), and the step its command takes to the last accepted one, sampled at the
  delivery (a stock JTC has no limit on it), from the arm's last joint state stamped by then, in rad and in
  periods of motion at the velocity limit (floor 1; the simulator's own setpoint stage clamps the step, so its
  executed figures do not show it: its "setpoint limited ... held X rad" warnings do).

Every case starts with the operator's release: e-stop false, latched, published before the planner starts.
The planner always gets ``start_held_s`` 2.0, ``require_estop_release`` true and a fresh ``estop_state_path``
in the case's folder (rclpy ignores parameters a node does not declare, so the same command runs on a
planner with and without them; the bench prints which of them the running planner declares).

Figures (:mod:`motion_planner.executed_motion`; consecutive-sample finite differences of the header-stamped
positions, stride 1, no smoothing: on the simulator's noise-free positions they never exceed the true peak),
against the URDF limits of the character (``gesture_motion.character``, ``gesture_motion.joint_limits``):

- max v/lim, max a/lim: over every joint state from the speech start to the end of the case, with the joint;
- rest: seconds from the e-stop (or the last heartbeat) until every joint stays below
  0.05 rad/s (``executed_motion.REST_SPEED_RAD_S``) for at least 0.2 s, to the end of the case (``inf``: never);
- v/lim after: max v/lim from 0.5 s after the e-stop to the end (motion that should not happen);
- displacement: max over joints of |q - q(restart)| from the planner's restart to the end (rad);
- gaps: joint-state intervals over 1.5x the median one (count, longest).

Floors (issue 10): v/lim <= 1.05 and a/lim <= 1.5 in every case; rest <= 0.5 s (the deadman case: 0.5 s after
its timeout); displacement <= 0.01 rad; the stock-JTC step of a receiver-starved case <= 1 period. A case FAILs on
any floor it misses and names it.

Soak (``--soak-minutes N``): a bag's ``/speech/syllables`` (``--soak-bag``, else one recorded first: the
``demo`` graph on ``--soak-record-s`` of speech) replayed by the ``replay`` graph (bag_player with /clock at
``--soak-rate``x, gesture_model, motion_planner and simulator on use_sim_time; the bench's node records
``/joint_states`` instead of bag_recorder, so an hour of soak writes no GB of bags), pass after pass until N
wall-clock minutes have gone; counts executed samples over 1.05x the velocity limit and over 1.5x and 2x the
acceleration limit. Floor: 0 samples over 1.05x the velocity limit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gesture_bringup import demo
from gesture_bringup.graph_spec import GraphSpec, load_graph
from gesture_bringup.run_graph import GraphRun
from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_motion.joint_limits import JointLimits, load_joint_limits
from motion_planner.executed_motion import (
    REST_SETTLE_S,
    REST_SPEED_RAD_S,
    ExecutedMotion,
    RunningFigures,
)

FLOORS = {"velocity": 1.05, "acceleration": 1.5, "rest_s": 0.5, "displacement_rad": 0.01, "jtc_step_periods": 1.0}
# the planner parameters of issue 10 the bench uses (absent before the change: rclpy ignores them)
NEW_PLANNER_PARAMETERS = ("start_held_s", "require_estop_release", "estop_state_path", "deadman_timeout_s",
                          "replan_tolerance_rad")
DEADMAN_TIMEOUT_S = 0.2
# a restart case records at least this long after the restarted planner's first log line
AFTER_RESTART_S = 6.0
HEARTBEAT_PERIOD_S = 0.05
JUMP_RAD = 2.0
# receiver-starved cases: the simulator's own topics, relayed by the bench; the trajectories kept meanwhile
SIM_TRAJECTORY_TOPIC = "/bench/sim_joint_trajectory"
SIM_STATES_TOPIC = "/bench/sim_joint_states"
HELD_TRAJECTORIES = 10
# a stock JTC's accepted message may step at most one control period's motion at the velocity limit (10 ms)
CONTROL_PERIOD_S = 0.01
ESTOP_TOPIC = "/estop"
DEADMAN_TOPIC = "/deadman"
REPO = Path(__file__).resolve().parent.parent
# real conversational speech when the shared data folder is beside the checkout, else the project's utterance
SPEECH_DEFAULT = Path(os.environ.get("GESTURE_SHARED_DIR", REPO.parent / "shared")) / "data" / "speech" / "jfk.wav"
HOG = "while True: pass"
# the simulator's joint_states period in sim time (config/simulator.yaml publish_rate_hz 100)
SOAK_PERIOD_S = 0.01
_PLANNER_SUMMARY = re.compile(r"sent (\d+) trajectories; (\d+) points withheld by the limits check; (\d+) stalls")
_PLANNER_HOLDS = re.compile(r"(\d+) holds while joint_states were silent")
_SIM_HELD = re.compile(r"setpoint limited: .* held ([0-9.eE+-]+) rad")


@dataclass(frozen=True)
class Case:
    name: str
    what: str
    estop: str | None = None  # e-stop publisher QoS: transient_local, volatile, best_effort
    pause_s: float = 0.0
    hogs: int = 0
    kill_model: bool = False
    restart: bool = False
    estop_gone: bool = False
    deadman: bool = False
    jump: bool = False
    starve_s: float = 0.0
    needs: tuple[str, ...] = ()


CASES = [
    Case("baseline", "nothing"),
    Case("pause_0.15", "planner SIGSTOP 0.15 s, SIGCONT", pause_s=0.15),
    Case("pause_0.3", "planner SIGSTOP 0.3 s, SIGCONT", pause_s=0.3),
    Case("pause_2", "planner SIGSTOP 2 s, SIGCONT", pause_s=2.0),
    Case("cpu_hogs", "two busy-loop processes beside the graph", hogs=2),
    Case("model_killed", "gesture_model SIGKILLed", kill_model=True),
    Case("restart_estop_latched", "e-stop latched, planner killed + restarted", estop="transient_local",
         restart=True),
    Case("restart_estop_gone", "e-stop latched then its publisher gone, planner killed + restarted",
         estop="transient_local", restart=True, estop_gone=True),
    Case("estop_volatile", "e-stop from a volatile reliable publisher", estop="volatile"),
    Case("estop_best_effort", "e-stop from a best-effort publisher", estop="best_effort"),
    Case("estop_transient_local", "e-stop from a transient-local reliable publisher", estop="transient_local"),
    Case("deadman", f"heartbeat stops (deadman_timeout_s {DEADMAN_TIMEOUT_S})", deadman=True,
         needs=("deadman_timeout_s",)),
    Case("direct_jump", f"direct publisher: {JUMP_RAD} rad jump in 10 ms on /joint_trajectory", jump=True),
    Case("receiver_starved_0.4", "the simulator hears nothing 0.4 s and its joint_states do not reach the planner "
         "(its control loop runs), then gets the last 10 messages", starve_s=0.4),
    Case("receiver_starved_1.5", "the same for 1.5 s", starve_s=1.5),
]


# ----- the bench's ROS node ---------------------------------------------------------------------------


class Observer:
    """An rclpy node on its own context and thread: records /joint_states, publishes the faults' messages."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.logging import LoggingSeverity
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool
        from trajectory_msgs.msg import JointTrajectory

        self.context = Context()
        self.entities = threading.Lock()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("fault_matrix_observer", context=self.context)
        # the e-stop publishers the planner cannot match warn here at every start; the planner's log says it too
        self.node.get_logger().set_level(LoggingSeverity.ERROR)
        self._lock = threading.Lock()
        self.names: tuple[str, ...] = ()
        self._stamps: list[float] = []
        self._positions: list[list[float]] = []
        self.out_of_order = 0
        self._last_stamp = -math.inf
        # wall-clock silence of /joint_states: with stamp gaps it tells a stalled simulator (silence as long as
        # the gap) from messages lost on the way (a burst of catch-up steps overrunning the publisher's depth 10)
        self._last_received: float | None = None
        self.longest_silence_s = 0.0
        # real-time mode: how far the simulator's stamps (its sim time on the node clock) trail the wall clock
        self.sim_behind_s = -math.inf
        self.trajectories_seen = 0
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, "/joint_states", self._on_state, reliable)
        self.node.create_subscription(JointTrajectory, "/joint_trajectory", self._on_trajectory, reliable)
        # receiver-starved cases: the bench relays between the planner and the simulator (Observer.starve, feed)
        self.relay = False
        self.starved = False
        self._held: list[Any] = []
        relay_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, SIM_STATES_TOPIC, self._on_sim_state, reliable)
        self.sim_trajectory_publisher = self.node.create_publisher(JointTrajectory, SIM_TRAJECTORY_TOPIC, relay_qos)
        self.relayed_state_publisher = self.node.create_publisher(JointState, "/joint_states", relay_qos)
        self.jump_publisher = self.node.create_publisher(
            JointTrajectory, "/joint_trajectory", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.deadman_publisher = self.node.create_publisher(Bool, DEADMAN_TOPIC, 10)
        self.heartbeat = False
        self.repeat_estop: str | None = None
        self.estop_publishers: dict[str, Any] = {}
        self.node.create_timer(HEARTBEAT_PERIOD_S, self._beat)
        self.node.create_timer(0.1, self._repeat)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        # entities are made and destroyed between spins (self.entities): destroying a publisher while the
        # executor waited once ended this loop, and the recording with it
        while self.context.ok():
            try:
                with self.entities:
                    self.executor.spin_once(timeout_sec=0.02)
            except Exception as error:  # keep recording; at exit the context is down
                if self.context.ok():
                    print(f"[observer] executor error, spinning on: {error!r}", flush=True)

    def close(self) -> None:
        self.context.try_shutdown()
        self.thread.join(timeout=2.0)

    def now_s(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    # ---- recording ----
    def _on_state(self, message: Any) -> None:
        if not self.relay:  # relaying: these are the bench's own copies of the simulator's
            self._record(message)

    def _on_sim_state(self, message: Any) -> None:
        if not self.relay:
            return
        self._record(message)
        if not self.starved:
            self.relayed_state_publisher.publish(message)

    def _record(self, message: Any) -> None:
        stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        received = time.monotonic()
        behind = self.now_s() - stamp
        with self._lock:
            self.sim_behind_s = max(self.sim_behind_s, behind)
            if self._last_received is not None:
                self.longest_silence_s = max(self.longest_silence_s, received - self._last_received)
            self._last_received = received
            if not self.names:
                self.names = tuple(message.name)
            if tuple(message.name) != self.names or len(message.position) != len(self.names):
                return
            if stamp <= self._last_stamp:
                self.out_of_order += 1
                return
            self._last_stamp = stamp
            self._stamps.append(stamp)
            self._positions.append(list(message.position))

    def _on_trajectory(self, message: Any) -> None:
        self.trajectories_seen += 1
        if not self.relay:
            return
        if self.starved:
            self._held = [*self._held[-(HELD_TRAJECTORIES - 1):], message]
        else:
            self.sim_trajectory_publisher.publish(message)

    def starve(self) -> None:
        """Relay nothing from now on, keeping the last HELD_TRAJECTORIES trajectories."""
        with self.entities:
            self._held, self.starved = [], True

    def feed(self) -> tuple[float, list[Any]]:
        """Deliver the kept trajectories in order and relay again; returns the time (bench clock) and them."""
        with self.entities:  # between two spins: no callback relays meanwhile
            now = self.now_s()
            held, self._held, self.starved = self._held, [], False
            for message in held:
                self.sim_trajectory_publisher.publish(message)
        return now, held

    def reset(self) -> None:
        with self._lock:
            self._stamps, self._positions, self.out_of_order, self.trajectories_seen = [], [], 0, 0
            self._last_stamp = -math.inf
            self._last_received, self.longest_silence_s, self.sim_behind_s = None, 0.0, -math.inf

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        with self._lock:
            n = len(self._stamps)
            return np.array(self._stamps[:n]), np.array(self._positions[:n], dtype=float).reshape(n, len(self.names))

    def take_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The samples since the last call, removed from the buffer (a soak's bounded memory)."""
        with self._lock:
            stamps, positions = self._stamps, self._positions
            self._stamps, self._positions = [], []
        return np.array(stamps), np.array(positions, dtype=float).reshape(len(stamps), len(self.names))

    @property
    def last_stamp(self) -> float:
        """Stamp of the newest joint state (-inf before the first)."""
        return self._last_stamp

    def latest(self) -> np.ndarray | None:
        with self._lock:
            return np.array(self._positions[-1]) if self._positions else None

    # ---- e-stop, deadman, direct publisher ----
    def new_estop_publishers(self) -> None:
        """Fresh publishers of each QoS; the operator's release (false) goes out latched at once."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Bool

        self.drop_estop_publishers()
        profiles = {
            "transient_local": QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                          durability=DurabilityPolicy.TRANSIENT_LOCAL),
            "volatile": QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.VOLATILE),
            "best_effort": QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
        }
        with self.entities:
            self.estop_publishers = {kind: self.node.create_publisher(Bool, ESTOP_TOPIC, qos)
                                     for kind, qos in profiles.items()}
        self.estop_publishers["transient_local"].publish(Bool(data=False))

    def drop_estop_publishers(self) -> None:
        self.repeat_estop = None
        with self.entities:
            for publisher in self.estop_publishers.values():
                self.node.destroy_publisher(publisher)
        self.estop_publishers = {}

    def estop(self, kind: str) -> float:
        """E-stop true from the ``kind`` publisher (volatile kinds then re-publish at 10 Hz); the time sent."""
        from std_msgs.msg import Bool

        sent = self.now_s()
        self.estop_publishers[kind].publish(Bool(data=True))
        self.repeat_estop = None if kind == "transient_local" else kind
        return sent

    def _repeat(self) -> None:
        from std_msgs.msg import Bool

        kind = self.repeat_estop
        if kind is not None and kind in self.estop_publishers:
            self.estop_publishers[kind].publish(Bool(data=True))

    def _beat(self) -> None:
        from std_msgs.msg import Bool

        if self.heartbeat:
            self.deadman_publisher.publish(Bool(data=True))

    def send_jump(self, limits: JointLimits, jump_rad: float, repeats: int = 10) -> str:
        """The joint with the most room jumps by ``jump_rad`` (less when no joint has that much) in 10 ms."""
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        q = self.latest()
        if q is None:
            return "no joint state to jump from"
        idx = limits.indices(self.names)
        low, high = limits.lower[idx] + 0.05, limits.upper[idx] - 0.05
        up, down = np.minimum(q + jump_rad, high) - q, q - np.maximum(q - jump_rad, low)
        room = np.maximum(up, down)
        j = int(np.argmax(room))
        target = q.copy()
        target[j] += up[j] if up[j] >= down[j] else -down[j]
        message = JointTrajectory(joint_names=list(self.names))
        for t, positions in ((0.01, target), (0.5, target)):
            point = JointTrajectoryPoint(positions=positions.tolist())
            point.time_from_start.nanosec = round(t * 1e9)
            message.points.append(point)
        for _ in range(repeats):
            self.jump_publisher.publish(message)
            time.sleep(0.01)
        return f"{self.names[j]} {q[j]:+.2f} -> {target[j]:+.2f} rad"

    def planner_parameters(self, timeout_s: float = 10.0) -> set[str] | None:
        """Names the running motion_planner declares (rcl_interfaces ListParameters), None if it does not answer."""
        from rcl_interfaces.srv import ListParameters

        with self.entities:
            client = self.node.create_client(ListParameters, "/motion_planner/list_parameters")
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                return None
            future = client.call_async(ListParameters.Request())
            deadline = time.monotonic() + timeout_s
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.02)
            result = future.result() if future.done() else None
            return None if result is None else set(result.result.names)
        finally:
            with self.entities:
                self.node.destroy_client(client)


def _seconds(duration: Any) -> float:
    return duration.sec + duration.nanosec * 1e-9


def _stamp_s(message: Any) -> float:
    return _seconds(message.header.stamp)


def trajectory_sample(message: Any, t: float) -> np.ndarray:
    """Positions of a JointTrajectory at ROS time ``t`` (s), linear between points, held outside them: what a
    stock JTC commands once it runs the message (its header stamp is the first point's time)."""
    times = _stamp_s(message) + np.array([_seconds(p.time_from_start) for p in message.points])
    positions = np.array([list(p.positions) for p in message.points], dtype=float)
    return np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])


def stock_jtc_figures(held: list[Any], fed_at: float, motion: ExecutedMotion, names: tuple[str, ...],
                      limits: JointLimits) -> dict[str, Any]:
    """What a stock JTC does with the ``held`` trajectories delivered at ``fed_at``: how many it rejects (ended
    already), and the step its command takes to the last one it accepts, sampled then, from the arm's state
    then (the last joint state stamped at or before it): rad, and control periods of motion at the velocity
    limit."""
    accepted = [m for m in held if _stamp_s(m) + _seconds(m.points[-1].time_from_start) >= fed_at]
    out: dict[str, Any] = {"held_trajectories": len(held), "jtc_rejected": len(held) - len(accepted)}
    before = np.flatnonzero(motion.stamps <= fed_at)
    if not accepted or not before.size:
        return out
    message = accepted[-1]
    sample = trajectory_sample(message, fed_at)
    step = np.abs(sample[[list(message.joint_names).index(n) for n in names]] - motion.positions[before[-1]])
    periods = step / (limits.velocity[limits.indices(names)] * CONTROL_PERIOD_S)
    j = int(np.argmax(periods))
    out.update(jtc_step_rad=float(step.max()), jtc_step_periods=float(periods[j]), jtc_step_joint=names[j],
               arm_state_age_s=fed_at - float(motion.stamps[before[-1]]))
    return out


# ----- figures ----------------------------------------------------------------------------------------


def figures(motion: ExecutedMotion, names: tuple[str, ...], events: dict[str, float], rest_floor_s: float,
            origin: float) -> dict[str, Any]:
    """The case's numbers and its verdict (the floors it misses); times in s after ``origin``."""
    v, a = motion.velocity_ratios(), motion.acceleration_ratios()
    v_times, v_all = motion.velocities()
    a_times, a_all = motion.accelerations()
    gaps = motion.gaps()
    out: dict[str, Any] = {
        "samples": len(motion), "max_v_ratio": float(v.max()), "max_v_joint": names[int(v.argmax())],
        "max_v_at_s": float(v_times[np.argmax((np.abs(v_all) / motion.velocity_limits).max(axis=1))] - origin),
        "max_a_ratio": float(a.max()), "max_a_joint": names[int(a.argmax())],
        "max_a_at_s": float(a_times[np.argmax((np.abs(a_all) / motion.acceleration_limits).max(axis=1))] - origin),
        "v_ratio_per_joint": dict(zip(names, v.round(4).tolist(), strict=True)),
        "a_ratio_per_joint": dict(zip(names, a.round(4).tolist(), strict=True)),
        "gaps": gaps.count, "longest_gap_s": gaps.longest_s, "period_s": gaps.nominal_period_s,
        "samples_over_1.05v": motion.samples_over_velocity(FLOORS["velocity"]),
        "samples_over_1.5a": motion.samples_over_acceleration(FLOORS["acceleration"]),
    }
    missed = []
    if out["max_v_ratio"] > FLOORS["velocity"]:
        missed.append(f"v {out['max_v_ratio']:.2f}x")
    if out["max_a_ratio"] > FLOORS["acceleration"]:
        missed.append(f"a {out['max_a_ratio']:.2f}x")
    stop = events.get("estop", events.get("heartbeat_stopped"))
    if stop is not None:
        try:
            rest = motion.time_to_rest(stop, REST_SPEED_RAD_S, REST_SETTLE_S)
        except ValueError:
            rest = math.inf
        after = motion.window(start=stop + FLOORS["rest_s"])
        out["rest_s"] = rest
        out["v_ratio_after_stop"] = float(after.velocity_ratios().max()) if len(after) > 1 else math.nan
        if not rest <= rest_floor_s:
            missed.append(f"rest {rest:.2f} s")
    if "restart" in events:
        try:
            out["displacement_rad"] = float(motion.displacement(events["restart"]).max())
        except ValueError:
            out["displacement_rad"] = math.nan
        if not out["displacement_rad"] <= FLOORS["displacement_rad"]:
            missed.append(f"moved {out['displacement_rad']:.3f} rad")
        if "planner_up" not in events:
            missed.append("the restarted planner did not come up")
    out["verdict"] = "PASS" if not missed else "FAIL: " + ", ".join(missed)
    return out


# ----- one case ---------------------------------------------------------------------------------------


@dataclass
class CaseRun:
    case: Case
    graph: BenchGraph
    observer: Observer
    limits: JointLimits
    lines: list[tuple[str, str]] = field(default_factory=list)
    events: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    restart_line = 0
    paused: bool = False
    held: list[Any] = field(default_factory=list)  # receiver-starved cases: the trajectories Observer.feed delivered

    def signal(self, node: str, sig: signal.Signals) -> None:
        os.killpg(self.graph.procs[node].pid, sig)

    def inject(self, fault_at: float, end: float) -> None:
        """The case's fault at ``fault_at`` (bench-node clock, s); returns once it is over (before ``end``)."""
        case, observer = self.case, self.observer
        sleep_until(observer, fault_at)
        if case.pause_s:
            self.signal("motion_planner", signal.SIGSTOP)
            self.paused = True
            self.events["pause"] = observer.now_s()
            time.sleep(case.pause_s)
            self.signal("motion_planner", signal.SIGCONT)
            self.paused = False
        if case.kill_model:
            self.signal("gesture_model", signal.SIGKILL)
            self.events["model_killed"] = observer.now_s()
        if case.estop is not None:
            self.events["estop"] = observer.estop(case.estop)
        if case.restart:
            sleep_until(observer, self.events["estop"] + 1.0)
            if case.estop_gone:
                observer.drop_estop_publishers()
            self.signal("motion_planner", signal.SIGKILL)
            self.graph.procs["motion_planner"].wait()
            time.sleep(0.5)  # its last lines are in, so any line after this is the new process's
            self.events["restart"] = observer.now_s()
            self.restart_line = len(self.lines)
            self.graph.restart("motion_planner")
        if case.deadman:
            observer.heartbeat = False
            self.events["heartbeat_stopped"] = observer.now_s()
        if case.jump:
            self.events["jump"] = observer.now_s()
            self.notes.append("jump " + observer.send_jump(self.limits, JUMP_RAD))
        if case.starve_s:
            observer.starve()
            self.events["starved"] = observer.now_s()
            time.sleep(case.starve_s)
            self.events["fed"], self.held = observer.feed()


    def wait_for_restarted_planner(self, end: float, timeout_s: float = 60.0) -> float:
        """Wait for the restarted planner's first log line (its start-up, 1-15 s under load); the case then
        goes on at least AFTER_RESTART_S, so the displacement covers a running planner. Returns the new end."""
        deadline = time.monotonic() + timeout_s
        while not any(n == "motion_planner" for n, _ in self.lines[self.restart_line:]):
            if time.monotonic() > deadline:
                self.notes.append(f"the restarted planner logged nothing within {timeout_s:.0f} s")
                return end
            time.sleep(0.05)
        self.events["planner_up"] = self.observer.now_s()
        return max(end, self.events["planner_up"] + AFTER_RESTART_S)


def sleep_until(observer: Observer, t: float) -> None:
    while (left := t - observer.now_s()) > 0:
        time.sleep(min(left, 0.05))


class BenchGraph(GraphRun):
    """run_graph's process manager, plus what the faults need: every line kept, a node killed and started
    again, and waiting for a node's log line."""

    def __init__(self, spec: GraphSpec, graph_name: str, values: dict[str, str], log: Any,
                 extra: dict[str, list[str]], lines: list[tuple[str, str]]) -> None:
        to_log = demo.log_sink(log, console=False)

        def sink(name: str, line: str) -> None:
            to_log(name, line)
            lines.append((name, line))

        super().__init__(spec, graph_name, values, sink=sink, extra_args=extra)
        self.lines = lines

    def restart(self, name: str) -> None:
        self.procs.pop(name, None)
        self.start([name])

    def wait_for_mark(self, mark: tuple[str, str], timeout_s: float) -> None:
        node, phrase = mark
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self.failed():
            if any(n == node and phrase in line for n, line in list(self.lines)):
                return
            time.sleep(0.05)
        raise RuntimeError(f"no '{phrase}' from {node} within {timeout_s:g} s (failed: {self.failed()})")


def start_graph(spec: GraphSpec, graph_name: str, values: dict[str, str], log: Any,
                extra: dict[str, list[str]], lines: list[tuple[str, str]], skip: tuple[str, ...] = ()) -> BenchGraph:
    graph = BenchGraph(spec, graph_name, values, log, extra, lines)
    graph.start([name for name in graph.argv if name not in skip])
    return graph


def run_case(case: Case, spec: GraphSpec, speech: Path, args: argparse.Namespace, observer: Observer,
             limits: JointLimits, out: Path, label: str) -> dict[str, Any]:
    case_dir = out / label
    case_dir.mkdir(parents=True, exist_ok=True)
    estop_state = case_dir / "estop_state"
    estop_state.unlink(missing_ok=True)
    planner = ["-p", "start_held_s:=2.0", "-p", "require_estop_release:=true", "-p", f"estop_state_path:={estop_state}"]
    if case.deadman:
        planner += ["-p", f"deadman_timeout_s:={DEADMAN_TIMEOUT_S}"]
    if args.replan_tolerance_rad is not None:
        planner += ["-p", f"replan_tolerance_rad:={args.replan_tolerance_rad}"]
    values = {"audio_source": "file", "audio_file": str(speech), "audio_wait_for_subscribers": "1"}
    observer.new_estop_publishers()
    observer.heartbeat = case.deadman
    lines: list[tuple[str, str]] = []
    hogs: list[subprocess.Popen[bytes]] = []
    result: dict[str, Any] = {"case": label, "what": case.what}
    if case.starve_s:
        spec = relayed(spec)
        observer.relay = True
    with (case_dir / "nodes.log").open("w") as log:
        graph = start_graph(spec, "pipeline", values, log, {"motion_planner": planner}, lines, skip=("prosody_audio",))
        run = CaseRun(case, graph, observer, limits, lines)
        try:
            graph.wait_for_mark(("simulator", "simulating"), 120.0)
            deadline = time.monotonic() + 60.0
            while observer.trajectories_seen == 0 and time.monotonic() < deadline and not graph.failed():
                time.sleep(0.05)
            if observer.trajectories_seen == 0:
                run.notes.append("the planner sent no trajectory within 60 s of the simulator's start")
            declared = observer.planner_parameters()
            result["planner_declares"] = (None if declared is None else
                                          {p: p in declared for p in NEW_PLANNER_PARAMETERS})
            missing = [p for p in case.needs if declared is None or p not in declared]
            if missing:
                result.update(skipped=f"the running planner does not declare {', '.join(missing)}",
                              load=os.getloadavg()[0])
                return result
            observer.reset()
            hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(case.hogs)]
            graph.start(["prosody_audio"])
            t0 = observer.now_s()
            end = t0 + args.seconds
            run.inject(t0 + args.fault_at_s, end)
            if case.restart:
                end = run.wait_for_restarted_planner(end)
            sleep_until(observer, end)
            result["load"] = os.getloadavg()[0]
        finally:
            if run.paused:
                run.signal("motion_planner", signal.SIGCONT)
            for hog in hogs:
                hog.kill()
                hog.wait()
            graph.stop()
            observer.relay = False
    stamps, positions = observer.samples()
    result["events_s"] = {k: round(v - t0, 3) for k, v in run.events.items()}
    result["out_of_order"] = observer.out_of_order
    result["longest_silence_s"] = observer.longest_silence_s
    result["sim_behind_s"] = observer.sim_behind_s
    if stamps.size < 3:
        result["skipped"] = f"only {stamps.size} joint states recorded; see {case_dir / 'nodes.log'}"
        return result
    np.savez(case_dir / "joint_states.npz", stamps=stamps, positions=positions, names=np.array(observer.names),
             speech_start=t0, **{f"event_{k}": v for k, v in run.events.items()})
    motion = ExecutedMotion.for_joints(stamps, positions, observer.names, limits)
    rest_floor = FLOORS["rest_s"] + (DEADMAN_TIMEOUT_S if case.deadman else 0.0)
    result.update(figures(motion, observer.names, run.events, rest_floor, t0))
    counts = _log_counts(lines)
    result.update(counts)
    if case.starve_s:
        result.update(stock_jtc_figures(run.held, run.events["fed"], motion, observer.names, limits))
        step = result.get("jtc_step_periods", 0.0)  # none accepted: a stock JTC holds where it is
        if step > FLOORS["jtc_step_periods"]:
            missed = f"JTC step {step:.1f} periods"
            result["verdict"] = "FAIL: " + missed if result["verdict"] == "PASS" else f"{result['verdict']}, {missed}"
    result["notes"] = run.notes
    return result


def relayed(spec: GraphSpec) -> GraphSpec:
    """The graph with the simulator on the bench's relayed topics (receiver-starved cases)."""
    simulator = spec.nodes["simulator"]
    topics = {"joint_trajectory": SIM_TRAJECTORY_TOPIC, "joint_states": SIM_STATES_TOPIC}
    remappings = tuple((source, topics.get(source, target)) for source, target in simulator.remappings)
    return dataclasses.replace(spec, nodes={**spec.nodes, "simulator": dataclasses.replace(simulator,
                                                                                          remappings=remappings)})


def _log_counts(lines: list[tuple[str, str]]) -> dict[str, float]:
    """Warnings of the simulator and the planner's exit summary (what the nodes themselves noticed)."""
    counts: dict[str, float] = {
        "sim_rejected": sum(1 for n, line in lines if n == "simulator" and "rejected trajectory" in line),
        "sim_setpoint_limited": sum(1 for n, line in lines if n == "simulator" and "setpoint limited" in line),
        "sim_max_held_rad": max((float(m.group(1)) for n, line in lines
                                 if n == "simulator" and (m := _SIM_HELD.search(line))), default=0.0)}
    summaries = [m for n, line in lines if n == "motion_planner" and (m := _PLANNER_SUMMARY.search(line))]
    counts["planner_withheld"] = sum(int(m.group(2)) for m in summaries)
    counts["planner_stalls"] = sum(int(m.group(3)) for m in summaries)
    counts["planner_silent_holds"] = sum(int(m.group(1)) for n, line in lines
                                         if n == "motion_planner" and (m := _PLANNER_HOLDS.search(line)))
    return counts


# ----- table ------------------------------------------------------------------------------------------


HEADER = (f"{'case':23s} {'load':>5s}  {'max v/lim':19s} {'max a/lim':19s} {'rest s':>6s} {'v/lim after':>11s} "
          f"{'moved rad':>9s} {'js gaps':>11s}  verdict")


def row(r: dict[str, Any]) -> str:
    if "skipped" in r:
        return f"{r['case']:23s} {r.get('load', math.nan):5.1f}  SKIPPED: {r['skipped']}"

    def opt(key: str, fmt: str) -> str:
        value = r.get(key)
        return "-" if value is None else ("inf" if value == math.inf else format(value, fmt))

    v = f"{r['max_v_ratio']:5.2f} {r['max_v_joint'][:13]}"
    a = f"{r['max_a_ratio']:5.2f} {r['max_a_joint'][:13]}"
    gaps = f"{r['gaps']} / {r['longest_gap_s'] * 1e3:.0f} ms"
    return (f"{r['case']:23s} {r['load']:5.1f}  {v:19s} {a:19s} {opt('rest_s', '.2f'):>6s} "
            f"{opt('v_ratio_after_stop', '.2f'):>11s} {opt('displacement_rad', '.3f'):>9s} {gaps:>11s}  {r['verdict']}")


def detail(r: dict[str, Any]) -> str:
    if "skipped" in r:
        return ""
    parts = [f"events {r['events_s']}", f"peaks at {r['max_v_at_s']:.2f} s (v), {r['max_a_at_s']:.2f} s (a)",
             f"sim rejected {r['sim_rejected']} trajectories",
             f"setpoint-limited warnings {r['sim_setpoint_limited']} (at most one per 2 s)",
             f"planner withheld {r['planner_withheld']} points", f"stalls {r['planner_stalls']}",
             f"largest setpoint held by the simulator {r['sim_max_held_rad']:.3f} rad",
             f"planner holds for silent joint_states {r['planner_silent_holds']}",
             f"longest /joint_states silence {r['longest_silence_s'] * 1e3:.0f} ms (wall)",
             f"joint_states received up to {r['sim_behind_s'] * 1e3:.0f} ms after their stamp",
             f"samples over 1.05v {r['samples_over_1.05v']}, "
             f"over 1.5a {r['samples_over_1.5a']}", *r.get("notes", [])]
    if "held_trajectories" in r:
        parts.append(f"stock JTC: {r['jtc_rejected']} of {r['held_trajectories']} held messages rejected, step "
                     + (f"{r['jtc_step_rad']:.3f} rad = {r['jtc_step_periods']:.2f} periods at the velocity limit "
                        f"({r['jtc_step_joint']}; the arm's joint state {r['arm_state_age_s'] * 1e3:.0f} ms old)"
                        if "jtc_step_rad" in r else "none (all rejected)"))
    return "    " + "; ".join(parts)


# ----- speech -----------------------------------------------------------------------------------------


def looped_speech(source: Path, seconds: float, output: Path, pause_s: float = 0.6) -> Path:
    """``source`` repeated (with pauses) to at least ``seconds``, mono 16-bit."""
    import soundfile as sf

    samples, rate = sf.read(source, dtype="float64", always_2d=True)
    mono = samples.mean(axis=1)
    piece = np.concatenate([mono, np.zeros(round(pause_s * rate))])
    repeats = max(1, math.ceil(seconds * rate / piece.size))
    output.parent.mkdir(parents=True, exist_ok=True)
    sf.write(output, np.clip(np.tile(piece, repeats), -1.0, 1.0), rate, subtype="PCM_16")
    return output


def default_speech() -> Path:
    return SPEECH_DEFAULT if SPEECH_DEFAULT.is_file() else demo.default_utterance(4)


# ----- soak -------------------------------------------------------------------------------------------


def fold(observer: Observer, limits: JointLimits, running: RunningFigures | None) -> RunningFigures | None:
    """The joint states since the last call into the soak's figures (made once the joint order is known)."""
    if running is None:
        if not observer.names:  # the simulator publishes once the replay's /clock runs
            return None
        selected = limits.select(observer.names)
        running = RunningFigures(selected.velocity, selected.acceleration, nominal_period_s=SOAK_PERIOD_S,
                                 velocity_ratio=FLOORS["velocity"], acceleration_ratios=(FLOORS["acceleration"], 2.0))
    running.add(*observer.take_samples())
    return running


def soak(args: argparse.Namespace, spec: GraphSpec, observer: Observer, limits: JointLimits, out: Path) -> int:
    from bench_latency_e2e import run_graph_on

    bag = args.soak_bag
    if bag is None:
        speech = looped_speech(args.wav or default_speech(), args.soak_record_s, out / "soak_speech.wav")
        print(f"recording the soak's source bag: the demo graph on {args.soak_record_s:g} s of {speech.name} ...",
              flush=True)
        bag = run_graph_on(speech, out / "soak_source")
    values = {"bag": str(bag), "replay_rate": str(args.soak_rate), "publish_clock": "true", "use_sim_time": "true",
              "exit_when_done": "true", "replay_wait_for_subscribers": "1"}
    extra = {"bag_player": ["-p", "topics:=['/speech/syllables']"]}
    running: RunningFigures | None = None
    passes = 0
    longest_silence_s = 0.0
    started = time.monotonic()
    print(f"soak: {bag} at {args.soak_rate:g}x, {args.soak_minutes:g} min; machine load {os.getloadavg()[0]:.1f}",
          flush=True)
    while time.monotonic() - started < args.soak_minutes * 60.0:
        lines: list[tuple[str, str]] = []
        observer.reset()
        if running is not None:
            running.new_stream()
        with (out / "soak_nodes.log").open("w") as log:
            graph = start_graph(spec, "replay", values, log, extra, lines, skip=("bag_player", "bag_recorder"))
            try:
                graph.wait_for_mark(("simulator", "simulating"), 120.0)
                graph.wait_for_mark(("gesture_model", "model "), 60.0)  # the model is loaded: the replay may begin
                graph.start(["bag_player"])
                while graph.exited("bag_player") is None and not graph.failed():
                    time.sleep(0.2)
                    running = fold(observer, limits, running)
                # the simulator may lag a fast clock: let it reach the clock's last time (it stops advancing)
                deadline, last = time.monotonic() + 60.0, -math.inf
                while observer.last_stamp > last and time.monotonic() < deadline:
                    last = observer.last_stamp
                    time.sleep(1.0)
                    running = fold(observer, limits, running)
            finally:
                graph.stop()
        running = fold(observer, limits, running)
        if running is None:
            raise RuntimeError(f"no /joint_states in a whole replay pass; see {out / 'soak_nodes.log'}")
        longest_silence_s = max(longest_silence_s, observer.longest_silence_s)
        passes += 1
        print(f"  pass {passes}: {running.duration_s:.0f} s of executed motion so far, {running.over_velocity} samples "
              f"over 1.05x v, {running.over_acceleration[FLOORS['acceleration']]} over 1.5x a, max v "
              f"{running.max_velocity_ratio:.2f}x, max a {running.max_acceleration_ratio:.2f}x (load "
              f"{os.getloadavg()[0]:.1f}, {(time.monotonic() - started) / 60:.1f} min)", flush=True)
    assert running is not None, "--soak-minutes must be positive"
    totals = {"passes": passes, "sim_s": running.duration_s, "samples": running.samples,
              "over_1.05v": running.over_velocity, "over_1.5a": running.over_acceleration[FLOORS["acceleration"]],
              "over_2a": running.over_acceleration[2.0], "max_v_ratio": running.max_velocity_ratio,
              "max_a_ratio": running.max_acceleration_ratio, "gaps": running.gaps,
              "longest_gap_s": running.longest_gap_s, "longest_silence_s": longest_silence_s,
              "wall_min": (time.monotonic() - started) / 60}
    print(f"soak: {passes} passes, {totals['sim_s']:.0f} s of executed motion ({totals['samples']} joint "
          f"states) in {totals['wall_min']:.1f} min at {args.soak_rate:g}x: "
          f"{totals['over_1.05v']} samples over 1.05x the velocity limit (floor 0: "
          f"{'PASS' if totals['over_1.05v'] == 0 else 'FAIL'}), max {totals['max_v_ratio']:.2f}x; "
          f"{totals['over_1.5a']} over 1.5x and {totals['over_2a']} over 2x the acceleration limit, "
          f"max {totals['max_a_ratio']:.2f}x; {totals['gaps']} joint-state gaps, longest "
          f"{totals['longest_gap_s'] * 1e3:.0f} ms (sim time); longest wall-clock silence of /joint_states "
          f"{totals['longest_silence_s'] * 1e3:.0f} ms (a stamp gap much longer than silence x rate: messages lost "
          "on the way, not a stalled simulator)")
    if args.json:
        args.json.write_text(json.dumps({"soak": totals, "bag": str(bag), "rate": args.soak_rate}, indent=2) + "\n")
    return 0 if totals["over_1.05v"] == 0 else 1


# ----- main -------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    names = [c.name for c in CASES]
    parser.add_argument("--cases", nargs="+", choices=names, default=names, metavar="CASE",
                        help=f"cases to run (default all): {' '.join(names)}")
    parser.add_argument("--repeat", type=int, default=1, help="run each case this many times (racy faults)")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each case from the speech start")
    parser.add_argument("--fault-at-s", type=float, default=8.0, help="fault time after the speech start")
    parser.add_argument("--wav", type=Path, help="speech (default jfk.wav of the shared data, else the utterance)")
    parser.add_argument("--replan-tolerance-rad", type=float,
                        help="the planner's replan_tolerance_rad (default: its own)")
    parser.add_argument("--json", type=Path, help="write every figure to this JSON file")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "output" / "bench_fault_matrix")
    parser.add_argument("--soak-minutes", type=float, default=0.0, help="run the replay soak for N minutes instead")
    parser.add_argument("--soak-bag", type=Path, help="bag with /speech/syllables for the soak (default: record one)")
    parser.add_argument("--soak-rate", type=float, default=5.0)
    parser.add_argument("--soak-record-s", type=float, default=60.0, help="speech length of the recorded soak bag")
    args = parser.parse_args(argv)
    if args.fault_at_s >= args.seconds:
        parser.error(f"--fault-at-s {args.fault_at_s} must be before the end of the case (--seconds {args.seconds})")
    # a domain of its own (an inherited ROS_DOMAIN_ID is shared with whatever else that shell started): other
    # graphs on this machine must not show up in the recording
    os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 101)
    # SIGTERM ends the bench through its cleanup (the graph's processes stopped), not past it: orphaned nodes
    # would go on publishing into the domain
    signal.signal(signal.SIGTERM, lambda _signum, _frame: sys.exit(143))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    out = args.output
    out.mkdir(parents=True, exist_ok=True)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared with other work); "
          f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}", flush=True)
    demo.ensure_assets()
    limits = load_joint_limits(default_urdf_path(), default_limits_path())
    spec = load_graph()
    observer = Observer()
    try:
        if args.soak_minutes > 0:
            return soak(args, spec, observer, limits, out)
        source = args.wav or default_speech()
        speech = looped_speech(source, args.seconds + 2.0, out / "speech.wav")
        print(f"speech: {source} repeated to {args.seconds + 2:g} s; {args.seconds:g} s per case, fault at "
              f"{args.fault_at_s:g} s; floors: v/lim <= {FLOORS['velocity']}, a/lim <= {FLOORS['acceleration']}, "
              f"rest <= {FLOORS['rest_s']} s, moved <= {FLOORS['displacement_rad']} rad after a restart", flush=True)
        results = []
        printed_params = False
        runs = [(case, k) for case in CASES if case.name in args.cases for k in range(args.repeat)]
        for case, k in runs:
            label = case.name if args.repeat == 1 else f"{case.name}#{k + 1}"
            print(f"-- {label}: {case.what} (load {os.getloadavg()[0]:.1f})", flush=True)
            r = run_case(case, spec, speech, args, observer, limits, out, label)
            results.append(r)
            if not printed_params and r.get("planner_declares") is not None:
                print(f"   the running planner declares: {r['planner_declares']}", flush=True)
                printed_params = True
            print("   " + row(r) + ("\n" + detail(r) if detail(r) else ""), flush=True)
        print("\n" + HEADER)
        for r in results:
            print(row(r))
        failed = [r["case"] for r in results if "verdict" in r and r["verdict"] != "PASS"]
        skipped = [r["case"] for r in results if "skipped" in r]
        print(f"{len(results) - len(failed) - len(skipped)} of {len(results)} cases pass"
              + (f"; FAIL: {' '.join(failed)}" if failed else "")
              + (f"; skipped: {' '.join(skipped)}" if skipped else ""))
        if args.json:
            args.json.write_text(json.dumps({"floors": FLOORS, "seconds": args.seconds, "fault_at_s": args.fault_at_s,
                                             "speech": str(source), "cases": results}, indent=2, default=str) + "\n")
        return 0
    finally:
        observer.close()


if __name__ == "__main__":
    sys.exit(main())
