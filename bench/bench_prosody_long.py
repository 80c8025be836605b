"""Long recordings: `prosody-extract` on a 1 min and a 1 h file, wall/CPU time and peak memory of each;
and its start-up: CPU time of `prosody-extract` on the shortest real file (issue 12 floor: < 0.3 s).

Usage:  python bench/bench_prosody_long.py [--speech-dir DIR] [--rates 16000,44100] [--stereo-at 44100]
                                            [--hours 1.0] [--online] [--keep DIR] [--startup-runs 7]
                                            [--startup-only]

The files are real speech (every WAV in --speech-dir, resampled to the rate, with 0.3 s pauses between
them) repeated to length, written block by block (16-bit PCM; stereo at the --stereo-at rate: the left
channel as is, the right 6 dB lower).  Each run is a fresh `python -m prosody_audio.cli FILE -o out.csv`
process; its peak memory is the child's maximum resident set size (getrusage).  Printed per rate:
wall and CPU time of both files, the ratio 1 h / 1 min (linear = 60; floor <= 65) and the peak memory of
the 1 h run (floor <= 300 MB); the syllable count per minute of audio of both runs (the same speech
repeated: equal rates mean nothing was lost on the long file).  Start-up: --startup-runs fresh processes of
the installed `prosody-extract` console script (as a user runs it; `python -m prosody_audio.cli` if it is
not on PATH), median and least CPU time (user + system) of the child, alternately with the environment of
scripts/env.sh (which exports the ROS wheels' LD_LIBRARY_PATH and bootstrap guard) and without the guard (the
wheels' ros_wheels_bootstrapper.pth then re-executes the interpreter at start, as in a shell that has only
activated the venv), and `python -c 'import numpy, soundfile'` as a yardstick.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

DEFAULT_SPEECH = Path(__file__).resolve().parents[2] / "shared" / "data" / "speech"


def speech_loop(speech_dir: Path, rate: int) -> np.ndarray:
    """All speech files at `rate`, each followed by 0.3 s of silence, as one signal."""
    parts = []
    for path in sorted(speech_dir.glob("*.wav")):
        x, fs = sf.read(path, dtype="float64", always_2d=True)
        x = x.mean(axis=1)
        g = math.gcd(rate, fs)
        parts += [resample_poly(x, rate // g, fs // g) if fs != rate else x, np.zeros(round(0.3 * rate))]
    if not parts:
        sys.exit(f"no WAV files in {speech_dir}")
    return np.concatenate(parts)


def write_long(path: Path, loop: np.ndarray, rate: int, seconds: float, stereo: bool) -> None:
    total = round(seconds * rate)
    with sf.SoundFile(path, "w", samplerate=rate, channels=2 if stereo else 1, subtype="PCM_16") as out:
        written = 0
        while written < total:
            block = loop[: total - written]
            out.write(np.stack([block, 0.5 * block], axis=1) if stereo else block)
            written += block.size


def run_cli(path: Path, out_dir: Path, online: bool, command: list[str] | None = None,
            env: dict[str, str] | None = None) -> tuple[float, float, float, int]:
    """(wall s, CPU s, peak RSS MB, syllables) of one prosody-extract process (its own rusage, os.wait4)."""
    out = out_dir / (path.stem + ".csv")
    log = out_dir / "stderr.txt"
    with log.open("w") as err:
        start = time.perf_counter()
        process = subprocess.Popen([*(command or [sys.executable, "-m", "prosody_audio.cli"]), str(path), "-o",
                                    str(out), *(["--online"] if online else [])],
                                   stdout=subprocess.DEVNULL, stderr=err, env=env)
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode:
        sys.exit(f"prosody-extract failed on {path}: {log.read_text()}")
    rows = max(0, len(out.read_text().splitlines()) - 1)
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, rows  # ru_maxrss: kB on Linux


def startup(speech_dir: Path, out_dir: Path, runs: int) -> None:
    """CPU time of whole prosody-extract runs on the shortest real file: imports, analysis, output."""
    files = sorted(speech_dir.glob("*.wav"), key=lambda p: sf.info(str(p)).duration)
    if not files or runs <= 0:
        return
    script = shutil.which("prosody-extract")
    command = [script] if script else [sys.executable, "-m", "prosody_audio.cli"]
    # this process was started through the bootstrapper (or from scripts/env.sh): the guard is set either way
    reexec = {k: v for k, v in os.environ.items() if k != BOOTSTRAP_GUARD}
    cpu, cpu_reexec, baseline = [], [], []
    for _ in range(runs):  # alternately, so that the load weighs on all three alike
        cpu.append(run_cli(files[0], out_dir, False, command)[1])
        cpu_reexec.append(run_cli(files[0], out_dir, False, command, reexec)[1])
        baseline.append(_process_cpu([sys.executable, "-c", "import numpy, soundfile"]))
    print(f"START-UP {' '.join(Path(c).name for c in command)} on {files[0].name} "
          f"({sf.info(str(files[0])).duration:.2f} s of audio), {runs} fresh processes: CPU median "
          f"{np.median(cpu):.3f} s, least {min(cpu):.3f} s (floor < 0.3 s); with the bootstrapper's re-exec "
          f"(guard unset): median {np.median(cpu_reexec):.3f} s, least {min(cpu_reexec):.3f} s; "
          f"`python -c 'import numpy, soundfile'` alone: median {np.median(baseline):.3f} s, least "
          f"{min(baseline):.3f} s; load average {os.getloadavg()[0]:.2f}")


BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"  # set by ros_wheels_bootstrapper after its re-exec


def _process_cpu(command: list[str]) -> float:
    """CPU time (user + system) of one process running `command` to its end."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    _, _, usage = os.wait4(process.pid, 0)
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speech-dir", type=Path, default=DEFAULT_SPEECH)
    parser.add_argument("--rates", default="16000,44100")
    parser.add_argument("--stereo-at", type=int, default=44100, help="rate whose files are stereo (0: none)")
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--online", action="store_true", help="prosody-extract --online (the streaming path)")
    parser.add_argument("--keep", type=Path, help="write the files here instead of a temporary directory")
    parser.add_argument("--startup-runs", type=int, default=7, help="prosody-extract start-up runs (0: none)")
    parser.add_argument("--startup-only", action="store_true", help="only the start-up measurement")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; "
          f"{'online' if args.online else 'offline'} analysis")
    with tempfile.TemporaryDirectory() as tmp_name:
        work = args.keep or Path(tmp_name)
        work.mkdir(parents=True, exist_ok=True)
        startup(args.speech_dir, work, args.startup_runs)
        for rate in [] if args.startup_only else [int(r) for r in args.rates.split(",")]:
            stereo = rate == args.stereo_at
            loop = speech_loop(args.speech_dir, rate)
            results = {}
            for label, seconds in (("long", 3600.0 * args.hours), ("1 min", 60.0)):
                path = work / f"speech_{rate}_{'stereo' if stereo else 'mono'}_{round(seconds)}s.wav"
                write_long(path, loop, rate, seconds, stereo)
                results[label] = (seconds, *run_cli(path, work, args.online))
                path.unlink()
            (s_long, w_long, c_long, m_long, n_long), (s_min, w_min, c_min, m_min, n_min) = (
                results["long"], results["1 min"])
            print(f"{rate} Hz {'stereo' if stereo else 'mono'}: {s_long / 60:.0f} min file: wall {w_long:.1f} s, "
                  f"CPU {c_long:.1f} s, peak memory {m_long:.0f} MB (floor <= 300), "
                  f"{60 * n_long / s_long:.1f} syllables/min | 1 min file: wall {w_min:.2f} s, CPU {c_min:.2f} s, "
                  f"{60 * n_min / s_min:.1f} syllables/min | long / 1 min: wall {w_long / w_min:.1f}x, "
                  f"CPU {c_long / c_min:.1f}x, peak memory {m_long:.0f} / {m_min:.0f} MB, "
                  f"for {s_long / s_min:.0f}x the audio (floor <= 65x per hour)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
