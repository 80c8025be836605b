"""Stop the ``bag_recorder`` process many times with SIGINT/SIGTERM at random moments; count clean stops.

Each trial starts the recorder (``recorder_node.main()`` in its own process group, with ``faulthandler``
on SIGUSR1 in its processes so a hung one shows its threads' stacks), sends SIGINT or SIGTERM after a
random delay (0..``--max-delay`` seconds from the start: during imports and ``rclpy.init``, discovery, or
recording) and waits up to ``--timeout`` s. A process still alive then gets SIGUSR1 (stack dump into its
log) and SIGKILL.

Scenarios (``--scenario``, several allowed, trials cycle through them):

- ``idle``: no traffic on the recorded topics;
- ``traffic``: ~1 kHz of 160-byte strings on /bench/fast (this process publishes);
- ``churn``: traffic plus a new topic /bench/new_<k> every 0.2 s (publishers created and destroyed),
  so the recorder's graph discovery keeps subscribing;
- ``blocked``: traffic, and the recorder's discovery callback blocks in ``time.sleep(60)`` once 200
  messages are recorded (a callback stuck when the signal comes);
- ``blocked_gil``: like ``blocked`` but the callback spins in Python (holds the GIL in bytecode);
- ``blocked_c``: like ``blocked`` but the callback is stuck in a C call that keeps the GIL (libc
  ``sleep`` through ``ctypes.PyDLL``), as rclpy's graph queries and entity creation keep it (only its
  wait set and clock waits release it).

Outcome per trial: exit code, seconds from the signal to the exit, and the bag: ``complete`` (rosbags
opens it and the MCAP has its summary), ``none`` (the signal came before the bag was opened) or
``damaged``. A trial is *clean* if it exits by itself within the timeout and leaves no damaged bag.
The signal goes to the started process only (as ``ros2 launch`` and the tests send it); processes left
in its group afterwards (a ROS process that outlived it) are killed and noted.

Run: ``python bench/bench_recorder_stop.py --trials 60 --log-dir output/recorder_stop``
(per-trial logs of stopped-late or failed trials are kept there).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

# the recorder's own main(), with a SIGUSR1 stack dump and, for the blocked scenarios, a stuck discovery
# callback (mode from BENCH_STUCK_MODE); the patch goes into the recorder's ROS process too when it has one
PATCH = """
import faulthandler, os, signal, sys, time
faulthandler.register(signal.SIGUSR1, all_threads=True)
from gesture_bag import recorder_node
mode = os.environ.get("BENCH_STUCK_MODE", "none")
if mode != "none":
    original = recorder_node.BagRecorder.discover
    def stuck_discover(self):
        if self._recorded and self._count >= 200:
            print("discovery blocked", flush=True)
            if mode == "sleep":
                time.sleep(60)
            elif mode == "c_call":
                import ctypes
                ctypes.PyDLL(None).sleep(60)  # a C call that keeps the GIL (as rclpy's graph and create calls do)
            else:
                end = time.monotonic() + 60
                while time.monotonic() < end:
                    pass
        original(self)
    original_record = recorder_node.BagRecorder.record
    def counting_record(self, *args):
        self._count = getattr(self, "_count", 0) + 1
        original_record(self, *args)
    recorder_node.BagRecorder._count = 0
    recorder_node.BagRecorder.record = counting_record
    recorder_node.BagRecorder.discover = stuck_discover
"""
RECORDER = PATCH + f"""
recorder_node.ROS_PROCESS = ["-c", {PATCH + "sys.exit(recorder_node.main())"!r}]
sys.exit(recorder_node.main())
"""

SCENARIOS = ("idle", "traffic", "churn", "blocked", "blocked_gil", "blocked_c")


@dataclass
class Trial:
    index: int
    scenario: str
    signal: str
    delay_s: float
    exit_code: int | None  # None: did not exit by itself (killed)
    exit_s: float | None
    bag: str  # complete | none | damaged
    messages: int
    note: str


class Traffic(Node):
    """Publishes /bench/fast at about 1 kHz; with ``churn`` a new topic every 0.2 s."""

    def __init__(self) -> None:
        super().__init__("recorder_stop_bench")
        self.fast = self.create_publisher(String, "/bench/fast", 100)
        self.churn = False
        self.publishing = False
        self._new: list[object] = []
        self._count = 0
        self._topic_index = 0
        self.create_timer(0.001, self._publish)
        self.create_timer(0.2, self._new_topic)

    def _publish(self) -> None:
        if self.publishing:
            self.fast.publish(String(data=f"message {self._count:06d} " + "x" * 150))
            self._count += 1

    def _new_topic(self) -> None:
        if not self.churn:
            while self._new:
                self.destroy_publisher(self._new.pop())  # type: ignore[arg-type]
            return
        self._topic_index += 1
        publisher = self.create_publisher(String, f"/bench/new_{self._topic_index}", 10)
        publisher.publish(String(data="hello"))
        self._new.append(publisher)
        if len(self._new) > 5:
            self.destroy_publisher(self._new.pop(0))  # type: ignore[arg-type]


def check_bag(bag: Path) -> tuple[str, int, str]:
    """(complete | none | damaged, message count, note) for the recorder's output directory."""
    from mcap.reader import make_reader

    from gesture_bag.bag_io import BagError, BagReader

    if not bag.exists():
        return "none", 0, ""
    files = sorted(bag.glob("*.mcap"))
    if not files:
        return "damaged", 0, f"no .mcap in {bag}: {[p.name for p in bag.iterdir()]}"
    try:
        with files[0].open("rb") as file:
            summary = make_reader(file).get_summary()
        if summary is None:
            return "damaged", 0, "MCAP has no summary"
        with BagReader(bag) as reader:
            count = sum(1 for _ in reader.messages())
    except (BagError, Exception) as error:  # any failure to read is a damaged bag
        return "damaged", 0, f"{type(error).__name__}: {error}"
    return "complete", count, ""


def run_trial(index: int, scenario: str, signum: int, delay_s: float, timeout_s: float, workdir: Path,
              log_dir: Path, traffic: Traffic) -> Trial:
    bag = workdir / f"bag_{index:03d}"
    mode = {"blocked": "sleep", "blocked_gil": "spin", "blocked_c": "c_call"}.get(scenario, "none")
    traffic.publishing = scenario != "idle"
    traffic.churn = scenario == "churn"
    topics = "['/bench/fast']"
    arguments = [sys.executable, "-c", RECORDER, "--ros-args", "-p", f"output:={bag}",
                 "-p", "pipeline_topics:=false", "-p", f"topics:={topics}", "-p", "discovery_period_s:=0.1"]
    if scenario == "churn":
        arguments += ["-p", "all_topics:=true"]
    output: list[str] = []
    process = subprocess.Popen(arguments, env=dict(os.environ, BENCH_STUCK_MODE=mode), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    reader = threading.Thread(target=lambda: output.extend(process.stdout or []), daemon=True)  # never a full pipe
    reader.start()
    if mode != "none":  # the signal comes while the callback is stuck
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not any("discovery blocked" in line for line in output):
            time.sleep(0.02)
    time.sleep(delay_s)
    sent = time.monotonic()
    if process.poll() is None:
        process.send_signal(signum)
    exit_code: int | None
    try:
        exit_code = process.wait(timeout=timeout_s)
        exit_s: float | None = time.monotonic() - sent
    except subprocess.TimeoutExpired:
        exit_code, exit_s = None, None
        os.killpg(process.pid, signal.SIGUSR1)  # faulthandler: every thread's stack into the log
        time.sleep(2.0)
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    reader.join(5.0)
    try:
        os.killpg(process.pid, signal.SIGKILL)  # a ROS process left behind would disturb the next trials
        leftover = True
    except ProcessLookupError:
        leftover = False
    state, count, note = check_bag(bag)
    if leftover:
        note = (note + "; " if note else "") + "processes left in its group (killed)"
    trial = Trial(index, scenario, signal.Signals(signum).name, round(delay_s, 3), exit_code,
                  None if exit_s is None else round(exit_s, 3), state, count, note)
    if exit_code not in (0, None) or exit_code is None or state == "damaged":
        log_dir.mkdir(parents=True, exist_ok=True)
        (log_dir / f"trial_{index:03d}_{scenario}.log").write_text(json.dumps(asdict(trial)) + "\n" + "".join(output))
    return trial


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--scenario", action="append", choices=SCENARIOS,
                        help="scenarios to cycle through (default: idle, traffic, churn)")
    parser.add_argument("--max-delay", type=float, default=3.0, help="signal at uniform 0..this s after the start")
    parser.add_argument("--timeout", type=float, default=20.0, help="s after the signal before the process is killed")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--log-dir", type=Path, default=Path("output/recorder_stop"))
    parser.add_argument("--json", type=Path, help="write every trial as JSON lines here")
    args = parser.parse_args()
    scenarios = args.scenario or ["idle", "traffic", "churn"]
    rng = random.Random(args.seed)
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init()
    traffic = Traffic()
    executor = SingleThreadedExecutor()
    executor.add_node(traffic)
    def spin() -> None:
        try:
            executor.spin()
        except ExternalShutdownException:
            pass

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    trials: list[Trial] = []
    with tempfile.TemporaryDirectory(prefix="recorder_stop_") as tmp:
        for index in range(args.trials):
            scenario = scenarios[index % len(scenarios)]
            signum = rng.choice([signal.SIGINT, signal.SIGTERM])
            delay_s = rng.uniform(0.0, args.max_delay)
            trial = run_trial(index, scenario, signum, delay_s, args.timeout, Path(tmp), args.log_dir, traffic)
            trials.append(trial)
            print(json.dumps(asdict(trial)), flush=True)
    traffic.publishing = traffic.churn = False
    rclpy.try_shutdown()  # ends the spin
    spinner.join(5.0)
    executor.shutdown(timeout_sec=1.0)
    traffic.destroy_node()
    if args.json:
        args.json.write_text("".join(json.dumps(asdict(t)) + "\n" for t in trials))
    print_summary(trials)
    return 0


def print_summary(trials: list[Trial]) -> None:
    print(f"\n{len(trials)} trials")
    for scenario in sorted({t.scenario for t in trials}):
        group = [t for t in trials if t.scenario == scenario]
        hung = [t for t in group if t.exit_code is None]
        exits = sorted(t.exit_s for t in group if t.exit_s is not None)
        codes: dict[str, int] = {}
        for t in group:
            codes[str(t.exit_code)] = codes.get(str(t.exit_code), 0) + 1
        bags: dict[str, int] = {}
        for t in group:
            bags[t.bag] = bags.get(t.bag, 0) + 1
        clean = sum(1 for t in group if t.exit_code is not None and t.bag != "damaged")
        worst = f"{exits[-1]:.2f}" if exits else "-"
        median = f"{exits[len(exits) // 2]:.2f}" if exits else "-"
        print(f"  {scenario:12s} {len(group):3d} trials: clean {clean}, hung {len(hung)}, exit codes {codes}, "
              f"bags {bags}, exit s median {median} max {worst}")


if __name__ == "__main__":
    sys.exit(main())
