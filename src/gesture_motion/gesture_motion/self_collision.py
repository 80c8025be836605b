"""Self-collision of the character's hands and forearms with its body, checked in MuJoCo.

The character's URDF (``urdf/gesture_humanoid.urdf``) has collision shapes on every link. MuJoCo loads
it as it is (the same model the simulator compiles, without the servos) and, per pose, computes the
signed distance between each *limb* shape (forearm and hand collision geoms of both arms) and each
*body* shape (pelvis, torso, head, thighs, and the other arm's forearm and hand) with
``mujoco.mj_geomDistance``: negative means the shapes overlap (what ``mj_collision`` reports as a contact).
A pose collides when any distance is below ``clearance_m``. Shapes of neighbouring links (the upper arm
at the shoulder) are not checked: they touch by construction.

Poses are hinge-angle vectors in the order of :attr:`SelfCollisionChecker.joint_names` (the URDF's
revolute joints); :meth:`SelfCollisionChecker.pose_vector` builds one from ``{joint: rad}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

#: links whose collision shapes may not enter the body, per side
LIMB_LINKS = {"left": ("left_forearm", "left_hand"), "right": ("right_forearm", "right_hand")}
#: links the limbs must keep out of (besides the other arm's limb links)
BODY_LINKS = ("pelvis", "torso", "head", "left_thigh", "right_thigh")
DEFAULT_CLEARANCE_M = 0.01


@dataclass(frozen=True)
class Contact:
    """The closest pair of a colliding pose: the limb link, the body link and their signed distance (m)."""

    limb_link: str
    body_link: str
    distance_m: float


class SelfCollisionChecker:
    """Signed distances between the character's limb and body collision shapes, per pose.

    ``urdf_path`` defaults to the installed character (:func:`gesture_motion.character.default_urdf_path`).
    """

    def __init__(self, urdf_path: str | Path | None = None, clearance_m: float = DEFAULT_CLEARANCE_M) -> None:
        if urdf_path is None:
            from gesture_motion.character import default_urdf_path

            urdf_path = default_urdf_path()
        self.urdf_path = Path(urdf_path)
        self.clearance_m = float(clearance_m)
        self.model = mujoco.MjModel.from_xml_path(str(self.urdf_path))
        self.data = mujoco.MjData(self.model)
        joints = [self.model.joint(j) for j in range(self.model.njnt)
                  if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        self.joint_names: tuple[str, ...] = tuple(j.name for j in joints)
        self._qpos = np.array([self.model.jnt_qposadr[j.id] for j in joints], dtype=int)
        body_of = {self.model.body(b).name: b for b in range(self.model.nbody)}
        missing = [n for side in LIMB_LINKS.values() for n in side if n not in body_of]
        missing += [n for n in BODY_LINKS if n not in body_of]
        if missing:
            raise ValueError(f"{self.urdf_path}: links {missing} are not in the model; the self-collision check "
                             f"needs {list(LIMB_LINKS.values())} and {list(BODY_LINKS)}")

        def collision_geoms(link: str) -> list[int]:
            body = body_of[link]
            return [g for g in range(self.model.ngeom)
                    if self.model.geom_bodyid[g] == body and self.model.geom_contype[g] != 0]

        pairs: list[tuple[int, int]] = []
        for side, limb in LIMB_LINKS.items():
            other = LIMB_LINKS["right" if side == "left" else "left"]
            for limb_link in limb:
                for body_link in BODY_LINKS + (other if side == "left" else ()):  # each hand-hand pair once
                    pairs += [(a, b) for a in collision_geoms(limb_link) for b in collision_geoms(body_link)]
        if not pairs:
            raise ValueError(f"{self.urdf_path}: no collision shapes on the limb and body links")
        self._pairs = np.array(pairs, dtype=int)
        self._link_of_geom = {g: self.model.body(int(self.model.geom_bodyid[g])).name for g in range(self.model.ngeom)}
        self._fromto = np.zeros(6)

    def pose_vector(self, pose: Mapping[str, float]) -> np.ndarray:
        """(H,) hinge angles from ``{joint: rad}`` (joints not given are 0); KeyError naming an unknown one."""
        unknown = sorted(set(pose) - set(self.joint_names))
        if unknown:
            raise KeyError(f"{self.urdf_path}: {unknown} are not hinge joints; known: {list(self.joint_names)}")
        return np.array([float(pose.get(name, 0.0)) for name in self.joint_names])

    def distances(self, pose: np.ndarray) -> np.ndarray:
        """(P,) signed distances (m) of the limb/body shape pairs at ``pose`` (negative: overlapping)."""
        q = np.asarray(pose, dtype=float)
        if q.shape != (len(self.joint_names),):
            raise ValueError(f"pose: expected {len(self.joint_names)} hinge angles in joint_names order, got {q.shape}")
        self.data.qpos[self._qpos] = q
        mujoco.mj_kinematics(self.model, self.data)
        # beyond this the exact distance does not matter: a pair that far is clear
        horizon = max(0.1, 2 * self.clearance_m)
        return np.array([mujoco.mj_geomDistance(self.model, self.data, int(a), int(b), horizon, self._fromto)
                         for a, b in self._pairs])

    def closest(self, pose: np.ndarray) -> Contact:
        """The closest limb/body pair at ``pose``."""
        d = self.distances(pose)
        k = int(np.argmin(d))
        a, b = self._pairs[k]
        return Contact(self._link_of_geom[int(a)], self._link_of_geom[int(b)], float(d[k]))

    def collides(self, pose: np.ndarray) -> bool:
        """True when a forearm or hand comes closer than ``clearance_m`` to the body or the other arm."""
        return bool(np.min(self.distances(pose)) < self.clearance_m)

    def colliding_frames(self, poses: np.ndarray) -> np.ndarray:
        """(F,) bool: which of the (F, H) poses collide."""
        return np.array([self.collides(pose) for pose in np.asarray(poses, dtype=float)], dtype=bool)
