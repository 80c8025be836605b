"""The behaviour metrics on a recorded run's horizons replayed through the planner, ROS-free and without a simulator.

    source scripts/env.sh
    python bench/bench_planner_replay.py RUN [RUN ...] [--set NAME=VALUE ...]

Each RUN is a demo output folder (``speech.wav`` + ``bag/``). The bag's ``/gesture/horizon`` messages are
given to a fresh :class:`motion_planner.planner.AnimationStream` (default library, the planner node's default
parameters, ``--set`` overrides any :class:`~motion_planner.planner.PlannerConfig` field) at the time the
recorder received them, on the audio's time axis (:func:`bench_behaviour.aligned_motion`'s origin), through
the node's :class:`~motion_planner.trajectory_stream.SafeStream` as the node runs it in real time: a chunk
every 10 ms with the node's 0.1 s look-ahead and its braking tail, merged as a receiver merges them
(replace-the-future). Emphasis onsets (the prosody node's ``emphasis`` topic, :mod:`prosody_audio.emphasis`)
are not in older bags: they are found again by the prosody pipeline replayed on ``speech.wav`` in the node's
10 ms chunks, each given to the stream at the audio time its chunk was complete, and the chunk it re-plans is
sent at once, as the node does (``--no-onsets``: none; ``--no-replan``: an onset changes only the points after
the look-ahead already sent, as before the re-plan; ``--hand-strokes``: strokes timed on the hands' speed peak
instead of the arm joints'). The metrics of :mod:`gesture_bag.behaviour` are then computed on the motion the
receiver was sent (no servo lag, no simulator), beside the same metrics on the bag's executed
``/joint_states``. ``--servo``: the sent chunks also drive the MuJoCo character's servos
(:class:`gesture_sim.simulation.Simulation`, each chunk merged at the sim time it was sent, one control period
per tick), and the same metrics are printed for the simulated joints: the servo's smoothing and lag without a
loaded machine's late deliveries. ``--library``/``--model``/``--scale-matching`` replay a run made with
another library (the demo's ``--library``, ``--model``, ``--scale-matching``). ``--repeats N``: N replays
per run, all but the first with every horizon arrival and onset moved by up to ``--jitter-s`` (the
deliveries of another live run), and (f) pooled over every run and replay: one run's (f) moves by 0.3 s
with 20 ms of jitter, so a planner change is judged on the pooled figure. A fast loop for trying planner
settings; a demo run confirms.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import soundfile as sf
from bench_behaviour import aligned_motion, fmt, stroke_measures, stroke_text

from gesture_bag.behaviour import (
    MOTION_STEP_S,
    STROKE_ON_TIME_S,
    MotionStream,
    StrokeTiming,
    arm_speed,
    evaluate_behaviour,
    joint_groups,
    stressed_syllables,
)
from gesture_bringup import demo, run_analysis
from gesture_motion.character import load_rest_pose
from gesture_sim.follower import TrajectoryCommand
from gesture_sim.simulation import Simulation
from motion_planner.default_library import load_default_library
from motion_planner.joint_map import load_joint_map
from motion_planner.node_parameters import PARAMETERS, planner_config
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.scale_matching import check_scale
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import stroke_summary
from motion_planner.trajectory_stream import Chunk, ExecutedTrajectory, SafeStream
from prosody_audio.audio_io import read_audio
from prosody_audio.audio_sources import FileSource
from prosody_audio.config import ProsodyConfig
from prosody_audio.emphasis import EmphasisDetector
from prosody_audio.prosody_pipeline import ProsodyPipeline


def override(config: PlannerConfig, assignments: list[str]) -> PlannerConfig:
    """``config`` with NAME=VALUE assignments (each value parsed as the field's current type; "none" = None)."""
    changes = {}
    for item in assignments:
        name, _, text = item.partition("=")
        if name not in {f.name for f in dataclasses.fields(PlannerConfig)}:
            raise SystemExit(f"--set {item}: PlannerConfig has no field {name!r}")
        current = getattr(config, name)
        if text.lower() == "none":
            changes[name] = None
        elif isinstance(current, bool):
            changes[name] = text.lower() in ("1", "true", "yes")
        elif isinstance(current, int):
            changes[name] = int(text)
        else:
            changes[name] = float(text) if current is None or isinstance(current, float) else type(current)(text)
    return dataclasses.replace(config, **changes)


def onset_arrivals(wav: Path, min_frames: int | None = None) -> np.ndarray:
    """Audio times at which the prosody pipeline, fed ``wav`` in 10 ms chunks, reports emphasis onsets."""
    return prosody_replay(wav, min_frames)[0]


def prosody_replay(wav: Path, min_frames: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The prosody pipeline fed ``wav`` in the node's 10 ms chunks: (audio time each emphasis onset was
    reported, i.e. its chunk's end; syllable intensity peaks (s); syllable mean intensities (dB)).
    ``min_frames``: the emphasis detector's (None: its default)."""
    loaded = read_audio(wav)
    pipeline = ProsodyPipeline(loaded.sample_rate, ProsodyConfig())
    if min_frames is not None:
        pipeline.emphasis = EmphasisDetector(min_frames=min_frames, frame_period_s=pipeline.config.time_step_s)
    pipeline.timeline.add_anchor(0.0, 0)
    source = FileSource(loaded.samples, loaded.sample_rate, 0.01, False)
    known: list[float] = []
    syllables = []
    while (chunk := source.next_chunk()) is not None:
        output = pipeline.push(chunk.samples)
        known += [pipeline.audio_time_s] * len(output.emphasis_onsets)
        syllables += output.syllables
    syllables += pipeline.finish().syllables
    peaks = np.array([s.syllable.peak_s for s in syllables])
    intensity = np.array([s.syllable.mean_intensity_db for s in syllables])
    return np.array(known), peaks, intensity


def print_onsets(wav: Path, min_frames: int | None = None) -> None:
    """How the onsets meet the stressed syllables of (f) (the loudest quarter): per stressed syllable the
    first onset reported from 0.3 s before to 0.2 s after its intensity peak, and when, against the peak."""
    known, peaks, intensity = prosody_replay(wav, min_frames)
    stressed = stressed_syllables(peaks, intensity)
    lags = []
    for peak in stressed:
        near = known[(known > peak - 0.3) & (known < peak + 0.2)] - peak
        if near.size:
            lags.append(float(near.min()))
    median = f"{np.median(lags):+.3f} s" if lags else "n/a"
    print(f"   onsets: {known.size} reported, {peaks.size} syllables, {len(lags)} of {stressed.size} stressed "
          f"with an onset, reported a median {median} after the syllable's intensity peak")


def replay(run: Path, config: PlannerConfig, onsets: bool = True, replan: bool = True, hand_strokes: bool = False,
           lookahead_s: float = 0.1, library_path: Path | None = None, model_path: Path | None = None,
           scale_matching: str = "off", servo: bool = False, min_frames: int | None = None,
           jitter_s: float = 0.0, jitter_seed: int = 0,
           ) -> tuple[MotionStream, np.ndarray, np.ndarray, MotionStream, MotionStream | None]:
    """(motion sent to the receiver, stressed-syllable peaks, all syllable peaks, executed motion, the sent
    motion as the simulated servos executed it or None without ``servo``), audio seconds. ``jitter_s``: every
    horizon arrival and onset moved by up to that much either way (uniform, ``jitter_seed``), as the
    deliveries of another live run would be: the spread of the figures over such replays is the run-to-run
    spread that the planner's timing alone makes."""
    wav, bag = run / "speech.wav", run / "bag"
    executed, _, stressed, peaks = aligned_motion(wav, bag)
    data = run_analysis.load_run(bag)
    seqs, starts = demo.offline_syllable_starts(wav)
    origin_ns, _ = run_analysis.audio_origin_ns(data.syllables.seq, data.syllables.start_ns, seqs, starts)
    h = data.horizons
    order = np.argsort(h.receive_ns, kind="stable")
    arrival = (h.receive_ns[order] - origin_ns) / 1e9
    rng = np.random.default_rng(jitter_seed)
    if jitter_s > 0:
        arrival = np.maximum.accumulate(arrival + rng.uniform(-jitter_s, jitter_s, arrival.size))
    joint_map = load_joint_map("character")
    library = SegmentLibrary.load(library_path) if library_path is not None else load_default_library()
    matcher = check_scale(library, model_path, scale_matching).matcher
    start = float(executed.times_s[0])

    def make_stream(start_time: float, positions: np.ndarray) -> AnimationStream:
        stream = AnimationStream(library, joint_map, joint_map.limits, config, start_time, positions)
        if hand_strokes:
            stream.planner.selector.use_strokes(*stroke_summary(library))
        return stream

    period = config.point_period
    safe = SafeStream(make_stream, joint_map.limits, period, round(lookahead_s / period) + 1, start,
                      joint_map.rest_pose)
    receiver = ExecutedTrajectory()
    sim = Simulation() if servo else None
    names = list(joint_map.joint_names)
    sim_columns = [list(sim.joint_names).index(n) for n in names] if sim is not None else []
    simulated: list[tuple[float, np.ndarray, np.ndarray]] = []

    def send(chunk: Chunk | None) -> None:
        if chunk is None:
            return
        receiver.merge(chunk.times, chunk.positions)
        if sim is not None:  # sim time = audio time - start
            sim.submit(TrajectoryCommand(names, list(chunk.times - chunk.times[0]), chunk.positions.tolist(),
                                         chunk.velocities.tolist(), start_time=float(chunk.times[0]) - start))

    emphasis = list(onset_arrivals(wav, min_frames)) if onsets else []
    if jitter_s > 0:
        emphasis = sorted(t + rng.uniform(-jitter_s, jitter_s) for t in emphasis)
    k, now, end = 0, start, float(executed.times_s[-1])
    while now < end:
        while emphasis and emphasis[0] <= now:
            at = max(emphasis.pop(0), now - period)  # between the last tick and this one
            if not replan:
                safe.stream.emphasis_onset()
            elif safe.emphasis_onset(at):
                send(safe.next_chunk(at))
        while k < order.size and arrival[k] <= now:
            i = order[k]
            means, stddevs = h.means[i], np.full_like(h.means[i], 0.1)
            if matcher is not None:
                means, stddevs = matcher.match_horizon(means, stddevs)
            safe.update_horizon(means, stddevs, (h.first_step_ns[i] - origin_ns) / 1e9,
                                float(h.step_period_s[i]), bool(h.in_silence[i]))
            k += 1
        send(safe.next_chunk(now))
        safe.prepare(now)
        if sim is not None:
            sim.step_control()
            q, qd, _ = sim.joint_state()
            simulated.append((sim.time + start, q[sim_columns], qd[sim_columns]))
        now += period
    times, positions = receiver.arrays()
    inside = times <= end
    times, positions = times[inside], positions[inside]
    velocities = np.vstack([np.zeros((1, positions.shape[1])), np.diff(positions, axis=0) / period])
    sent = MotionStream(times, tuple(joint_map.joint_names), positions, velocities)
    servoed = None
    if simulated:
        servoed = MotionStream(np.array([t for t, _, _ in simulated]), tuple(names),
                               np.array([q for _, q, _ in simulated]), np.array([qd for _, _, qd in simulated]))
    return sent, stressed, peaks, executed, servoed


def pooled_text(timings: list[StrokeTiming]) -> str:
    """Median lag and share within 0.2 s over every entry of ``timings`` (counts given, so runs can be added)."""
    lags = np.concatenate([t.lags_s for t in timings]) if timings else np.zeros(0)
    found = lags[np.isfinite(lags)]
    within = int(np.count_nonzero(np.abs(found) <= STROKE_ON_TIME_S))
    median = f"{np.median(found):.2f} s" if found.size else "n/a"
    return f"median lag {median}, {within} of {lags.size} within 0.2 s ({100 * within / max(lags.size, 1):.0f} %)"


def report(label: str, wav: Path, motion: MotionStream, stressed: np.ndarray, peaks: np.ndarray,
           pool: list[list[StrokeTiming]] | None = None) -> None:
    samples, rate = sf.read(wav, dtype="float64", always_2d=True)
    arm, axial = joint_groups(motion.names)
    result = evaluate_behaviour(samples.mean(axis=1), int(rate), motion, load_rest_pose(), arm, axial)
    uniform = motion.resampled(MOTION_STEP_S)
    speed = arm_speed(uniform, arm)
    strokes, control, grouped, shifted = stroke_measures(stressed, peaks, uniform.times_s, speed)
    if pool is not None:
        for kept, timing in zip(pool, (strokes, control, grouped, shifted), strict=True):
            kept.append(timing)
    settle = result.settling.settle_s
    print(f"   {label:9s} (a) {fmt(result.pause.ratio)}  (b) {fmt(result.coupling.best_r)} at "
          f"{fmt(result.coupling.best_lag_s, '.1f')} s  (c) {fmt(settle) if settle is not None else 'never'}  "
          f"(d) {fmt(result.variety.clusters_per_10s, '.1f')} / {fmt(result.variety.top_two_share * 100, '.0f')} %  "
          f"(e) {fmt(result.whole_body.axial_share * 100, '.1f')} %")
    print(f"             (f) {stroke_text(strokes)}; chance {stroke_text(control, 'times')}")
    print(f"             (f) {stroke_text(grouped, 'stress groups')}; shifted {stroke_text(shifted, 'shifted groups')}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="demo output folders (each with speech.wav and bag/)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a PlannerConfig field of the node's defaults; repeatable")
    parser.add_argument("--no-onsets", action="store_true", help="no emphasis onsets (the planner before them)")
    parser.add_argument("--no-replan", action="store_true",
                        help="an onset changes only the points after the look-ahead already sent")
    parser.add_argument("--hand-strokes", action="store_true", help="strokes timed on the hands, not the arm joints")
    parser.add_argument("--no-executed", action="store_true", help="skip the metrics of the bag's own motion")
    parser.add_argument("--emphasis-min-frames", type=int,
                        help="the emphasis detector's min_frames (default: its default)")
    parser.add_argument("--servo", action="store_true",
                        help="also drive the simulated servos with the sent chunks and report their motion")
    parser.add_argument("--library", type=Path, help="the run's motion library (default: the default library)")
    parser.add_argument("--model", type=Path, help="the run's model file (for --scale-matching)")
    parser.add_argument("--scale-matching", default="off", choices=("off", "quantile"),
                        help="map the horizons onto the library's scale, as the demo's --scale-matching")
    parser.add_argument("--repeats", type=int, default=1,
                        help="replays per run: the first as recorded, the others with --jitter-s (seeds 1, 2, ...); "
                             "(f) of the sent motion is then pooled over every run and replay")
    parser.add_argument("--jitter-s", type=float, default=0.02,
                        help="with --repeats: move every horizon arrival and onset by up to this much (s)")
    args = parser.parse_args(argv)
    config = override(planner_config(PARAMETERS.defaults()), args.set)
    print(f"[bench] planner replay with {', '.join(args.set) or 'the node defaults'}")
    pool: list[list[StrokeTiming]] = [[], [], [], []]
    for run in args.runs:
        print(f"== {run}")
        print_onsets(run / "speech.wav", args.emphasis_min_frames)
        for repeat in range(max(args.repeats, 1)):
            sent, stressed, peaks, executed, servoed = replay(
                run, config, not args.no_onsets, not args.no_replan, args.hand_strokes, library_path=args.library,
                model_path=args.model, scale_matching=args.scale_matching, servo=args.servo,
                min_frames=args.emphasis_min_frames, jitter_s=args.jitter_s if repeat else 0.0, jitter_seed=repeat)
            report("sent" if not repeat else f"jitter {repeat}", run / "speech.wav", sent, stressed, peaks, pool)
            if servoed is not None:
                report("servo", run / "speech.wav", servoed, stressed, peaks)
            if not args.no_executed and not repeat:
                report("executed", run / "speech.wav", executed, stressed, peaks)
    if args.repeats > 1 or len(args.runs) > 1:
        print(f"[bench] sent, pooled over {len(args.runs)} runs x {max(args.repeats, 1)} replays "
              f"(jitter {args.jitter_s if args.repeats > 1 else 0} s):")
        print(f"   (f) per syllable: {pooled_text(pool[0])}; chance: {pooled_text(pool[1])}")
        print(f"   (f) per stress group: {pooled_text(pool[2])}; shifted: {pooled_text(pool[3])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
