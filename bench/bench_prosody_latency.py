"""Latency of syllable messages (issue 3 speed floor: closing trough -> published message <= 50 ms, p99).

Definition (ROS-free, "algorithmic latency").  Real speech is pushed into ProsodyStream in 10 ms chunks
(--chunk-ms; the node's default file.chunk_ms and mic.block_ms), as a microphone or an audio topic
delivers it.  For every syllable emitted online (not the last one of a file, which finish() flushes),
with t_end its closing boundary (Syllable.end_s: the trough frame's centre for a trough boundary, half a
frame before the first changed frame for a voiced/unvoiced or silence transition) and t_last the audio
time of the last sample pushed when it was emitted (Syllable.decided_at_s):

    latency = (t_last - t_end)  +  processing time of the push that emitted it

i.e. how long after the boundary was spoken the message exists, on a machine that processes each chunk
as it completes.  It includes the wait for the 10 ms chunk holding the deciding sample, but no transport.
The processing time is the wall-clock time of that push, the least over --repeats runs (this machine is
shared: single runs include time the OS gave to other processes; their p99 is printed too).
Printed: p50 / p95 / p99 / max, split by boundary kind, per sample rate, and the look-ahead parts:
  * the audio look-ahead t_last - t_end as a histogram: it is made of the frames after the boundary the
    segmenter needed (for a trough, the rise after it), the analysis windows of the last of them (pitch
    20 ms, intensity 30 ms after the frame centre at 75 Hz) and the pitch path's voicing decision
    (consensus of the live paths, or the best path segment_voicing_lag_s after the frame).  A trough closed
    by the frame n frames after it waits 10 n ms plus that frame's levels: a lower bound from its window's
    samples so far proves the rise from about 20 ms after its centre, else the whole window (30 ms); neither
    its voicing nor that of the frames between is needed, only their levels (at a trough the live paths
    usually agree a frame is voiced only one frame after its pitch window ends, 30 ms after its centre),
    though the trough frame's own voicing is: so mostly 30 / 40 / 50 ms for n = 1 / 2 / 3.  Chunks that
    start on the frame grid and divide 10 ms (--chunk-ms 5, 2, 1) gain little over 10 ms ones: the bounds
    rarely prove a rise between 20 and 30 ms.
Speech positions relative to the 10 ms frame grid are varied (--offsets: silence of 0, 3, 6, 9 ms put
before the file), and the files are also resampled (--rates), so the numbers are not those of one lucky
alignment.  A syllable's message is emitted before the pitch of its last frames may be decided; its mean
F0 then uses their provisional F0 (stream.py).  The bench prints how far that mean is from the mean over
the finally decided track, in semitones.

End to end through the node: the node runs as its own process with source:=topic; this script publishes
gesture_interfaces/AudioStamped 10 ms chunks paced in real time and subscribes to the syllables.  For
each syllable: wall time of its arrival minus the wall time at which the chunk holding its closing trough
was published (and minus the trough's own capture time, for reference).

Usage: python bench/bench_prosody_latency.py [--speech-dir DIR] [--skip-node] [--repeats N] [--set FIELD=VALUE]
                                             [--rates 16000,22050] [--offsets-ms 0,3,6,9] [--extra-dir DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.signal import resample_poly

from prosody_audio.audio_io import load_audio
from prosody_audio.config import ProsodyConfig
from prosody_audio.features import syllable_features
from prosody_audio.stream import FrameBlock, ProsodyStream, Syllable

CHUNK_S = 0.01
REPO = Path(__file__).resolve().parent.parent


def percentiles(values_ms: list[float]) -> str:
    v = np.asarray(values_ms, dtype=np.float64)
    if v.size == 0:
        return "n=  0"
    p50, p95, p99 = np.percentile(v, [50, 95, 99])
    within = 100.0 * np.mean(v <= 50.0)
    return (f"n={v.size:4d}  p50={p50:5.1f}  p95={p95:5.1f}  p99={p99:5.1f}  max={v.max():5.1f} ms  "
            f"<=50 ms: {within:5.1f}%")


def at_trough(syllable: Syllable, step: float) -> bool:
    """Trough boundaries lie on a frame centre, transitions half a frame before one."""
    frames = syllable.end_s / step
    return abs(frames - round(frames)) < 1e-6


def frame_range(syllable: Syllable, step: float) -> tuple[int, int]:
    """Frames [start, end) of a syllable from its boundary times (inverse of stream._make_syllable)."""
    def index(t: float) -> int:
        frames = t / step
        return round(frames) if abs(frames - round(frames)) < 1e-6 else round(frames + 0.5)
    return (0 if syllable.start_s <= 0 else index(syllable.start_s)), index(syllable.end_s)


def run_stream(samples: np.ndarray, rate: int, config: ProsodyConfig) -> tuple[list[tuple[Syllable, float]],
                                                                               FrameBlock, list[float]]:
    """Push chunks of CHUNK_S; (syllable, processing ms of the emitting push) for the online-emitted ones, all
    frames, and every push's processing time."""
    step = max(1, round(CHUNK_S * rate))
    stream = ProsodyStream(rate, config)
    emitted: list[tuple[Syllable, float]] = []
    blocks: list[FrameBlock] = []
    push_ms: list[float] = []
    for first in range(0, samples.size, step):
        start = time.perf_counter()
        syllables, block = stream.push(samples[first : first + step])
        elapsed_ms = 1e3 * (time.perf_counter() - start)  # perf_counter: wall clock
        push_ms.append(elapsed_ms)
        blocks.append(block)
        emitted += [(s, elapsed_ms) for s in syllables]
    _, block = stream.finish()  # the last syllable of a file is flushed by finish(), not decided online
    blocks.append(block)
    return emitted, FrameBlock.concatenate(blocks), push_ms


def algorithmic_latency(files: list[Path], repeats: int, config: ProsodyConfig, rates: list[int],
                        offsets_ms: list[int]) -> list[float]:
    step = config.time_step_s
    total: dict[str, list[float]] = defaultdict(list)
    by_rate: dict[int, list[float]] = defaultdict(list)
    by_file: dict[str, list[float]] = defaultdict(list)
    lookahead: dict[str, dict[int, int]] = {"trough": defaultdict(int), "transition": defaultdict(int)}
    processing_ms: list[float] = []
    single_run_ms: list[float] = []
    push_ms: list[float] = []
    f0_diff_st: list[float] = []
    for path in files:
        original, original_rate = load_audio(path)
        for rate in [r or original_rate for r in rates]:
            g = math.gcd(rate, original_rate)
            resampled = original if rate == original_rate else resample_poly(original, rate // g, original_rate // g)
            for offset in offsets_ms:
                samples = np.concatenate((np.zeros(round(offset * 1e-3 * rate)), resampled))
                runs = [run_stream(samples, rate, config) for _ in range(max(1, repeats))]
                emitted, frames, _ = runs[0]  # the audio-time part is deterministic
                fastest = [min(run[0][i][1] for run in runs) for i in range(len(emitted))]
                for run in runs:
                    push_ms += run[2]
                    single_run_ms += [ms for _, ms in run[0]]
                for (syllable, _), ms in zip(emitted, fastest, strict=True):
                    latency = 1e3 * (syllable.decided_at_s - syllable.end_s) + ms
                    kind = "trough" if at_trough(syllable, step) else "transition"
                    total[kind].append(latency)
                    by_rate[rate].append(latency)
                    by_file[path.name].append(latency)
                    processing_ms.append(ms)
                    lookahead[kind][5 * round(200 * (syllable.decided_at_s - syllable.end_s))] += 1
                    a, b = frame_range(syllable, step)
                    final = syllable_features(frames.f0_hz[a:b], frames.intensity_db[a:b], step).mean_f0_hz
                    if math.isfinite(final) and math.isfinite(syllable.mean_f0_hz):
                        f0_diff_st.append(abs(12.0 * math.log2(syllable.mean_f0_hz / final)))
    every = total["trough"] + total["transition"]
    stream_16k = ProsodyStream(16000, config)
    print(f"speech: {len(files)} files x rates {rates} x offsets {offsets_ms} ms, {1e3 * CHUNK_S:g} ms chunks")
    print(f"analysis windows complete {1e3 * stream_16k.window_latency_s:.1f} ms after a frame centre (16 kHz); "
          f"per-frame output (pitch decided) at most {1e3 * stream_16k.latency_s:.0f} ms after it")
    print("algorithmic latency, closing boundary (Syllable.end_s) -> emitted (decided_at_s - end_s + processing):")
    print(f"  all syllables:           {percentiles(every)}   floor p99 <= 50 ms")
    print(f"  at an intensity trough:  {percentiles(total['trough'])}")
    print(f"  at a voicing/silence transition: {percentiles(total['transition'])}")
    for rate, values in sorted(by_rate.items()):
        print(f"  {rate:5d} Hz:                {percentiles(values)}")
    for name, values in sorted(by_file.items()):
        print(f"  {name[:24]:24s}  {percentiles(values)}")
    for kind in ("trough", "transition"):
        print(f"  audio look-ahead t_last - t_end at a {kind} (ms: count): "
              + ", ".join(f"{k}: {n}" for k, n in sorted(lookahead[kind].items())))
    print(f"  processing time of the emitting push, least of {max(1, repeats)} runs: {percentiles(processing_ms)}")
    print(f"    the same, single runs:                  {percentiles(single_run_ms)}")
    print(f"  every {1e3 * CHUNK_S:g} ms push, single runs:            {percentiles(push_ms)}")
    diffs = np.asarray(f0_diff_st)
    largest = diffs.max() if diffs.size else 0.0
    print(f"message mean F0 (provisional F0 of pending frames) vs the mean over the finally decided frames: "
          f"{np.count_nonzero(diffs > 1e-9)} of {diffs.size} syllables differ, max {largest:.3f} semitones")
    return every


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
    global CHUNK_S
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speech-dir", type=Path, default=REPO.parent / "shared" / "data" / "speech")
    parser.add_argument("--repeats", type=int, default=5, help="timing repetitions of the ROS-free part")
    parser.add_argument("--skip-node", action="store_true", help="only the ROS-free algorithmic latency")
    parser.add_argument("--rates", default="16000,8000,22050,44100,48000",
                        help="sample rates the speech is resampled to (comma-separated; the first is the floor's)")
    parser.add_argument("--offsets-ms", default="0,3,6,9",
                        help="silence put before each file, moving the speech against the 10 ms frame grid")
    parser.add_argument("--extra-dir", type=Path, action="append", default=[],
                        help="more .wav files (e.g. espeak-ng speech), reported separately")
    parser.add_argument("--chunk-ms", type=float, default=10.0,
                        help="audio chunk pushed at a time (the node's file.chunk_ms / mic.block_ms)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a ProsodyConfig field (numbers), e.g. --set pitch_path_lag_s=0.02")
    args = parser.parse_args()
    CHUNK_S = args.chunk_ms * 1e-3
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = float(value)
    config = ProsodyConfig(**overrides)
    config.validate()
    files = sorted(args.speech_dir.glob("*.wav"))
    if not files:
        sys.exit(f"no .wav files in {args.speech_dir}")
    rates = [int(r) for r in args.rates.split(",")]
    offsets = [int(o) for o in args.offsets_ms.split(",")]
    print(f"speech: {', '.join(f.name for f in files)}; config overrides: {overrides or 'none'}")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (processing times include other jobs')")
    print(f"== real speech as given ({rates[0]} Hz; the floor) ==")
    floor = algorithmic_latency(files, args.repeats, config, rates[:1], [0])
    print(f"== the same speech moved against the frame grid by {offsets} ms ==")
    shifted = algorithmic_latency(files, args.repeats, config, rates[:1], offsets)
    if len(rates) > 1:
        print(f"== the same speech resampled ({1e3 * CHUNK_S:g} ms chunks of round({CHUNK_S:g} * rate) samples) ==")
        algorithmic_latency(files, 1, config, rates[1:], offsets)
    for extra in args.extra_dir:
        extra_files = sorted(extra.glob("*.wav"))
        print(f"== {extra} ({len(extra_files)} files, at their own rate) ==")
        algorithmic_latency(extra_files, 1, config, [0], offsets)
    for label, values in (("as given", floor), (f"moved by {offsets} ms", shifted)):
        p50, p99 = np.percentile(values, [50, 99])
        print(f"FLOOR closing boundary -> message, real speech {label}: p50 {p50:.1f} ms, p99 {p99:.1f} ms "
              f"({'meets' if p99 <= 50.0 else 'MISSES'} p99 <= 50 ms)")
    if not args.skip_node:
        node_latency(files, overrides)


if __name__ == "__main__":
    main()
