"""Lockstep replay of a long bag: real-time factor, load, and whether the output is the same every time.

    source scripts/env.sh && python bench/bench_lockstep_replay.py [--minutes 10] [--runs 3] [--rates 0 50]
        [--hogs 2] [--skip-ros]

The bag is the project's own utterance (``gesture_bringup.demo.default_utterance(4)``, espeak-ng, ~15 s)
analysed once by the prosody node's pipeline and repeated to ``--minutes`` of speech
(:func:`gesture_bag.speech_bag.speech_bag`; made once under ``output/bench_lockstep/``). Then:

* ``--runs`` lockstep replays through the model and planner nodes (``gesture-bag-lockstep``'s
  :func:`gesture_bringup.lockstep.run_lockstep`) at each of ``--rates`` (0 = as fast as the CPU allows;
  R > 0 caps it at R x real time), each printing its real-time factor (bag seconds per wall second of the
  replay itself, start-up not included; and per CPU second of the process, which other jobs change
  least), the planner's share (its ticks' CPU time per streamed point), the load average before and
  after, and the sha256 of the
  horizons and trajectories;
* with ``--hogs N``, the same again with N busy-loop processes beside it (``python -c 'while True: pass'``,
  ended by their pid afterwards);
* the in-process replay of the model (:func:`gesture_bag.lockstep_replay.replay_model`, no DDS): its
  real-time factor (wall and CPU time) and whether its horizons' sha256 is the ROS replays'.

The last line says whether every digest agreed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import soundfile as sf

from gesture_bag.lockstep_replay import HORIZON_TOPIC, TRAJECTORY_TOPIC, read_replayed, replay_model
from gesture_bag.speech_bag import speech_bag
from gesture_bringup import demo
from gesture_bringup.lockstep import default_config, read_node_parameters, run_lockstep

REPO = Path(__file__).resolve().parent.parent


def make_bag(minutes: float, folder: Path) -> Path:
    wav = demo.default_utterance(4)
    samples, rate = sf.read(wav)
    repeats = max(1, round(minutes * 60 / (len(samples) / rate)))
    path = folder / f"utterance_x{repeats}"
    if not (path / "metadata.yaml").is_file():
        speech_bag(samples, rate, path, repeats=repeats, overwrite=True)
    return path


def start_hogs(n: int) -> list[subprocess.Popen[bytes]]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def stop_hogs(hogs: list[subprocess.Popen[bytes]]) -> None:
    for hog in hogs:
        hog.kill()
        hog.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the bag's speech")
    parser.add_argument("--runs", type=int, default=3, help="lockstep replays per rate")
    parser.add_argument("--rates", type=float, nargs="+", default=[0.0], help="0 = uncapped")
    parser.add_argument("--hogs", type=int, default=0, help="also replay once per rate beside this many busy loops")
    parser.add_argument("--skip-ros", action="store_true", help="only the in-process model replay")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "output" / "bench_lockstep")
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    demo.ensure_assets()
    bag = make_bag(args.minutes, args.output)
    syllables = len(read_replayed(bag))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; bag {bag}: {syllables} syllables",
          flush=True)
    digests: set[tuple[str, str]] = set()
    horizon_digests: set[str] = set()
    runs = [(rate, 0) for rate in args.rates for _ in range(args.runs)] + [(rate, args.hogs) for rate in args.rates
                                                                          if args.hogs]
    for rate, hogs in [] if args.skip_ros else runs:
        busy = start_hogs(hogs)
        try:
            result = run_lockstep(bag, rate=rate)
        finally:
            stop_hogs(busy)
        digests.add((result.digests[HORIZON_TOPIC], result.digests[TRAJECTORY_TOPIC]))
        horizon_digests.add(result.digests[HORIZON_TOPIC])
        print(f"ROS lockstep, rate {'uncapped' if rate == 0 else f'{rate:g}x cap'}, {hogs} CPU hogs: "
              f"{result.replayed_s:.1f} s of bag in {result.wall_s:.2f} s = {result.real_time_factor:.1f}x real time, "
              f"CPU {result.cpu_s:.2f} s = {result.cpu_real_time_factor:.1f}x, planner ticks "
              f"{result.planner_us_per_point:.0f} us CPU per streamed point "
              f"(start-up {result.startup_s:.1f} s; load average {result.load_before:.2f} before, "
              f"{result.load_after:.2f} after); {result.counts[HORIZON_TOPIC]} horizons, "
              f"{result.counts[TRAJECTORY_TOPIC]} trajectories; sha256 horizons {result.digests[HORIZON_TOPIC][:16]}, "
              f"trajectories {result.digests[TRAJECTORY_TOPIC][:16]}, both {result.digest[:16]}", flush=True)
    model_params = read_node_parameters(default_config("gesture_model.yaml"), "gesture_model")
    tick = float(read_node_parameters(default_config("motion_planner.yaml"), "motion_planner")["lookahead_s"])
    load = os.getloadavg()[0]
    started, cpu = time.perf_counter(), time.process_time()
    replay = replay_model(bag, model_params, tick)
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    horizon = replay.digest.hexdigest()
    print(f"in-process model replay (no DDS): {replay.replayed_s:.1f} s of bag in {wall:.2f} s = "
          f"{replay.replayed_s / wall:.1f}x real time, CPU {cpu:.2f} s = {replay.replayed_s / cpu:.1f}x, "
          f"model file load included (load average {load:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after); {len(replay.horizons)} horizons, sha256 {horizon[:16]}", flush=True)
    if args.skip_ros:
        return 0
    same = len(digests) == 1 and horizon_digests == {horizon}
    print(f"{len(runs)} ROS replays: {len(digests)} distinct (horizons, trajectories) digest(s); in-process horizons "
          f"{'equal' if horizon_digests == {horizon} else 'DIFFER from'} the ROS replays' -> "
          f"{'IDENTICAL' if same else 'NOT IDENTICAL'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
