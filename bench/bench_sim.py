"""Benchmark of the character simulation (issue 2): speed, render time and servo tracking.

Prints, in one run:
1. headless real-time factor of the ROS-free servo loop (100 Hz control, 500 Hz physics) while the
   servos track a trajectory, and of the ``simulator_node`` process with ``headless_fast`` (DDS,
   /clock and /joint_states publishing included);
2. milliseconds per 320x240 offscreen frame (EGL, no shadows or reflections);
3. tracking RMS error of a 1 Hz, 0.5 rad sine on a shoulder and an elbow.
Floors: >= 10x real time headless; RMS error < 0.05 rad.

Run: source scripts/env.sh && python bench/bench_sim.py
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from gesture_sim.follower import TrajectoryCommand
from gesture_sim.renderer import Renderer
from gesture_sim.simulation import Simulation

JOINTS = ["left_shoulder_z", "left_elbow"]
CENTRE = np.array([-0.3, 1.0])  # rad, inside both joints' limits with the 0.5 rad swing
AMPLITUDE, FREQUENCY_HZ = 0.5, 1.0
LEAD_IN_S, SETTLE_S, DURATION_S = 1.0, 1.0, 20.0


def sine_trajectory(duration_s: float) -> TrajectoryCommand:
    t = np.arange(0.0, duration_s + 1e-9, 0.01)
    omega = 2 * math.pi * FREQUENCY_HZ
    positions = CENTRE + AMPLITUDE * np.sin(omega * t)[:, None]
    velocities = AMPLITUDE * omega * np.cos(omega * t)[:, None] * np.ones(len(JOINTS))
    # the first point comes LEAD_IN_S after now: the follower ramps there from the rest pose
    return TrajectoryCommand(JOINTS, (t + LEAD_IN_S).tolist(), positions.tolist(), velocities.tolist())


def bench_tracking() -> tuple[float, np.ndarray, np.ndarray]:
    """(real-time factor, RMS error per joint, max error per joint) of the ROS-free servo loop."""
    sim = Simulation(control_rate_hz=100.0)
    sim.submit(sine_trajectory(DURATION_S))
    index = sim.limits.indices(JOINTS)
    errors = []
    wall_start = time.perf_counter()
    while sim.time < LEAD_IN_S + DURATION_S - 1e-9:
        sim.step_control()
        t = sim.time - LEAD_IN_S
        if t >= SETTLE_S:
            commanded = CENTRE + AMPLITUDE * np.sin(2 * math.pi * FREQUENCY_HZ * t)
            errors.append(sim.humanoid.positions()[index] - commanded)
    wall = time.perf_counter() - wall_start
    error = np.array(errors)
    return sim.time / wall, np.sqrt(np.mean(error**2, axis=0)), np.abs(error).max(axis=0)


def bench_render(n_frames: int = 200) -> float:
    """Mean milliseconds per 320x240 frame while the character moves."""
    sim = Simulation()
    sim.submit(sine_trajectory(5.0))
    with Renderer(sim.humanoid.model, 320, 240) as renderer:
        renderer.render(sim.humanoid.data)  # first frame uploads textures
        total = 0.0
        for _ in range(n_frames):
            sim.step_control()
            start = time.perf_counter()
            renderer.render(sim.humanoid.data)
            total += time.perf_counter() - start
    return 1000.0 * total / n_frames


def bench_node(duration_s: float = 30.0) -> str:
    """Real-time factor the simulator_node process reports with headless_fast (no video)."""
    command = [sys.executable, "-m", "gesture_sim.simulator_node", "--ros-args",
               "-p", "headless_fast:=true", "-p", f"duration_s:={duration_s}"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    match = re.search(r"after ([\d.]+) s wall \(([\d.]+)x real time\)", result.stdout + result.stderr)
    if result.returncode != 0 or match is None:
        return f"failed (exit {result.returncode}): {(result.stdout + result.stderr).strip()[-300:]}"
    return f"{float(match.group(2)):.1f}x ({duration_s:g} s sim in {float(match.group(1)):.2f} s wall)"


def main() -> None:
    rtf, rms, worst = bench_tracking()
    print(f"headless servo loop (ROS-free, 100 Hz control, 2 ms physics): {rtf:.1f}x real time")
    print(f"headless simulator_node process (headless_fast, /clock + /joint_states at 100 Hz): {bench_node()}")
    print(f"render 320x240 (EGL, no shadows/reflections): {bench_render():.2f} ms per frame")
    for name, r, w in zip(JOINTS, rms, worst, strict=True):
        print(f"tracking 1 Hz 0.5 rad sine, {name}: RMS {r:.4f} rad, max {w:.4f} rad "
              f"(over {DURATION_S - SETTLE_S:g} s after {SETTLE_S:g} s on the sine)")
    floors_met = rtf >= 10.0 and bool(np.all(rms < 0.05))
    print(f"floors (>= 10x real time, RMS < 0.05 rad): {'met' if floors_met else 'NOT met'}")


if __name__ == "__main__":
    main()
