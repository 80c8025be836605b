"""End-to-end latency of the running node graph on real speech: (a) syllable end -> horizon, (b) horizon ->
first trajectory point planned with it, (c) syllable end -> executed motion reflects it; p50 and p99.

    source scripts/env.sh && python bench/bench_latency_e2e.py [--speech DIR] [--repeat 3] [-o output/bench_latency]

What runs: the ``demo`` graph of config/graph.yaml (prosody_audio with the file source paced in real time,
gesture_model, motion_planner with ``publish_timing``, simulator in real time, bag_recorder of every topic),
once on the real speech of ``/work/shared/data/speech/*.wav`` (ARCTIC, TIMIT, jfk, north wind, at 16 kHz,
joined with 0.8 s pauses, ``--repeat`` times: real speech, not the project's default data) and once on the
project's own espeak-ng utterance. Each run's bag is then read by :mod:`run_analysis` (see its docstring for
the exact definitions):

- (a) ``SyllableProsody.end`` -> ``header.stamp`` of the first MotionHorizon with ``last_syllable_seq >= seq``;
  includes the prosody node's look-ahead to decide the syllable's closing boundary, DDS and the model's step.
- (b) the planner's own ``~/timing`` measurement (monotonic clock inside the node): horizon callback -> the
  first streamed chunk whose points extend past what was planned before the horizon arrived.
- (c) syllable end -> start of the first motion segment chosen with a horizon that includes the syllable
  (section 7.2: the next segment is chosen ``selection_lead_s`` before the current one ends), found by
  re-running the planner's segment scheduler (:class:`motion_planner.planner.SegmentPlanner`, same library
  and configuration as the node) on the recorded horizons at their recorded arrival times, plus the servo lag
  of the simulated joints behind the commanded velocities (cross-correlation peak, :func:`run_analysis.servo_lag_s`).
  It is dominated by waiting for the current segment to end (segments last ~0.2-1.5 s).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

from gesture_bringup import demo, run_analysis
from gesture_bringup.graph_spec import load_graph
from gesture_bringup.run_graph import GraphRun

REPO = Path(__file__).resolve().parent.parent

FLOORS_MS = {"a": 100.0, "b": 50.0}


def join_speech(files: list[Path], repeat: int, output: Path, pause_s: float = 0.8, rate: int = 16000) -> Path:
    """The files one after another at ``rate`` (the shared folder mixes 16 kHz ARCTIC/TIMIT/jfk with the
    44.1 kHz north wind: each file is resampled, polyphase, to the common rate)."""
    pieces = []
    for _ in range(repeat):
        for path in files:
            samples, file_rate = sf.read(path, dtype="float64", always_2d=True)
            mono = samples.mean(axis=1)
            if file_rate != rate:
                common = math.gcd(int(file_rate), rate)
                mono = resample_poly(mono, rate // common, int(file_rate) // common)
            pieces += [mono, np.zeros(round(pause_s * rate))]
    assert rate is not None
    output.parent.mkdir(parents=True, exist_ok=True)
    sf.write(output, np.concatenate([np.zeros(rate // 2), *pieces, np.zeros(round(demo.TAIL_S * rate))]), rate,
             subtype="PCM_16")
    return output


def run_graph_on(speech: Path, out: Path) -> Path:
    """The demo graph in real time on ``speech``; returns the bag."""
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    values = {"audio_source": "file", "audio_file": str(speech), "audio_wait_for_subscribers": "2",
              "exit_when_done": "true", "bag_output": str(bag), "planner_timing": "true", "record_all_topics": "true"}
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    with (out / "nodes.log").open("w") as log:
        graph = GraphRun(load_graph(), "demo", values, demo.log_sink(log, console=False))
        try:
            graph.start(n for n in graph.argv if n != "prosody_audio")
            graph.wait_subscribed()
            graph.start(["prosody_audio"])
            reason = graph.wait_for_end()
        finally:
            graph.stop()
    if graph.exited("prosody_audio") != 0:
        raise RuntimeError(f"{reason}; see {out / 'nodes.log'}")
    return bag


def segment_choices(run: run_analysis.RunData, lookahead_s: float = 0.1, period_s: float = 0.01
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Re-run the planner's segment scheduler on the recorded horizons: (segment start ns, newest seq it saw).

    A horizon received at ROS time r is available to choices made while planning points at t >= r + lookahead
    (the node plans up to ``lookahead_s`` ahead of now every ``period_s``).
    """
    from motion_planner.default_library import load_default_library
    from motion_planner.planner import PlannerConfig, SegmentPlanner
    from motion_planner.segment_library import PARAMETER_NAMES
    from motion_planner.selection import Horizon

    planner = SegmentPlanner(load_default_library(), PlannerConfig(point_period=period_s, idle_mode="low_energy"))
    h = run.horizons
    order = np.argsort(h.receive_ns, kind="stable")
    epoch = int(run.joint_states.stamp_ns.min())
    end = int(run.joint_states.stamp_ns.max())
    seen_seq = -1
    nxt = 0
    starts, seqs = [], []
    chosen_with: dict[int, int] = {}
    last_current = None
    for t_ns in range(epoch, end, round(period_s * 1e9)):
        while nxt < order.size and h.receive_ns[order[nxt]] + lookahead_s * 1e9 <= t_ns:
            i = order[nxt]
            # the recorded means are in run_analysis.PARAMETER_FIELDS order; the planner's is PARAMETER_NAMES
            means = h.means[i][:, [run_analysis.PARAMETER_FIELDS.index(n) for n in PARAMETER_NAMES]]
            stddevs = np.zeros_like(means)
            if np.all(np.isfinite(means)):
                planner.update_horizon(Horizon(means, stddevs, (h.first_step_ns[i] - epoch) / 1e9,
                                               float(h.step_period_s[i])))
                seen_seq = max(seen_seq, int(h.last_syllable_seq[i]))
            nxt += 1
        pending_before = planner.next
        current, _ = planner.segment_at((t_ns - epoch) / 1e9)
        if planner.next is not None and planner.next is not pending_before:
            chosen_with[id(planner.next)] = seen_seq
        if current is not None and current is not last_current:
            starts.append(epoch + round(current.start_time * 1e9))
            seqs.append(chosen_with.get(id(current), -1))
            last_current = current
    return np.array(starts, dtype=np.int64), np.array(seqs, dtype=np.int64)


def reflection_latency(run: run_analysis.RunData) -> np.ndarray:
    """(c) without servo lag: per syllable, first segment chosen with a horizon that includes it, start - end."""
    starts, seqs = segment_choices(run)
    reach = np.maximum.accumulate(seqs) if seqs.size else seqs
    out = []
    for seq, end_ns in zip(run.syllables.seq, run.syllables.end_ns, strict=True):
        hit = np.searchsorted(reach, seq, side="left")
        if hit < reach.size:
            out.append((starts[hit] - end_ns) / 1e9)
    return np.array(out)


def report(label: str, run: run_analysis.RunData) -> dict[str, np.ndarray]:
    a = run_analysis.syllable_to_horizon_latency_s(run)
    b = run_analysis.planner_horizon_latency_s(run)
    lag = run_analysis.servo_lag_s(run)
    c = reflection_latency(run) + (lag if np.isfinite(lag) else 0.0)
    js = run.joint_states
    behind_ms = float(((js.receive_ns - js.stamp_ns) / 1e6).max()) if js.stamp_ns.size else float("nan")
    print(f"{label}: {run.syllables.seq.size} syllables, {run.horizons.stamp_ns.size} horizons, "
          f"{run.planner_timing.shape[0]} planner timing rows; simulator at most {behind_ms:.0f} ms behind real time")
    print(f"  (a) syllable end -> horizon:                 {run_analysis.percentiles_ms(a)}   floor p99 <= 100 ms")
    print(f"  (b) horizon -> first point planned with it:  {run_analysis.percentiles_ms(b)}   floor p99 <= 50 ms")
    print(f"  (c) syllable end -> executed motion reflects: {run_analysis.percentiles_ms(c)}   "
          f"(segment boundary + servo lag {lag * 1e3:.0f} ms)")
    return {"a": a, "b": b, "c": c}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--speech", type=Path, default=REPO.parent / "shared" / "data" / "speech")
    parser.add_argument("--repeat", type=int, default=3, help="times the speech files are joined")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "output" / "bench_latency")
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared with other work)")
    demo.ensure_assets()
    takes: list[tuple[str, Path]] = []
    files = sorted(args.speech.glob("*.wav"))
    if files:
        takes.append((f"real speech ({', '.join(f.name for f in files)} x{args.repeat})",
                      join_speech(files, args.repeat, args.output / "real_speech.wav")))
    else:
        print(f"no *.wav in {args.speech}: real-speech take skipped")
    takes.append(("project utterance (espeak-ng)", demo.default_utterance(4)))
    pooled: dict[str, list[np.ndarray]] = {"a": [], "b": [], "c": []}
    for index, (label, speech) in enumerate(takes):
        bag = run_graph_on(speech, args.output / f"take{index}")
        for key, values in report(label, run_analysis.load_run(bag)).items():
            pooled[key].append(values)
    print("pooled over the takes:")
    for key, name in (("a", "syllable end -> horizon"), ("b", "horizon -> first planned point"),
                      ("c", "syllable end -> motion reflects")):
        values = np.concatenate(pooled[key]) if pooled[key] else np.zeros(0)
        floor = FLOORS_MS.get(key)
        verdict = ""
        if floor is not None and values.size:
            verdict = "  OK" if np.percentile(values, 99) * 1e3 <= floor else f"  ABOVE the {floor:.0f} ms floor"
        print(f"  ({key}) {name:32s} {run_analysis.percentiles_ms(values)}{verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
