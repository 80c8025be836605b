"""Latency of syllable messages (issue 3 speed floor: closing trough -> published message <= 50 ms).

1. Algorithmic latency, ROS-free: real speech pushed into ProsodyStream in 10 ms chunks (as a microphone
   or an audio topic delivers it). For each syllable: (decided_at_s - end_s), the audio that had to
   arrive after its closing trough before it was emitted, plus the measured processing time of the push
   that emitted it.
2. End to end through the node: the node runs as its own process with source:=topic; this script
   publishes gesture_interfaces/AudioStamped 10 ms chunks paced in real time and subscribes to the
   syllables. For each syllable: wall time of its arrival minus the wall time at which the chunk holding
   its closing trough was published (and minus the trough's own capture time, for reference).

Usage: python bench/bench_prosody_latency.py [--speech-dir DIR] [--skip-node] [--repeats N] [--set FIELD=VALUE]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from prosody_audio.audio_io import load_audio
from prosody_audio.config import ProsodyConfig
from prosody_audio.stream import ProsodyStream

CHUNK_S = 0.01
REPO = Path(__file__).resolve().parent.parent


def percentiles(values_ms: list[float]) -> str:
    v = np.asarray(values_ms)
    p50, p99 = np.percentile(v, [50, 99])
    within = 100.0 * np.mean(v <= 50.0)
    return f"n={v.size:3d}  p50={p50:6.1f} ms  p99={p99:6.1f} ms  max={v.max():6.1f} ms  <=50 ms: {within:5.1f}%"


def algorithmic_latency(files: list[Path], repeats: int, config: ProsodyConfig) -> None:
    lookahead_ms: list[float] = []
    segmenter_wait_ms: list[float] = []
    processing_ms: list[float] = []
    total_ms: list[float] = []
    push_ms: list[float] = []
    for path in files:
        samples, rate = load_audio(path)
        step = round(CHUNK_S * rate)
        for _ in range(repeats):
            stream = ProsodyStream(rate, config)
            for first in range(0, samples.size, step):
                start = time.perf_counter()
                syllables, _ = stream.push(samples[first : first + step])
                elapsed_ms = 1e3 * (time.perf_counter() - start)
                push_ms.append(elapsed_ms)
                for syllable in syllables:
                    ahead = 1e3 * (syllable.decided_at_s - syllable.end_s)
                    lookahead_ms.append(ahead)
                    # the first frame after the boundary (centre end_s + half a step) must be final first
                    finalisation_ms = 1e3 * (stream.latency_s + 0.5 * config.time_step_s)
                    segmenter_wait_ms.append(max(0.0, ahead - finalisation_ms))
                    processing_ms.append(elapsed_ms)
                    total_ms.append(ahead + elapsed_ms)
            stream.finish()  # the last syllable of a file is flushed by finish(), not decided online
    print(f"stream latency_s (window reach + pitch path lag) = {1e3 * ProsodyStream(16000, config).latency_s:.1f} ms")
    print("algorithmic latency, closing trough -> emission (10 ms chunks):")
    print(f"  audio look-ahead (decided_at_s - end_s):  {percentiles(lookahead_ms)}")
    finalisation_ms = 1e3 * (ProsodyStream(16000, config).latency_s + 0.5 * config.time_step_s)
    print(f"    of which frame finalisation (reach + path lag + half a frame) = {finalisation_ms:.1f} ms, then")
    print(f"    segmenter wait + 10 ms chunk quantisation: {percentiles(segmenter_wait_ms)}")
    print(f"  processing time of the emitting push:     {percentiles(processing_ms)}")
    print(f"  total:                                    {percentiles(total_ms)}   floor <= 50 ms")
    print(f"  every 10 ms push:                         {percentiles(push_ms)}")


def node_latency(files: list[Path], overrides: dict[str, float]) -> None:
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from gesture_interfaces.msg import AudioInfo, AudioStamped, SyllableProsody
    from prosody_audio.audio_io import encode_pcm

    env = os.environ.copy()
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    process = subprocess.Popen(
        [sys.executable, "-m", "prosody_audio.prosody_node", "--ros-args", "-p", "source:=topic",
         *[arg for key, value in overrides.items() for arg in ("-p", f"prosody.{key}:={value}")]],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    rclpy.init()
    node = Node("latency_bench")
    arrivals: list[tuple[float, SyllableProsody]] = []
    node.create_subscription(
        SyllableProsody, "syllables", lambda m: arrivals.append((time.time(), m)),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
    )
    publisher = node.create_publisher(AudioStamped, "audio", QoSProfile(depth=100))
    try:
        deadline = time.monotonic() + 20.0
        while (publisher.get_subscription_count() < 1 or node.count_publishers("syllables") < 1) \
                and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if publisher.get_subscription_count() < 1:
            raise RuntimeError(f"prosody node did not come up: {process.stderr.read() if process.stderr else ''}")
        after_chunk_ms: list[float] = []
        after_trough_ms: list[float] = []
        for path in files:
            samples, rate = load_audio(path)
            step = round(CHUNK_S * rate)
            # 0.5 s of silence after the speech closes the last syllable the way a pause would
            chunks = [samples[first : first + step] for first in range(0, samples.size, step)]
            chunks += [np.zeros(step)] * 50
            publish_wall: list[float] = []
            arrivals.clear()
            t0 = time.time() + 0.05
            for k, chunk_samples in enumerate(chunks):
                # chunk k is complete (its last sample captured) at t0 + (k + 1) * CHUNK_S
                while time.time() < t0 + (k + 1) * CHUNK_S:
                    rclpy.spin_once(node, timeout_sec=0.0)
                message = AudioStamped()
                stamp_ns = round((t0 + k * CHUNK_S) * 1e9)
                message.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
                message.info = AudioInfo(channels=1, sample_rate=rate, sample_format="S16LE", coding_format="raw")
                message.audio.data = encode_pcm(chunk_samples, "S16LE")
                publisher.publish(message)
                publish_wall.append(time.time())
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
            for arrival, message in arrivals:
                end_s = message.end.sec + message.end.nanosec * 1e-9 - t0  # audio time of the trough
                chunk = min(int(end_s / CHUNK_S), len(publish_wall) - 1)
                after_chunk_ms.append(1e3 * (arrival - publish_wall[chunk]))
                after_trough_ms.append(1e3 * (arrival - (t0 + end_s)))
            print(f"  {path.name}: {len(arrivals)} syllables")
        print("end to end through the node (separate process, topic input paced in real time, 10 ms chunks):")
        print(f"  arrival - publish of the chunk holding the trough: {percentiles(after_chunk_ms)}")
        print(f"  arrival - capture time of the trough:             {percentiles(after_trough_ms)}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        process.terminate()
        process.wait(timeout=10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speech-dir", type=Path, default=REPO.parent / "shared" / "data" / "speech")
    parser.add_argument("--repeats", type=int, default=5, help="timing repetitions of the ROS-free part")
    parser.add_argument("--skip-node", action="store_true", help="only the ROS-free algorithmic latency")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a ProsodyConfig field (numbers), e.g. --set pitch_path_lag_s=0.02")
    args = parser.parse_args()
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = float(value)
    config = ProsodyConfig(**overrides)
    config.validate()
    files = sorted(args.speech_dir.glob("*.wav"))
    if not files:
        sys.exit(f"no .wav files in {args.speech_dir}")
    print(f"speech: {', '.join(f.name for f in files)}; config overrides: {overrides or 'none'}")
    algorithmic_latency(files, args.repeats, config)
    if not args.skip_node:
        node_latency(files, overrides)


if __name__ == "__main__":
    main()
