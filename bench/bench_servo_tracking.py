"""Executed vs commanded acceleration of the simulated servos, on the planner's own stream, without ROS.

    source scripts/env.sh && python bench/bench_servo_tracking.py [--seconds 30] [--acceleration-scale 1.0]

The planner (default library, character joint map) streams against horizons drawn from the library's own
parameter quantiles (a new one every 1/3 s, seeded); every chunk goes to a :class:`gesture_sim.Simulation`
at its own start time, so the setpoint is exactly the planned points (the simulator's limits stage never
acts). Printed: the largest |acceleration| / URDF limit of the setpoint and of the executed joints (second
differences at the 10 ms control period), the joint, the count of executed samples over 1.5x, and the
largest |velocity| / limit. With ``--acceleration-scale 1.0`` the planner uses the full limits, so the
executed figure is the servo's overshoot over a setpoint at the limit.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from gesture_sim.follower import TrajectoryCommand
from gesture_sim.simulation import Simulation
from motion_planner.default_library import load_default_library
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.trajectory_stream import SafeStream

DT = 0.01


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--acceleration-scale", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    library, joint_map = load_default_library(), load_joint_map("character")
    limits = joint_map.limits
    config = PlannerConfig(point_period=DT, acceleration_scale=args.acceleration_scale)
    safe = SafeStream(lambda t, q: AnimationStream(library, joint_map, limits, config, t, q), limits, DT, 11, 0.0,
                      joint_map.rest_pose)
    sim = Simulation()
    names = list(joint_map.joint_names)
    order = [list(sim.joint_names).index(n) for n in names]
    rng = np.random.default_rng(args.seed)
    executed, setpoints = [], []
    for k in range(round(args.seconds / DT)):
        now = k * DT
        if k % 33 == 0:
            means = np.quantile(library.parameters, rng.uniform(0.3, 0.95), axis=0)[None, :].repeat(9, 0)
            safe.update_horizon(means, np.full_like(means, 0.1), now, 1 / 3)
        chunk = safe.next_chunk(now)
        if chunk is not None:
            sim.submit(TrajectoryCommand(names, list(chunk.times - chunk.times[0]), chunk.positions.tolist(),
                                         chunk.velocities.tolist(), start_time=float(chunk.times[0])))
        sim.step_control()
        safe.prepare(now)
        executed.append(sim.joint_state()[0][order])
        setpoints.append(sim.humanoid.commanded_positions()[order])
    for label, q in (("setpoint", np.array(setpoints)), ("executed", np.array(executed))):
        velocity = np.diff(q, axis=0) / DT
        ratio = np.abs(np.diff(velocity, axis=0) / DT) / limits.acceleration
        joint = int(np.argmax(ratio.max(axis=0)))
        print(f"{label}: max a/limit {ratio.max():.2f} ({names[joint]}), samples over 1.5x {(ratio > 1.5).sum()}, "
              f"max v/limit {(np.abs(velocity) / limits.velocity).max():.2f}")
    print(f"simulator limits stage acted in {sim.limited_steps} of {len(executed)} control periods")
    return 0


if __name__ == "__main__":
    sys.exit(main())
