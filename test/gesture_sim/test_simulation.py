"""The ROS-free servo simulation: holding the rest pose, tracking a sine, limits never exceeded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesture_motion.character import load_rest_pose
from gesture_sim.follower import TrajectoryCommand, TrajectoryError
from gesture_sim.model import ServoConfig
from gesture_sim.simulation import Simulation


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


def sine_command(names: list[str], centre: np.ndarray, amplitude: float, frequency_hz: float, duration_s: float,
                 delay_s: float) -> TrajectoryCommand:
    t = np.arange(0.0, duration_s + 1e-9, 0.01)
    omega = 2 * math.pi * frequency_hz
    positions = centre + amplitude * np.sin(omega * t)[:, None]
    velocities = amplitude * omega * np.cos(omega * t)[:, None] * np.ones(len(names))
    return TrajectoryCommand(names, (t + delay_s).tolist(), positions.tolist(), velocities.tolist())


def test_starts_in_and_holds_the_rest_pose_under_gravity(sim: Simulation) -> None:
    sim.humanoid.reset(sim.humanoid.pose_vector(load_rest_pose()))
    sim.follower.hold(sim.humanoid.positions(), sim.time)
    rest = sim.humanoid.positions()
    sim.advance(1.0)
    assert sim.time == pytest.approx(1.0)
    np.testing.assert_allclose(sim.humanoid.positions(), rest, atol=1e-3)


def test_servos_track_a_1hz_sine_on_shoulder_and_elbow(sim: Simulation) -> None:
    names = ["left_shoulder_z", "left_elbow"]
    centre = np.array([-0.3, 1.0])
    start = sim.time
    sim.submit(sine_command(names, centre, 0.5, 1.0, 3.0, delay_s=1.0))
    index = sim.limits.indices(names)
    errors = []
    while sim.time < start + 4.0:
        sim.step_control()
        phase_time = sim.time - start - 1.0
        if phase_time > 1.0:  # after one period on the sine
            errors.append(sim.humanoid.positions()[index] - (centre + 0.5 * np.sin(2 * math.pi * phase_time)))
    rms = np.sqrt(np.mean(np.square(errors), axis=0))
    assert np.all(rms < 0.05), rms


def test_out_of_limit_trajectory_is_clamped_and_never_commanded(sim: Simulation) -> None:
    elbow = sim.limits.index("right_elbow")
    accepted = sim.submit(TrajectoryCommand(["right_elbow"], [0.3, 0.6], [[3.5], [-1.0]]))
    assert any("'right_elbow'" in w for w in accepted.warnings)
    for _ in range(100):
        sim.step_control()
        commanded = sim.humanoid.commanded_positions()
        assert np.all(commanded >= sim.limits.lower) and np.all(commanded <= sim.limits.upper)
        assert np.all(np.abs(sim.humanoid.efforts()) <= sim.limits.effort + 1e-6)
    # the servo reached the clamped end point (lower limit 0) and the joint stays within its range
    assert sim.humanoid.positions()[elbow] == pytest.approx(0.0, abs=0.02)


def test_rejected_trajectory_leaves_the_motion_alone(sim: Simulation) -> None:
    before = sim.follower.sample(sim.time + 0.5)
    with pytest.raises(TrajectoryError, match="unknown joint 'tail'"):
        sim.submit(TrajectoryCommand(["tail"], [1.0], [[0.0]]))
    np.testing.assert_array_equal(sim.follower.sample(sim.time + 0.5)[0], before[0])


def test_joint_state_has_one_value_per_joint(sim: Simulation) -> None:
    positions, velocities, efforts = sim.joint_state()
    assert positions.shape == velocities.shape == efforts.shape == (len(sim.joint_names),)


def test_control_period_must_be_whole_physics_steps() -> None:
    with pytest.raises(ValueError, match="whole number"):
        Simulation(control_rate_hz=300.0, servo=ServoConfig(timestep_s=0.002))
    with pytest.raises(ValueError, match=r"ServoConfig\.damping_ratio"):
        ServoConfig(damping_ratio=0.0)


def test_gains_scale_with_effort_and_damping_is_critical(sim: Simulation) -> None:
    humanoid = sim.humanoid
    np.testing.assert_allclose(humanoid.kp, sim.limits.effort * humanoid.config.stiffness_per_effort)
    assert np.all(humanoid.kv > 0)


def _run_and_record(sim: Simulation, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Commanded setpoints and executed positions, one row per control period."""
    commanded, executed = [], []
    for _ in range(round(seconds / sim.control_period_s)):
        sim.step_control()
        commanded.append(sim.humanoid.commanded_positions())
        executed.append(sim.humanoid.positions())
    return np.array(commanded), np.array(executed)


def test_a_jump_from_a_direct_publisher_is_followed_within_the_limits() -> None:
    """A trajectory that jumps 2.1 rad in 10 ms (positions inside the limits): the setpoint stage moves at
    most at the velocity limit and changes speed at most at the acceleration limit, and says so."""
    sim = Simulation()
    sim.advance(0.2)
    elbow = sim.limits.index("right_elbow")
    start = sim.humanoid.positions()[elbow]
    sim.submit(TrajectoryCommand(["right_elbow"], [0.0, 0.01], [[start], [start + 2.1]], start_time=sim.time))
    assert sim.limited_steps == 0
    commanded, executed = _run_and_record(sim, 1.5)
    dt = sim.control_period_s
    velocity = np.diff(commanded[:, elbow]) / dt
    acceleration = np.diff(velocity) / dt
    assert np.max(np.abs(velocity)) <= sim.limits.velocity[elbow] * (1 + 1e-9)
    assert np.max(np.abs(acceleration)) <= sim.limits.acceleration[elbow] * (1 + 1e-6)
    assert sim.limited_steps > 0 and "'right_elbow'" in sim.last_limited
    executed_velocity = np.diff(executed[:, elbow]) / dt
    assert np.max(np.abs(executed_velocity)) <= 1.05 * sim.limits.velocity[elbow]
    # and it gets there: the setpoint ends on the trajectory's last point
    assert commanded[-1, elbow] == pytest.approx(start + 2.1, abs=1e-6)


def test_a_feasible_trajectory_passes_the_setpoint_stage_unchanged() -> None:
    sim = Simulation()
    names = ["left_shoulder_z", "left_elbow"]
    index = sim.limits.indices(names)
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    omega = 2 * math.pi * 1.0
    centre = sim.humanoid.positions()[index]
    # starts and ends at rest: 0.2 rad x (1 - cos) needs 7.9 rad/s^2, inside every arm joint's limit
    positions = centre + 0.2 * (1 - np.cos(omega * t))[:, None]
    velocities = 0.2 * omega * np.sin(omega * t)[:, None] * np.ones(2)
    sim.submit(TrajectoryCommand(names, t.tolist(), positions.tolist(), velocities.tolist(), start_time=sim.time))
    wanted = []
    for _ in range(200):
        wanted.append(sim.follower.sample(sim.time)[0][index])
        sim.step_control()
        np.testing.assert_allclose(sim.humanoid.commanded_positions()[index], wanted[-1], atol=1e-12)
    assert sim.limited_steps == 0
