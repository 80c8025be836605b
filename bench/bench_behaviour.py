"""Behaviour of the character on real speech: rest in pauses, beat with the speech, vary, whole body, rest at the end.

    source scripts/env.sh
    python bench/bench_behaviour.py RUN [RUN ...]              # demo output folders (speech.wav + bag/)
    python bench/bench_behaviour.py --wav SPEECH.wav --bag BAG  # one recording and the bag of its run
    python bench/bench_behaviour.py --demo default --demo /work/shared/data/speech/jfk.wav -o output/behaviour
                                                                # run scripts/demo.sh on each first, one at a time

Prints, per recording, the metrics of :mod:`gesture_bag.behaviour` (definitions in its docstring) beside the
floors, then one summary row per recording (markdown, for the README), with the git commit measured.

Time axes: the speech is the WAV the prosody node read (a demo's ``speech.wav``: the input mixed to mono with
1.5 s of silence appended); the motion is the bag's ``/joint_states`` (the simulator's executed joint angles
and velocities, ``header.stamp`` in ROS time). The prosody node maps audio time to ROS time through one
anchor (audio t = 0 <-> the node clock when the file started), so ``SyllableProsody.start`` minus that
syllable's start in the same analysis replayed offline on the WAV is the ROS time of audio t = 0, the same
for every syllable (``run_analysis.audio_origin_ns``, the demo's own alignment of video and sound; the
largest deviation among the syllables is printed). Joint-state stamps minus that origin are audio seconds.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from gesture_bag.behaviour import (
    MOTION_STEP_S,
    BehaviourReport,
    Floors,
    MotionStream,
    StrokeTiming,
    arm_speed,
    chance_times,
    evaluate_behaviour,
    grouped_stroke_timing,
    joint_groups,
    shifted_stroke_timing,
    stressed_syllables,
    stroke_timing,
)
from gesture_bringup import demo, run_analysis
from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose
from gesture_motion.joint_limits import load_joint_limits

REPO = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Recording:
    label: str
    wav: Path
    bag: Path


def aligned_motion(wav: Path, bag: Path) -> tuple[MotionStream, float, np.ndarray, np.ndarray]:
    """The bag's /joint_states on the WAV's time axis, the alignment's largest deviation (s), and the
    intensity peaks (audio s) of the stressed syllables and of all the bag's /speech/syllables."""
    run = run_analysis.load_run(bag)
    if run.syllables.seq.size == 0:
        raise SystemExit(f"{bag}: no /speech/syllables recorded, so audio and ROS time cannot be aligned")
    js = run.joint_states
    if js.stamp_ns.size < 2:
        raise SystemExit(f"{bag}: {js.stamp_ns.size} /joint_states recorded; the simulator did not run")
    seqs, starts = demo.offline_syllable_starts(wav)
    origin_ns, deviation_s = run_analysis.audio_origin_ns(run.syllables.seq, run.syllables.start_ns, seqs, starts)
    order = np.argsort(js.stamp_ns, kind="stable")
    times = (js.stamp_ns[order] - origin_ns) / 1e9
    peaks = (run.syllables.peak_ns - origin_ns) / 1e9
    stressed = stressed_syllables(peaks, run.syllables.mean_intensity_db)
    return MotionStream(times, js.names, js.positions[order], js.velocities[order]), deviation_s, stressed, peaks


def stroke_measures(stressed: np.ndarray, peaks: np.ndarray, times_s: np.ndarray,
                    speed: np.ndarray) -> tuple[StrokeTiming, ...]:
    """(f) per stressed syllable and its control at every 0.1 s, then per stress group and its shifted control."""
    return (stroke_timing(stressed, times_s, speed), stroke_timing(chance_times(peaks), times_s, speed),
            grouped_stroke_timing(stressed, times_s, speed), shifted_stroke_timing(stressed, times_s, speed))


def measure(recording: Recording) -> tuple[BehaviourReport, tuple[StrokeTiming, ...], float]:
    """The metrics, (f) as :func:`stroke_measures`, and the alignment's deviation."""
    samples, rate = sf.read(recording.wav, dtype="float64", always_2d=True)
    motion, deviation, stressed, peaks = aligned_motion(recording.wav, recording.bag)
    actuated = load_joint_limits(default_urdf_path(), default_limits_path()).names
    missing = [n for n in actuated if n not in motion.names]
    if missing:
        raise SystemExit(f"{recording.bag}: /joint_states lacks the character's joints {missing}")
    arm, axial = joint_groups(actuated)
    uniform = motion.resampled(MOTION_STEP_S)
    speed = arm_speed(uniform, arm)
    strokes = stroke_measures(stressed, peaks, uniform.times_s, speed)
    report = evaluate_behaviour(samples.mean(axis=1), int(rate), motion, load_rest_pose(), arm, axial)
    return report, strokes, deviation


def verdict(ok: bool | None) -> str:
    return {True: "pass", False: "FAIL", None: "n/a"}[ok]


def fmt(value: float, spec: str = ".2f") -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def settle_text(report: BehaviourReport) -> str:
    s = report.settling
    if s.settle_s is not None:
        return f"{s.settle_s:.2f} s"
    return f"never (bag ends {s.observed_s:.1f} s after speech; {s.final_pose_distance:.2f} rad from rest)"


def print_recording(recording: Recording, report: BehaviourReport, strokes: tuple[StrokeTiming, ...],
                    deviation_s: float, floors: Floors) -> None:
    sp, pa, co, va, wb = report.speech, report.pause, report.coupling, report.variety, report.whole_body
    checks = report.checks(floors)
    print(f"\n== {recording.label}: {recording.wav} + {recording.bag}")
    print(f"   speech {sp.start_s:.2f}-{sp.end_s:.2f} s (span {sp.span_s:.1f} s, speech time "
          f"{sp.speech_time_s:.1f} s), "
          f"{pa.n_pauses} pauses >= 0.3 s ({', '.join(f'{a:.2f}-{b:.2f}' for a, b in sp.pauses) or 'none'}); "
          f"threshold {sp.threshold_db:.1f} dB; audio/ROS alignment deviation {deviation_s * 1e3:.3f} ms")
    rows = [
        ("(a) pause/speech arm speed", f"<= {floors.max_pause_ratio}",
         f"{fmt(pa.ratio)} ({fmt(pa.pause_speed)} / {fmt(pa.speech_speed)} rad/s, {pa.pause_s:.1f} s of pause)",
         checks["a_pause_ratio"]),
        ("(b) envelope-speed r, lag", f">= {floors.min_correlation} at 0-0.6 s",
         f"{fmt(co.best_r)} at {fmt(co.best_lag_s, '.1f')} s (r by lag: "
         + " ".join(fmt(r) for r in co.r_by_lag) + ")", checks["b_correlation"]),
        ("(c) end of speech -> rest", f"<= {floors.max_settle_s} s", settle_text(report), checks["c_settle"]),
        ("(d) pose clusters / 10 s", f">= {floors.min_clusters_per_10s}",
         f"{fmt(va.clusters_per_10s, '.1f')} ({va.n_clusters} clusters of {va.n_minima} speed minima)",
         checks["d_clusters"]),
        ("(d) top-two cluster share", f"< {floors.max_top_two_share:.0%}", fmt(va.top_two_share * 100, ".0f") + " %",
         checks["d_top_two"]),
        ("(d) loop share", "(reported)", fmt(va.loop_share * 100, ".0f") + " %", None),
        ("(e) torso+neck+head share", f">= {floors.min_axial_share:.0%}",
         f"{fmt(wb.axial_share * 100, '.1f')} % ({wb.axial_rad:.1f} of {wb.total_rad:.1f} rad)",
         checks["e_axial_share"]),
        ("(f) stroke after stress", "(reported)", stroke_text(strokes[0]), None),
        ("(f) control: any time", "(chance level)", stroke_text(strokes[1], "times"), None),
        ("(f) stroke per stress group", "(reported)", stroke_text(strokes[2], "stress groups"), None),
        ("(f) control: groups shifted", "(chance level)", stroke_text(strokes[3], "shifted groups"), None),
    ]
    for name, floor, measured, ok in rows:
        mark = "" if ok is None and floor.startswith("(") else verdict(ok)
        print(f"   {name:28s} {floor:22s} {measured:60s} {mark}")


def stroke_text(strokes: StrokeTiming, what: str = "stressed syllables") -> str:
    return (f"median lag {fmt(strokes.median_lag_s)} s, {fmt(strokes.on_time_share * 100, '.0f')} % within "
            f"0.2 s ({strokes.n_with_stroke} of {strokes.n_stressed} {what} with a stroke)")


def strokes_cell(on_stress: StrokeTiming, control: StrokeTiming) -> str:
    """(f) as the README's tables give it: median lag, share within 0.2 s (the control's)."""
    return (f"{fmt(on_stress.median_lag_s)} s, {fmt(on_stress.on_time_share * 100, '.0f')} % "
            f"({fmt(control.median_lag_s)} s, {fmt(control.on_time_share * 100, '.0f')} %)")


def summary_row(label: str, report: BehaviourReport, strokes: tuple[StrokeTiming, ...]) -> str:
    pa, co, va, wb = report.pause, report.coupling, report.variety, report.whole_body
    settle = f"{report.settling.settle_s:.2f} s" if report.settling.settle_s is not None else "never"
    return (f"| {label} | {report.speech.span_s:.1f} s, {pa.n_pauses} | {fmt(pa.ratio)} | "
            f"{fmt(co.best_r)} at {fmt(co.best_lag_s, '.1f')} s | {settle} | {fmt(va.clusters_per_10s, '.1f')} | "
            f"{fmt(va.top_two_share * 100, '.0f')} % | {fmt(va.loop_share * 100, '.0f')} % | "
            f"{fmt(wb.axial_share * 100, '.1f')} % | {strokes_cell(strokes[0], strokes[1])} | "
            f"{strokes_cell(strokes[2], strokes[3])} |")


def run_demo(source: str, output: Path) -> Recording:
    """``bash scripts/demo.sh`` on the project's utterance ("default") or a WAV, into output/<name>."""
    name = "utterance" if source == "default" else Path(source).stem
    out = output / name
    command = ["bash", str(REPO / "scripts" / "demo.sh"), "-o", str(out)]
    if source != "default":
        command += ["--wav", str(Path(source).resolve())]
    print(f"[bench] {' '.join(command)}", flush=True)
    if subprocess.run(command, cwd=REPO).returncode != 0:
        raise SystemExit(f"[bench] the demo failed on {source}; see {out / 'nodes.log'}")
    return Recording(name, out / "speech.wav", out / "bag")


def git_commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, check=True).stdout.strip()
        return head + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="*", type=Path, help="demo output folders (each with speech.wav and bag/)")
    parser.add_argument("--wav", type=Path, help="the speech the prosody node read (with --bag)")
    parser.add_argument("--bag", type=Path, help="the bag of that run (with --wav)")
    parser.add_argument("--demo", action="append", default=[],
                        help="run scripts/demo.sh first on 'default' (the project's utterance) or a WAV; repeatable")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "output" / "behaviour",
                        help="where --demo runs write (one folder per input)")
    args = parser.parse_args(argv)
    if (args.wav is None) != (args.bag is None):
        parser.error("--wav and --bag go together")
    recordings = [Recording(run.name, run / "speech.wav", run / "bag") for run in args.runs]
    if args.wav is not None:
        recordings.append(Recording(args.wav.stem, args.wav, args.bag))
    for source in args.demo:
        recordings.append(run_demo(source, args.output))
    if not recordings:
        parser.error("give demo output folders, --wav/--bag, or --demo")
    for recording in recordings:
        for path in (recording.wav, recording.bag):
            if not path.exists():
                parser.error(f"{recording.label}: {path} does not exist")
    floors = Floors()
    print(f"[bench] behaviour benchmark at commit {git_commit()}, load average "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    rows = []
    for recording in recordings:
        report, strokes, deviation = measure(recording)
        print_recording(recording, report, strokes, deviation, floors)
        rows.append(summary_row(recording.label, report, strokes))
    print("\n| recording | speech span, pauses | (a) pause/speech | (b) r at lag | (c) rest after speech | "
          "(d) clusters/10 s | (d) top two | (d) loop | (e) torso+neck+head | (f) per syllable (chance) | "
          "(f) per stress group (shifted) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| floor | | <= {floors.max_pause_ratio} | >= {floors.min_correlation} at 0-0.6 s | "
          f"<= {floors.max_settle_s} s | >= {floors.min_clusters_per_10s:.0f} | < {floors.max_top_two_share:.0%} | "
          f"| >= {floors.min_axial_share:.0%} | | |")
    for row in rows:
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
