"""Offline throughput of the node graph on replay: how much faster than real time a recorded run goes through
model and planner over DDS, with /clock, and still produces the same output.

    source scripts/env.sh && python bench/bench_replay_throughput.py [--bag BAG] [--rates 1 5 10 20 30]
        [--planner-rate-hz 100] [--clock-hz-max 200] [--planner-timing] [--planner-cpu-only]

First, per rate, the planner's CPU share without DDS (:func:`planner_core_share`: the node's sim-time
chunks on the bag's horizons, process CPU time): the share of one core the planner node needs to keep up
at R, the graph's largest consumer (at 20x on 2 cores, measured with /proc: planner ~50 % of a core, model
~15 %, player ~15 %, recorder ~5 %). It is less sensitive to other jobs than the DDS runs below.

What runs, per rate R: ``bag_player`` (the bag's /speech/syllables at R x the recorded timing, publishing
/clock every 10 ms of bag time, at most ``--clock-hz-max`` messages per wall second: one per 10 ms of bag
time up to 2x, coarser above -- every node on use_sim_time takes each /clock message as a Python callback),
``gesture_model`` and ``motion_planner`` and ``bag_recorder`` on ``use_sim_time`` (the graph's ``replay``
nodes without the simulator; rendering off). The simulator is not in it: in real-time mode it paces itself
by the wall clock, and in ``headless_fast`` mode it *is* the clock, so it cannot follow a bag's /clock (its
own speed: 75x real time, README). Under use_sim_time the planner plans by sim time: a steady-clock tick
every ``1 / stream_rate_hz`` s of wall time sends every point not yet sent up to ``lookahead_s`` x the
/clock rate ahead (``planner_node``), so its work is points per bag second x bag seconds, not /clock ticks.

"Keeps up" at R means the replayed output matches the rate-1 replay's, inside the span of replayed speech
(first syllable start to last syllable end, bag time):

- every syllable recorded and accepted by the model (none dropped as late);
- horizons per bag second within 5 % of rate 1 (the 3 steps/s grid + one per syllable);
- distinct planned trajectory points per bag second (point times, to the ms, over all messages: a point
  sent twice counts once) at least 99 % of rate 1's, i.e. one point per ``1 / stream_rate_hz`` s of bag
  time; no larger hole between successive points than at rate 1 (a receiver following /clock would hold);
- no more planner stalls (the clock ran past the last point sent: restart at rest) than at rate 1 and no
  point withheld by the limits check (the planner's exit summary).

Messages per bag second are printed but not compared: under a fast clock one message carries many
points. The throughput is the largest R that keeps up; wall time is the player's "replay starts" log line
to its "replay done" line. The player starts once the model and the recorder subscribed to the syllables
(``replay_wait_for_subscribers`` 2: the recorder finds a new publisher by polling the graph, and without
the wait a 20x replay was half over before a late poll). A rate-1 run that itself misses syllables makes
the comparison void: the bench says so instead of reporting a throughput.

Without ``--bag``, the bench first records one: the demo graph in real time on the project's utterance.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from gesture_bringup import demo, run_analysis
from gesture_bringup.graph_spec import load_graph
from gesture_bringup.run_graph import GraphRun

REPO = Path(__file__).resolve().parent.parent

NODES = ("bag_player", "gesture_model", "motion_planner", "bag_recorder")
_MODEL_SUMMARY = re.compile(r"(\d+) horizons published; (\d+) syllables received, (\d+) dropped")
_PLANNER_SUMMARY = re.compile(r"sent (\d+) trajectories; (\d+) points withheld by the limits check; (\d+) stalls")
_REPLAY_DONE = "replay done"
# the player waits at least this long after its start-up line before the first message (discovery)
START_DELAY_S = 3.0


def replay(bag: Path, rate: float, out: Path, planner_args: list[str] | None = None,
           clock_hz_max: float = math.inf) -> dict[str, Any]:
    """One replay at ``rate``; counts per bag second and the wall time of the replay."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    spec = load_graph()
    spec.graphs["replay_bench"] = NODES
    # the player starts once the model and the recorder both subscribed to the syllables: the recorder
    # discovers a new publisher by polling the graph, and a fast replay is over before a late poll
    values = {"bag": str(bag), "replay_rate": str(rate), "publish_clock": "true", "use_sim_time": "true",
              "exit_when_done": "true", "bag_output": str(out / "bag"), "replay_wait_for_subscribers": "2"}
    clock_hz = min(100.0 * rate, clock_hz_max)
    recorder = ["-p", "topics:=['/motion_planner/timing']"] if "publish_timing:=true" in (planner_args or []) else []
    extra = {"bag_recorder": recorder,
             "bag_player": ["-p", "topics:=['/speech/syllables']", "-p", f"clock_rate_hz:={clock_hz}",
                            "-p", f"start_delay_s:={START_DELAY_S}"],
             "gesture_model": ["-p", "warn_interval_s:=0.0"], "motion_planner": planner_args or []}
    lines: list[tuple[float, str, str]] = []
    with (out / "nodes.log").open("w") as log:
        write = demo.log_sink(log, console=False)

        def sink(name: str, line: str) -> None:
            lines.append((time.monotonic(), name, line))
            write(name, line)

        graph = GraphRun(spec, "replay_bench", values, sink, extra)
        try:
            graph.start(n for n in NODES if n != "bag_player")
            # the model subscribes once the model file is loaded, the recorder to what model and planner
            # publish: then the replay may begin
            graph.wait_subscribed(timeout_s=60.0)
            graph.start(["bag_player"])
            graph.wait_for_end()  # the player's exit, then the graph's shutdown delay for the last messages
        finally:
            graph.stop()
    summary = [m for _, n, line in lines if n == "gesture_model" and (m := _MODEL_SUMMARY.search(line))]
    run = run_analysis.load_run(out / "bag")
    with run_analysis.BagReader(bag) as reader:
        syllables = reader.topics["/speech/syllables"].message_count
    first = min((t for t, n, line in lines if n == "bag_player" and "replay starts" in line), default=float("nan"))
    done = max((t for t, n, line in lines if n == "bag_player" and _REPLAY_DONE in line), default=float("nan"))
    span_s = (run.syllables.end_ns.max() - run.syllables.start_ns.min()) / 1e9 if run.syllables.seq.size else 0.0
    dropped = int(summary[-1].group(3)) if summary else -1
    planner = [m for _, n, line in lines if n == "motion_planner" and (m := _PLANNER_SUMMARY.search(line))]
    withheld, stalls = (int(planner[-1].group(2)), int(planner[-1].group(3))) if planner else (-1, -1)
    # counts inside the span of replayed speech (bag time), per second
    # (none recorded -- a starved recorder -- leaves an empty span: every count 0, the rate falls behind)
    lo, hi = (run.syllables.start_ns.min(), run.syllables.end_ns.max()) if run.syllables.seq.size else (0, -1)
    horizons = int(np.sum((run.horizons.stamp_ns >= lo) & (run.horizons.stamp_ns <= hi)))
    trajectories = int(np.sum((run.trajectories.stamp_ns >= lo) & (run.trajectories.stamp_ns <= hi)))
    # distinct planned points (their ROS times, to the ms): a point re-sent in a later chunk counts once
    point_ms = np.unique(np.round(run.trajectories.point_ns / 1e6).astype(np.int64))
    points = int(np.sum((point_ms >= lo / 1e6) & (point_ms <= hi / 1e6)))
    # the largest hole between successive points in bag time (a receiver following /clock would hold)
    inside = point_ms[(point_ms >= lo / 1e6) & (point_ms <= hi / 1e6)]
    max_gap_s = float(np.max(np.diff(inside))) / 1e3 if inside.size > 1 else float("nan")
    steps, prediction = run_analysis.current_step_prediction(run.horizons)
    ticks = run.planner_timing
    if ticks.size:
        busy = ticks[:, 1].sum() / max(ticks[-1, 0] - ticks[0, 0], 1e-9)
        print(f"  planner ticks at {rate:g}x: {len(ticks)} in {ticks[-1, 0] - ticks[0, 0]:.2f} s wall, duration "
              f"p50 {np.median(ticks[:, 1]) * 1e3:.1f} ms, max {ticks[:, 1].max() * 1e3:.1f} ms, busy {busy:.0%}")
    return {"prediction": dict(zip(steps.tolist(), prediction.tolist(), strict=True)),
            "rate": rate, "syllables_in_bag": syllables, "syllables_recorded": int(run.syllables.seq.size),
            "dropped_by_model": dropped, "span_s": span_s, "horizons_per_s": horizons / max(span_s, 1e-9),
            "trajectories_per_s": trajectories / max(span_s, 1e-9), "points_per_s": points / max(span_s, 1e-9),
            "max_gap_s": max_gap_s, "withheld": withheld, "stalls": stalls, "wall_s": done - first}


def in_process_chain(bag: Path, submit_every: int = 1) -> dict[str, float]:
    """The graph's computation without DDS: the nodes' ROS-free cores in one loop on the bag's time.

    Every 10 ms of bag time: syllables whose recorded arrival has passed go into the model's
    OnlineSynthesizer (as the model node does, with a horizon after each accepted one), the grid ticks at
    3 steps/s with a horizon each, the planner's AnimationStream gives the next 11 points (the node's chunk),
    the simulator's Simulation takes them as a trajectory and steps one control period. With ``submit_every``
    = k the planner's chunk goes to the simulator every k periods only (k = 10: the chunk's 0.1 s look-ahead
    is used to its end; the planned points are the same). Returns sim seconds, wall seconds and the wall time
    spent in each stage.
    """
    from gesture_sim.follower import TrajectoryCommand
    from gesture_sim.simulation import Simulation
    from motion_planner.default_library import load_default_library
    from motion_planner.joint_map import load_joint_map
    from motion_planner.planner import AnimationStream, PlannerConfig

    model = BagModel(bag)
    start_s, end_s = model.start_s, model.end_s
    joint_map = load_joint_map("character")
    sim = Simulation()
    stream = AnimationStream(load_default_library(), joint_map, joint_map.limits, PlannerConfig(point_period=0.01),
                             start_s, np.asarray(sim.joint_state()[0])[[sim.joint_names.index(n)
                                                                        for n in joint_map.joint_names]])
    names = list(joint_map.joint_names)
    spent = {"model": 0.0, "planner": 0.0, "simulator": 0.0}
    t0 = time.perf_counter()
    steps = 0
    t = start_s
    while t < end_s:
        a = time.perf_counter()
        horizon = model.advance(t)
        b = time.perf_counter()
        if horizon is not None:
            stream.update_horizon(horizon.means, horizon.stddevs, horizon.first_step_start_s, horizon.step_s)
        if steps % submit_every == 0:
            times, positions, velocities = stream.next_points(t, 11)
        c = time.perf_counter()
        if steps % submit_every == 0:
            sim_offset = sim.time - t  # the simulation starts at 0, the stream at start_s
            sim.submit(TrajectoryCommand(joint_names=names, times_from_start=(times - times[0]).tolist(),
                                         positions=positions.tolist(), velocities=velocities.tolist(),
                                         accelerations=[], start_time=float(times[0]) + sim_offset))
        sim.step_control()
        d = time.perf_counter()
        spent["model"] += b - a
        spent["planner"] += c - b
        spent["simulator"] += d - c
        steps += 1
        t = start_s + steps * 0.01
    wall = time.perf_counter() - t0
    return {"sim_s": end_s - start_s, "wall_s": wall, **spent}


class BagModel:
    """The model node's ROS-free core on a bag's /speech/syllables: :meth:`advance` to a bag time feeds the
    syllables that have arrived by then to the OnlineSynthesizer (a horizon after each accepted one) and
    ticks the 3 steps/s grid (a horizon each), as the gesture_model node does; returns the latest horizon
    made in that call (None if none). ``start_s``/``end_s``: 1 s before the first syllable to 1.5 s after
    the last, seconds from ``epoch_ns``."""

    STEP_RATE = 3.0

    def __init__(self, bag: Path) -> None:
        from gesture_bag.bag_io import MessageTypes
        from gesture_model.default_model import default_model_path
        from gesture_model.model_io import load_model, read_metadata
        from gesture_model.online_grid import FEATURE_RANGES, OnlineGrid
        from gesture_model.online_synthesis import OnlineSynthesizer

        types = MessageTypes()
        with run_analysis.BagReader(bag) as reader:
            messages = [(m.timestamp_ns, types.typestore.deserialize_cdr(m.data, m.msgtype))
                        for m in reader.messages(["/speech/syllables"])]
        if not messages:
            raise RuntimeError(f"{bag}: no /speech/syllables")
        model_path = default_model_path()
        model = load_model(model_path)
        settings = read_metadata(model_path).settings
        first_ns = min(r for r, _ in messages)
        self.epoch_ns = first_ns - first_ns % 1_000_000_000 - 1_000_000_000
        self.start_s = (first_ns - self.epoch_ns) / 1e9 - 1.0
        self.end_s = (max(r for r, _ in messages) - self.epoch_ns) / 1e9 + 1.5
        self.features = str(settings.get("prosody_features", "raw"))
        grid = OnlineGrid(float(settings["silence_floor"]), float(model.input_mean_[0]), self.STEP_RATE, 0.8,
                          first_step=int(np.floor((self.start_s - 0.8) * self.STEP_RATE)),
                          ranges=FEATURE_RANGES[self.features])
        self.synth = OnlineSynthesizer(model, grid, "alpha", 9, 1.0)
        self._pending = sorted(messages, key=lambda item: item[0])
        self._next_tick = self.start_s

    def advance(self, t: float) -> Any:
        from gesture_model.horizon_conversions import syllable_from_message

        horizon = None
        while self._pending and (self._pending[0][0] - self.epoch_ns) / 1e9 <= t:
            _, message = self._pending.pop(0)
            if self.synth.add_syllable(syllable_from_message(message, self.epoch_ns, self.features), t).accepted:
                horizon = self.synth.horizon(t)
        while t >= self._next_tick:
            self.synth.tick(t)
            horizon = self.synth.horizon(t)
            self._next_tick += 1.0 / self.STEP_RATE
        return horizon


def planner_core_share(bag: Path, rate: float, stream_rate_hz: float = 100.0, lookahead_s: float = 0.1,
                       ) -> dict[str, float]:
    """CPU time of the planner node's sim-time work on the bag at ``rate`` x, without DDS: a steady tick
    every 10 ms of wall time = ``rate`` x 10 ms of bag time, each sending the catch-up chunk up to
    ``lookahead_s`` x ``rate`` ahead (SafeStream.catch_up_chunk, as the node) and building its
    JointTrajectory; horizons from :class:`BagModel` (not timed). Process CPU time, so other jobs on the
    machine inflate it less than wall time. Returns CPU s per point and the share of one core the planner
    needs to keep up at ``rate``."""
    from motion_planner.default_library import load_default_library
    from motion_planner.joint_map import load_joint_map
    from motion_planner.planner import AnimationStream, PlannerConfig
    from motion_planner.ros_messages import trajectory_message
    from motion_planner.trajectory_stream import SafeStream

    model = BagModel(bag)
    joint_map = load_joint_map("character")
    period = 1.0 / stream_rate_hz
    stream = AnimationStream(load_default_library(), joint_map, joint_map.limits, PlannerConfig(point_period=period),
                             0.0, joint_map.rest_pose)

    def reuse(start_time: float, positions: np.ndarray) -> AnimationStream:
        stream.restart(start_time, positions)  # the node's prebuilt stream
        return stream

    safe = SafeStream(reuse, joint_map.limits, period, round(lookahead_s / period) + 1, model.start_s,
                      joint_map.rest_pose)
    sim_lookahead = min(lookahead_s * rate, max(lookahead_s, 400 * period))  # MotionPlannerNode.sim_lookahead_s
    cpu = 0.0
    points = 0
    ticks = 0
    t = model.start_s
    while t < model.end_s:
        horizon = model.advance(t)
        a = time.process_time()
        if horizon is not None:
            safe.update_horizon(horizon.means, horizon.stddevs, horizon.first_step_start_s, horizon.step_s)
        chunk = safe.catch_up_chunk(t, sim_lookahead)
        if chunk is not None:
            trajectory_message(chunk, joint_map.joint_names, model.epoch_ns)
            points += len(chunk.times)
        cpu += time.process_time() - a
        ticks += 1
        t = model.start_s + ticks * 0.01 * rate
    bag_s = model.end_s - model.start_s
    return {"points": points, "cpu_s": cpu, "s_per_point": cpu / max(points, 1), "core_share": cpu / (bag_s / rate)}


def record_source_bag(out: Path) -> Path:
    from bench_latency_e2e import run_graph_on

    return run_graph_on(demo.default_utterance(4), out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bag", type=Path, help="a bag with /speech/syllables (default: record one)")
    parser.add_argument("--rates", type=float, nargs="+", default=[1.0, 5.0, 10.0, 20.0, 30.0])
    parser.add_argument("-o", "--output", type=Path, default=REPO / "output" / "bench_throughput")
    parser.add_argument("--planner-rate-hz", type=float, default=100.0,
                        help="the planner's stream_rate_hz (points per second of bag time; node minimum 50)")
    parser.add_argument("--lookahead-s", type=float, default=0.1, help="the planner's lookahead_s")
    parser.add_argument("--clock-hz-max", type=float, default=200.0,
                        help="cap on the player's /clock messages per wall second (else one per 10 ms of bag time)")
    parser.add_argument("--planner-timing", action="store_true",
                        help="record the planner's ~/timing and print its ticks (count, duration, busy share)")
    parser.add_argument("--skip-in-process", action="store_true")
    parser.add_argument("--planner-cpu-only", action="store_true",
                        help="only the planner's CPU share at each rate (in-process, no DDS), then exit")
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared with other work)")
    demo.ensure_assets()
    bag = args.bag or record_source_bag(args.output / "source")
    for rate in sorted(args.rates) if not args.skip_in_process else ():
        share = planner_core_share(bag, rate, args.planner_rate_hz, args.lookahead_s)
        print(f"planner CPU at {rate:g}x chunks (in-process, no DDS): {share['points']} points, "
              f"{share['s_per_point'] * 1e3:.3f} ms CPU per point = {share['core_share']:.0%} of a core to keep up "
              f"at {rate:g}x (load average {os.getloadavg()[0]:.1f})", flush=True)
    if args.planner_cpu_only:
        return 0
    results = []
    for rate in sorted(args.rates):
        planner_args = ["-p", f"stream_rate_hz:={args.planner_rate_hz}", "-p", f"lookahead_s:={args.lookahead_s}"]
        if args.planner_timing:
            planner_args += ["-p", "publish_timing:=true"]
        r = replay(bag, rate, args.output / f"rate_{rate:g}", planner_args, args.clock_hz_max)
        results.append(r)
        print(f"rate {rate:5g}x: {r['syllables_recorded']}/{r['syllables_in_bag']} syllables, "
              f"{r['dropped_by_model']} dropped by the model; {r['horizons_per_s']:.2f} horizons/s, "
              f"{r['trajectories_per_s']:.1f} trajectory msgs and {r['points_per_s']:.1f} distinct planned points "
              f"per s of bag time (largest gap {r['max_gap_s'] * 1e3:.0f} ms), planner: {r['stalls']} stalls, "
              f"{r['withheld']} points withheld; replay {r['span_s']:.1f} s of speech in {r['wall_s']:.2f} s wall "
              f"= {r['span_s'] / max(r['wall_s'], 1e-9):.1f}x", flush=True)
    speeds = {}
    for every in () if args.skip_in_process else (1, 10):
        chain = in_process_chain(bag, every)
        speeds[every] = chain["sim_s"] / chain["wall_s"]
        print(f"in-process chain (model + planner + simulator cores, no DDS, no rendering; a chunk to the simulator "
              f"every {every * 10} ms): {chain['sim_s']:.1f} s of bag time in {chain['wall_s']:.2f} s wall = "
              f"{speeds[every]:.1f}x real time (model {chain['model']:.2f} s, planner {chain['planner']:.2f} s, "
              f"simulator {chain['simulator']:.2f} s)", flush=True)
    base = results[0]
    model_kept = [base["rate"]]
    for r in results[1:]:
        shared = sorted(set(r["prediction"]) & set(base["prediction"]))
        if shared:
            diff = max(float(np.max(np.abs(np.subtract(r["prediction"][k], base["prediction"][k])))) for k in shared)
            print(f"  {r['rate']:5g}x: the model's step predictions vs rate 1 on {len(shared)} common steps: "
                  f"max |difference| {diff:.3g}")
            if diff == 0 and r["dropped_by_model"] == 0 and r["syllables_recorded"] == r["syllables_in_bag"]:
                model_kept.append(r["rate"])
    kept = []
    if base["rate"] != 1.0 or base["syllables_recorded"] != base["syllables_in_bag"] or base["dropped_by_model"]:
        print(f"  the {base['rate']:g}x reference run is incomplete ({base['syllables_recorded']}/"
              f"{base['syllables_in_bag']} syllables recorded, {base['dropped_by_model']} dropped): no throughput "
              "from this run (rerun; the reference must be rate 1)")
        results = []
    for r in results:
        ok = (r["dropped_by_model"] == 0 and r["syllables_recorded"] == r["syllables_in_bag"]
              and abs(r["horizons_per_s"] - base["horizons_per_s"]) <= 0.05 * base["horizons_per_s"]
              and r["points_per_s"] >= 0.99 * base["points_per_s"] and r["max_gap_s"] <= base["max_gap_s"] + 1e-3
              and r["stalls"] <= base["stalls"] and r["withheld"] == 0)
        print(f"  {r['rate']:5g}x: {'keeps up' if ok else 'falls behind'}")
        if ok:
            kept.append(r["rate"])
    best = max(kept) if kept else 0.0
    if results and best < max(r["rate"] for r in results):
        failed = min(r["rate"] for r in results if r["rate"] not in kept)
        print(f"  (first rate that falls behind: {failed:g}x)")
    print(f"DDS model stage (gesture_model node): identical step predictions up to {max(model_kept):g}x real time")
    print(f"DDS graph throughput (planner {args.planner_rate_hz:g} points per bag second, lookahead_s "
          f"{args.lookahead_s:g}; /clock <= {args.clock_hz_max:g} Hz wall; no simulator, rendering off): keeps up at "
          f"{best:g}x real time of the rates tried (floor >= 20x: {'OK' if best >= 20 else 'NOT MET'})")
    for every, speed in speeds.items():
        print(f"in-process chain, chunk every {every * 10} ms: {speed:.1f}x real time "
              f"(floor >= 20x: {'OK' if speed >= 20 else 'NOT MET'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
