"""Which joints of a character or robot are its arms and which its torso, neck and head, by joint name.

What a viewer reads as gesturing is the arms' motion: the behaviour benchmark measures arm speed, and the
planner times its strokes on the same joints. Names are matched by part (``left_elbow``, ``r_shoulder_pitch``,
``neck_x``), case-insensitive.
"""

from __future__ import annotations

from collections.abc import Sequence

#: joint-name parts of the arm and of the axial (torso, neck, head) joints
ARM_PARTS = ("shoulder", "elbow", "wrist", "clavicle", "forearm", "hand")
AXIAL_PARTS = ("abdomen", "spine", "chest", "torso", "waist", "pelvis", "neck", "head")


def joint_groups(names: Sequence[str]) -> tuple[list[str], list[str]]:
    """(arm joints, torso/neck/head joints) among ``names``, by name (``left_elbow``, ``neck_x``, ...)."""
    arm = [n for n in names if any(part in n.lower() for part in ARM_PARTS)]
    axial = [n for n in names if n not in arm and any(part in n.lower() for part in AXIAL_PARTS)]
    return arm, axial
