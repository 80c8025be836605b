"""The character in MuJoCo: the URDF loaded into ``mujoco.MjSpec`` with a PD servo on every hinge.

Each hinge gets two actuators that together form a PD servo with velocity feed-forward,
``tau = kp (q_ref - q) + kv (qd_ref - qd)``: a position actuator (gain kp, control = reference
angle, ctrlrange = the joint's position limits) and a velocity actuator (gain kv, control =
reference velocity, ctrlrange = +-velocity limit). The joint's ``actuatorfrcrange`` (the URDF effort)
clamps their sum. Gravity is compensated through the actuators (``gravcomp`` with
``actuatorgravcomp``), so the compensation also counts against the effort limit, like the gravity
feed-forward of a real robot's joint controller.

Gains: ``kp = effort * stiffness_per_effort`` (full effort at 1/stiffness_per_effort rad of error)
and ``kv = 2 * damping_ratio * sqrt(kp * I)``, with I the joint-space inertia at the rest pose plus
armature. The integrator is ``implicitfast`` (stiff servos blow up with Euler); the armature keeps
hinges whose subtree inertia is tiny (the wrists) stable at the 2 ms time step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from gesture_motion.joint_limits import JointLimits, load_joint_limits


@dataclass(frozen=True)
class ServoConfig:
    """Physics and servo settings (SI units)."""

    timestep_s: float = 0.002
    stiffness_per_effort: float = 10.0  # kp / effort, 1/rad
    damping_ratio: float = 1.0
    armature: float = 0.01  # kg m^2 added to every hinge
    gravity_compensation: bool = True
    self_collision: bool = False  # gesture playback: the planner keeps limbs apart, contacts only add noise

    def __post_init__(self) -> None:
        for name in ("timestep_s", "stiffness_per_effort", "damping_ratio"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ServoConfig.{name} must be positive, got {getattr(self, name)}")
        if self.armature < 0:
            raise ValueError(f"ServoConfig.armature must be >= 0, got {self.armature}")


def _add_scenery(spec: mujoco.MjSpec) -> None:
    """Floor, lights and sky for rendering; visual only (no contacts)."""
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.quality.shadowsize = 0
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.78, 0.85, 0.92], rgb2=[0.35, 0.42, 0.52], width=256, height=256,
    )
    spec.add_texture(
        name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.62, 0.60, 0.56], rgb2=[0.52, 0.50, 0.47], width=256, height=256,
    )
    floor_material = spec.add_material(name="floor", texrepeat=[6, 6], reflectance=0.0)
    floor_material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05], material="floor",
        contype=0, conaffinity=0, group=2,
    )
    spec.worldbody.add_light(name="key", pos=[2.0, -1.5, 3.0], dir=[-0.55, 0.4, -0.75], diffuse=[0.6, 0.6, 0.6],
        specular=[0.15, 0.15, 0.15],
    )


def build_spec(urdf_path: str | Path, limits: JointLimits, config: ServoConfig) -> mujoco.MjSpec:
    """The URDF as an MjSpec with scenery and two servo actuators per limited hinge (gains set later)."""
    spec = mujoco.MjSpec.from_file(str(urdf_path))
    spec.option.timestep = config.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if not config.self_collision:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    _add_scenery(spec)
    if config.gravity_compensation:
        for body in spec.bodies:
            body.gravcomp = 1.0
    for name in limits.names:
        joint = spec.joint(name)
        if joint is None:
            raise ValueError(f"{urdf_path}: joint {name!r} from the limits is not in the model")
        joint.armature = config.armature
        joint.actgravcomp = config.gravity_compensation
        j = limits.index(name)
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [-limits.effort[j], limits.effort[j]]
        position = spec.add_actuator(name=f"{name}_position", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        position.set_to_position(kp=1.0, kv=0.0)
        position.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        position.ctrlrange = [limits.lower[j], limits.upper[j]]
        velocity = spec.add_actuator(name=f"{name}_velocity", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        velocity.set_to_velocity(kv=1.0)
        velocity.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        velocity.ctrlrange = [-limits.velocity[j], limits.velocity[j]]
    return spec


def _set_gain(model: mujoco.MjModel, actuator: int, kind: str, gain: float) -> None:
    # position: force = kp*ctrl - kp*q ; velocity: force = kv*ctrl - kv*qd
    model.actuator_gainprm[actuator, 0] = gain
    model.actuator_biasprm[actuator, 1 if kind == "position" else 2] = -gain


class HumanoidModel:
    """Compiled MuJoCo model and data of the character, with lookup by joint name.

    Joint vectors (positions, velocities, efforts, commands) are ordered like ``limits.names``.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        limits: JointLimits | None = None,
        config: ServoConfig | None = None,
        initial_pose: Mapping[str, float] | None = None,
    ) -> None:
        self.urdf_path = Path(urdf_path)
        self.limits = limits if limits is not None else load_joint_limits(self.urdf_path)
        self.config = config if config is not None else ServoConfig()
        self.spec = build_spec(self.urdf_path, self.limits, self.config)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        obj = mujoco.mjtObj
        ids = [mujoco.mj_name2id(self.model, obj.mjOBJ_JOINT, n) for n in self.limits.names]
        self.qpos_address = np.array([self.model.jnt_qposadr[i] for i in ids], dtype=int)
        self.dof_address = np.array([self.model.jnt_dofadr[i] for i in ids], dtype=int)
        self.position_actuator = np.array(
            [mujoco.mj_name2id(self.model, obj.mjOBJ_ACTUATOR, f"{n}_position") for n in self.limits.names]
        )
        self.velocity_actuator = np.array(
            [mujoco.mj_name2id(self.model, obj.mjOBJ_ACTUATOR, f"{n}_velocity") for n in self.limits.names]
        )
        start = self.pose_vector(initial_pose or {})
        self.reset(start)
        self.kp, self.kv = self._tune_gains()
        self.reset(start)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.limits.names

    @property
    def time(self) -> float:
        return float(self.data.time)

    def pose_vector(self, pose: Mapping[str, float]) -> np.ndarray:
        """A full joint vector from ``{joint: angle}`` (missing joints 0, clamped into the limits)."""
        vector = np.zeros(len(self.limits))
        for name, value in pose.items():
            vector[self.limits.index(name)] = value
        return self.limits.clip_positions(vector)

    def reset(self, positions: np.ndarray | None = None) -> None:
        """Time 0, zero velocity, servos holding ``positions`` (default: current pose)."""
        hold = self.positions() if positions is None else np.asarray(positions, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_address] = hold
        self.command(hold, np.zeros_like(hold))
        mujoco.mj_forward(self.model, self.data)

    def set_pose(self, positions: np.ndarray) -> None:
        """Place the joints at ``positions`` (clamped into the limits) by kinematics alone, no physics step:
        for drawing a pose (the servos and the time are left as they are)."""
        self.data.qpos[self.qpos_address] = self.limits.clip_positions(np.asarray(positions, dtype=float))
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def _tune_gains(self) -> tuple[np.ndarray, np.ndarray]:
        mass_matrix = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, mass_matrix)
        inertia = mass_matrix[self.dof_address, self.dof_address]  # includes armature
        kp = self.limits.effort * self.config.stiffness_per_effort
        kv = 2.0 * self.config.damping_ratio * np.sqrt(kp * inertia)
        for j in range(len(self.limits)):
            _set_gain(self.model, int(self.position_actuator[j]), "position", float(kp[j]))
            _set_gain(self.model, int(self.velocity_actuator[j]), "velocity", float(kv[j]))
        return kp, kv

    def command(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Servo references, clamped into the position and velocity limits (never commanded outside)."""
        self.data.ctrl[self.position_actuator] = self.limits.clip_positions(np.asarray(positions, dtype=float))
        self.data.ctrl[self.velocity_actuator] = self.limits.clip_velocities(np.asarray(velocities, dtype=float))

    def step_interpolated(self, start: np.ndarray, end: np.ndarray, velocities: np.ndarray, n_steps: int,
                          accelerations: np.ndarray | None = None,
                          start_velocities: np.ndarray | None = None) -> None:
        """``n_steps`` physics steps with the position reference moving linearly from ``start`` to ``end``
        (first-order hold; it reaches ``end`` on the last step) and the velocity reference moving linearly
        from ``start_velocities`` (default: ``velocities`` at once) to ``velocities``. Both are clamped into
        the limits. ``accelerations`` (rad/s^2, the setpoint's) add the inertia feed-forward ``M(q) a`` as
        joint torques, as a servo drive's torque feed-forward does: without it the coupled joints of a chain
        push each other off their references when several accelerate at once (the executed acceleration
        reached 3-4x the setpoint's; with it 1.5-1.8x, in a stress test of every joint jumping at once at
        the limits). A velocity reference that steps at the start of the period makes the damping term push
        for the same change of speed the feed-forward already pays for: ramped, the executed acceleration
        of the planner's stream at the full limit peaked at 1.41x the limit instead of 1.57x
        (``bench/bench_servo_tracking.py``)."""
        start = self.limits.clip_positions(np.asarray(start, dtype=float))
        end = self.limits.clip_positions(np.asarray(end, dtype=float))
        v_end = self.limits.clip_velocities(np.asarray(velocities, dtype=float))
        v_start = v_end if start_velocities is None else self.limits.clip_velocities(
            np.asarray(start_velocities, dtype=float))
        wanted = None
        if accelerations is not None:
            wanted = np.zeros(self.model.nv)
            wanted[self.dof_address] = np.asarray(accelerations, dtype=float)
        torque = np.zeros(self.model.nv)
        step = (end - start) / n_steps
        velocity_step = (v_end - v_start) / n_steps
        for k in range(1, n_steps + 1):
            self.data.ctrl[self.position_actuator] = start + step * k
            self.data.ctrl[self.velocity_actuator] = v_start + velocity_step * k
            if wanted is not None:
                mujoco.mj_mulM(self.model, self.data, torque, wanted)
                self.data.qfrc_applied[self.dof_address] = torque[self.dof_address]
            mujoco.mj_step(self.model, self.data)
        if wanted is not None:
            self.data.qfrc_applied[self.dof_address] = 0.0

    def commanded_positions(self) -> np.ndarray:
        return np.array(self.data.ctrl[self.position_actuator])

    def step(self, n_steps: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n_steps)

    def positions(self) -> np.ndarray:
        return np.array(self.data.qpos[self.qpos_address])

    def velocities(self) -> np.ndarray:
        return np.array(self.data.qvel[self.dof_address])

    def efforts(self) -> np.ndarray:
        """Actuator torque on each joint (N m), after the effort clamp, gravity compensation included."""
        return np.array(self.data.qfrc_actuator[self.dof_address])
