"""Benchmark of the gesture_model node (issue 5, "The node"; Levine 2009, sections 5.5 and 7.1).

Run:  .venv/bin/python bench/bench_model_node.py [--model PATH] [--syllables 60] [--steps 3000]

1. In process: the time of one online grid step (decode the completed step + build the horizon, the
   node's per-step work without ROS) and of one syllable (validate + add + horizon with the heard partial
   step), p50/p99 over many repetitions, for the model given (default: a 48-state, c_x = 3 remapped HMM
   trained here on 12 minutes sampled from gesture_model.models.synthetic_hmm — the report's size).
2. Over DDS: the node is started as a process (``python -m gesture_model.model_node``); this script
   publishes SyllableProsody messages at 4 per second and measures, for each one, the wall time from
   publish to the arrival of the first MotionHorizon whose ``last_syllable_seq`` is that syllable's.
   Both processes run on this machine (localhost discovery, the domain of ROS_DOMAIN_ID).
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gesture_model.model_io import load_model, read_metadata, save_model
from gesture_model.models import LatentStateModel, RemappedGaussianHMM
from gesture_model.models.synthetic_hmm import GroundTruthHMM
from gesture_model.online_grid import OnlineGrid, Syllable
from gesture_model.online_synthesis import OnlineSynthesizer

NS = 1_000_000_000


def percentiles_us(seconds: list[float]) -> str:
    values = np.array(seconds) * 1e6
    return f"p50 {np.percentile(values, 50):7.1f} us  p99 {np.percentile(values, 99):7.1f} us  (n={values.size})"


def bench_model() -> tuple[Path, LatentStateModel, float]:
    xs, ys, _ = GroundTruthHMM.random(48, seed=0).sample(12, 180, seed=1)
    model = RemappedGaussianHMM(n_states=48, input_context=3).fit(xs, ys)
    path = Path(tempfile.mkdtemp(prefix="bench_model_node_")) / "bench48.npz"
    save_model(model, path, settings={"steps_per_second": 3.0, "prosody_features": "raw", "silence_floor": 40.0})
    return path, model, 40.0


def in_process(model: LatentStateModel, floor_db: float, steps: int, horizon_steps: int) -> None:
    """Time what the node does per event: a syllable, a step tick in speech, a step tick in silence."""
    rng = np.random.default_rng(0)
    grid = OnlineGrid(floor_db, float(model.input_mean_[0]), lateness_s=0.8)
    synthesizer = OnlineSynthesizer(model, grid, "alpha", horizon_steps, silence_timeout_s=1.0)
    syllable_times, speech_tick_times, silence_tick_times, decoder_times = [], [], [], []
    for k in range(steps):
        # speech: one 0.25 s syllable per step, published 10 ms after its end; its arrival closes the
        # previous step (nothing can add to it any more), so the decode happens here
        syllable = Syllable(k / 3, k / 3 + 0.25, float(rng.uniform(100, 250)), float(rng.normal(0, 150)),
                            float(rng.uniform(55, 80)), 1.0, seq=k)
        begin = time.perf_counter()
        synthesizer.add_syllable(syllable, k / 3 + 0.26)
        synthesizer.horizon(k / 3 + 0.26)
        syllable_times.append(time.perf_counter() - begin)
        begin = time.perf_counter()
        synthesizer.tick(k / 3 + 0.3)
        synthesizer.horizon(k / 3 + 0.3)
        speech_tick_times.append(time.perf_counter() - begin)
    decoded = synthesizer.steps_decoded
    end = steps / 3 + 2.0
    for k in range(steps):
        # silence: the timer closes one step by the clock and the horizon assumes the silence continues
        now = end + k / 3
        begin = time.perf_counter()
        synthesizer.tick(now)
        synthesizer.horizon(now)
        silence_tick_times.append(time.perf_counter() - begin)
    assert synthesizer.restarts == 0 and decoded >= steps - 2, (synthesizer.restarts, decoded)
    assert synthesizer.steps_decoded - decoded >= steps, synthesizer.steps_decoded - decoded
    x = np.array([150.0, 10.0, 65.0])
    for _ in range(steps):
        begin = time.perf_counter()
        synthesizer.decoder.step(x)
        decoder_times.append(time.perf_counter() - begin)
    print(f"OnlineDecoder.step alone (one online step, alpha):               {percentiles_us(decoder_times)}")
    print(f"syllable: validate + add + decode closed step + horizon:           {percentiles_us(syllable_times)}")
    print(f"step tick in speech: horizon from the transition model:           {percentiles_us(speech_tick_times)}")
    print(f"step tick in silence: decode 1 step + {horizon_steps}-step silence horizon:     "
          f"{percentiles_us(silence_tick_times)}")


def over_dds(model_path: Path, n_syllables: int, horizon_steps: int) -> None:
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from gesture_interfaces.msg import MotionHorizon, SyllableProsody

    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    node_process = subprocess.Popen(
        [sys.executable, "-m", "gesture_model.model_node", "--ros-args", "-p", f"model_path:={model_path}",
         "-p", f"horizon_steps:={horizon_steps}"], env=os.environ.copy(), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    peer = rclpy.create_node("bench_model_node_peer")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    arrivals: dict[int, float] = {}

    def on_horizon(message: MotionHorizon) -> None:
        arrivals.setdefault(int(message.last_syllable_seq), time.perf_counter())

    peer.create_subscription(MotionHorizon, "horizon", on_horizon, qos)
    publisher = peer.create_publisher(SyllableProsody, "syllables", qos)
    executor = SingleThreadedExecutor()
    executor.add_node(peer)

    def spin_until(condition: object, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not condition():  # type: ignore[operator]
            executor.spin_once(timeout_sec=0.002)
        return bool(condition())  # type: ignore[operator]

    try:
        if not spin_until(lambda: arrivals and publisher.get_subscription_count() > 0, 30.0):
            raise RuntimeError("the node did not come up")
        arrivals.clear()
        rng = np.random.default_rng(1)
        sent: dict[int, float] = {}
        for seq in range(1, n_syllables + 1):
            now = peer.get_clock().now().nanoseconds
            message = SyllableProsody()
            message.seq = seq
            message.start = Time(sec=(now - NS // 4) // NS, nanosec=(now - NS // 4) % NS)
            message.end = message.peak = message.header.stamp = Time(sec=now // NS, nanosec=now % NS)
            message.mean_f0_hz, message.mean_df0_dt_hz_per_s = float(rng.uniform(100, 250)), 0.0
            message.mean_intensity_db, message.voiced_fraction = float(rng.uniform(55, 80)), 1.0
            sent[seq] = time.perf_counter()
            publisher.publish(message)
            spin_until(lambda: False, 0.25)
        spin_until(lambda: all(s in arrivals for s in sent), 2.0)
        latencies = [arrivals[s] - sent[s] for s in sent if s in arrivals]
        print(f"DDS publish -> horizon with that syllable: {percentiles_us(latencies)}; "
              f"{len(sent) - len(latencies)} of {len(sent)} without a horizon")
    finally:
        node_process.send_signal(signal.SIGINT)
        node_process.communicate(timeout=10)
        peer.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, default=None, help="model file (default: a 48-state bench model)")
    parser.add_argument("--syllables", type=int, default=60)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--horizon-steps", type=int, default=9)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    if args.model is None:
        path, model, floor = bench_model()
    else:
        path, model = args.model, load_model(args.model)
        floor = float(read_metadata(path).settings["silence_floor"])
        assert isinstance(model, LatentStateModel), "the node needs an HMM-family model"
    print(f"model: {path} ({type(model).__name__}, {model.n_states} states, c_x={model.input_context})")
    in_process(model, floor, args.steps, args.horizon_steps)
    over_dds(path, args.syllables, args.horizon_steps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
