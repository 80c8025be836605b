"""Speed of prosody_audio on one core, with Praat (parselmouth) measured in the same run.

Usage:  python bench/bench_prosody.py [--speech-dir DIR] [--repeats 30] [--rates 8000,16000,22050,44100,48000]

Prints:
  - offline `analyze` (pitch, intensity, syllables) time per file and x real time (median and best of N);
  - parselmouth's To Pitch (ac) + To Intensity with the same settings, and the ratio of the two;
  - the same ratio (median process CPU time, ours / Praat, measured alternately) per file resampled to each
    of --rates (goal of issue 12: ours <= 0.2 of Praat's time, i.e. 5x its speed, at every rate);
  - online `ProsodyStream.push` time per 10 ms hop at 16 kHz and at 44.1 kHz: p50 / p99 / max of wall-clock
    time, and p99 of the thread's CPU time (which excludes time the OS gave to other processes); with
    --repeats >= 18 also the p99 over the pushes of each push's median over the runs (the same audio each run);
  - the library's algorithmic latency: audio time between a syllable's end boundary and the last sample
    that had been pushed when it was emitted (decided_at_s - end_s).
BLAS/FFT threads are pinned to one (OMP_NUM_THREADS=1 etc. are set before numpy is imported).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402
from scipy.signal import resample_poly  # noqa: E402

from prosody_audio.evaluation import praat_tracks  # noqa: E402
from prosody_audio.stream import ProsodyConfig, ProsodyStream, analyze  # noqa: E402

DEFAULT_SPEECH = Path(__file__).resolve().parents[2] / "shared" / "data" / "speech"


def timed(fn: object, repeats: int) -> tuple[float, float, float]:
    """(median wall, best wall, median process CPU) time of fn() over repeats, after one warm-up call.

    CPU time is what one core spent on us; wall time also counts the time the OS gave to other processes.
    """
    assert callable(fn)
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.min(wall)), float(np.median(cpu))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speech-dir", type=Path, default=DEFAULT_SPEECH)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--rates", default="8000,16000,22050,44100,48000")
    args = parser.parse_args()
    files = sorted(args.speech_dir.glob("*.wav"))
    if not files:
        print(f"no WAV files in {args.speech_dir}")
        return 1
    config = ProsodyConfig()
    print(f"one core: OMP/OPENBLAS/MKL threads = {os.environ['OMP_NUM_THREADS']}; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (other processes share the machine)")
    total_audio = total_ours = total_ours_best = total_ours_cpu = total_praat = total_praat_cpu = 0.0
    for path in files:
        x, fs = sf.read(path, dtype="float64")
        duration = x.size / fs
        ours_med, ours_best, ours_cpu = timed(lambda x=x, fs=fs: analyze(x, fs, config), args.repeats)
        praat_med, _, praat_cpu = timed(lambda x=x, fs=fs: praat_tracks(x, fs, config), max(5, args.repeats // 3))
        total_audio += duration
        total_ours += ours_med
        total_ours_best += ours_best
        total_ours_cpu += ours_cpu
        total_praat += praat_med
        total_praat_cpu += praat_cpu
        print(f"{path.name}: {duration:.2f} s audio; analyze wall median {ours_med * 1e3:.2f} ms "
              f"({duration / ours_med:.0f}x real time, best {duration / ours_best:.0f}x, "
              f"CPU {duration / ours_cpu:.0f}x); "
              f"parselmouth pitch+intensity {praat_med * 1e3:.2f} ms ({duration / praat_med:.0f}x)")
    print(f"OFFLINE all files: {total_audio / total_ours:.0f}x real time (wall, median runs; best runs "
          f"{total_audio / total_ours_best:.0f}x; CPU time {total_audio / total_ours_cpu:.0f}x; floor >= 500x)")
    print(f"PRAAT (parselmouth To Pitch (ac) + To Intensity, same settings): {total_audio / total_praat:.0f}x wall, "
          f"{total_audio / total_praat_cpu:.0f}x CPU; time ratio ours / Praat: wall {total_ours / total_praat:.2f}, "
          f"CPU {total_ours_cpu / total_praat_cpu:.2f}")

    rates = [int(r) for r in args.rates.split(",")]
    ratio_by_rate: dict[int, list[tuple[float, float]]] = {r: [] for r in rates}
    for path in files:
        x, fs = sf.read(path, dtype="float64")
        for rate in rates:
            g = math.gcd(rate, fs)
            y = x if rate == fs else resample_poly(x, rate // g, fs // g)
            ours_cpu, praat_cpu = [], []
            analyze(y, rate, config)
            praat_tracks(y, rate, config)
            for _ in range(max(3, args.repeats // 5)):  # alternately, so both see the same machine load
                c0 = time.process_time()
                analyze(y, rate, config)
                c1 = time.process_time()
                praat_tracks(y, rate, config)
                c2 = time.process_time()
                ours_cpu.append(c1 - c0)
                praat_cpu.append(c2 - c1)
            ours, praat = float(np.median(ours_cpu)), float(np.median(praat_cpu))
            ratio_by_rate[rate].append((ours, praat))
            print(f"  {path.name} at {rate:5d} Hz: ours {ours * 1e3:7.2f} ms, Praat {praat * 1e3:7.2f} ms CPU, "
                  f"ours / Praat {ours / praat:.2f}")
    for rate, pairs in ratio_by_rate.items():
        ours_total, praat_total = sum(p[0] for p in pairs), sum(p[1] for p in pairs)
        print(f"RATE {rate:5d} Hz: ours / Praat CPU time {ours_total / praat_total:.2f} over {len(pairs)} files "
              f"(worst file {max(p[0] / p[1] for p in pairs):.2f}; goal <= 0.20)")

    latency: list[float] = []
    for hop_rate in (16000, 44100):
        wall: list[float] = []
        cpu: list[float] = []
        runs = max(1, args.repeats // 6)
        for _ in range(runs):
            for path in files:
                x, fs = sf.read(path, dtype="float64")
                g = math.gcd(hop_rate, fs)
                x = x if fs == hop_rate else resample_poly(x, hop_rate // g, fs // g)
                hop = round(config.time_step_s * hop_rate)
                stream = ProsodyStream(hop_rate, config)
                for i in range(0, x.size, hop):
                    chunk = x[i : i + hop]
                    c0 = time.thread_time()
                    t0 = time.perf_counter()
                    syllables, _ = stream.push(chunk)
                    wall.append(time.perf_counter() - t0)
                    cpu.append(time.thread_time() - c0)
                    if hop_rate == 16000:
                        latency += [s.decided_at_s - s.end_s for s in syllables]
                stream.finish()
        w = np.array(wall) * 1e3
        c = np.array(cpu) * 1e3
        print(f"ONLINE per 10 ms hop at {hop_rate} Hz ({w.size} pushes): wall p50 {np.percentile(w, 50):.3f} ms, "
              f"p99 {np.percentile(w, 99):.3f} ms, max {w.max():.3f} ms; thread CPU p50 {np.percentile(c, 50):.3f} ms, "
              f"p99 {np.percentile(c, 99):.3f} ms (floor p99 <= 0.3 ms)")
        if runs >= 3:  # the same pushes in every run: each one's median leaves out most of what the load added
            per_push = np.median(c.reshape(runs, -1), axis=0)
            print(f"  each push's median thread CPU over {runs} runs: p50 {np.percentile(per_push, 50):.3f} ms, "
                  f"p99 {np.percentile(per_push, 99):.3f} ms")
    lat = np.array(latency) * 1e3
    if lat.size:
        print(f"LATENCY syllable end boundary -> emitted (audio time, {lat.size} syllables): median "
              f"{np.median(lat):.0f} ms, p95 {np.percentile(lat, 95):.0f} ms, max {lat.max():.0f} ms "
              f"(per-frame output waits for the pitch path, at most "
              f"{ProsodyStream(16000, config).latency_s * 1e3:.0f} ms; syllables do not: "
              "bench/bench_prosody_latency.py)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
