"""Generate ``gesture_humanoid.urdf``: the project's upper-body humanoid character.

Run ``python urdf/make_gesture_humanoid.py`` after editing the tables below; a test checks that the
committed URDF equals this script's output, so the numbers live in one place.

Design (see urdf/README.md):
- REP 103 frames: x forward, y left, z up. Every joint origin has zero rotation, so at the zero pose
  (a T-pose, palms down, like the GENEA BVH rest pose) every joint frame is aligned with the world.
- A 3-DoF human joint is a chain of three hinges ``<joint>_x`` -> ``<joint>_y`` -> ``<joint>_z``
  (parent to child), joined by tiny intermediate links ``<joint>_x_link`` and ``<joint>_y_link``.
  A Y-up, Z-forward, X-left BVH frame maps onto this frame by the cyclic renaming
  BVH Z -> x, BVH X -> y, BVH Y -> z, so a BVH joint with channel order ``Zrotation Xrotation
  Yrotation`` maps onto the three hinges with the same angles, in the same order.
- Masses follow de Leva (1996) segment fractions for a 70 kg, 1.70 m adult.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

URDF_PATH = Path(__file__).resolve().parent / "gesture_humanoid.urdf"
LIMITS_PATH = URDF_PATH.with_name("gesture_humanoid_limits.yaml")
REST_POSE_PATH = URDF_PATH.with_name("gesture_humanoid_rest_pose.yaml")

BODY_MASS_KG = 70.0
# tiny links between the hinges of one multi-DoF joint: MuJoCo needs a positive mass and inertia
INTERMEDIATE_MASS_KG = 0.001
INTERMEDIATE_INERTIA = 1e-6

MATERIALS = {
    "skin": (0.93, 0.76, 0.62, 1.0),
    "shirt": (0.16, 0.45, 0.62, 1.0),
    "trousers": (0.17, 0.19, 0.27, 1.0),
    "shoes": (0.25, 0.16, 0.10, 1.0),
    "hair": (0.27, 0.17, 0.09, 1.0),
    "eye": (0.08, 0.08, 0.10, 1.0),
    "collision": (0.8, 0.2, 0.2, 0.3),
}


@dataclass(frozen=True)
class Shape:
    """One primitive: kind is box (size = x y z), cylinder (radius, length along local z) or sphere."""

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    material: str = "skin"


@dataclass(frozen=True)
class Link:
    name: str
    mass: float
    com: tuple[float, float, float]
    # principal moments about the centre of mass, in the link frame (kg m^2)
    inertia: tuple[float, float, float]
    visuals: tuple[Shape, ...] = ()
    collisions: tuple[Shape, ...] = ()


@dataclass(frozen=True)
class Hinge:
    """Limits of one revolute joint (rad, rad/s, N m, N m s/rad)."""

    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float


@dataclass
class Robot:
    links: list[Link] = field(default_factory=list)
    joints: list[str] = field(default_factory=list)


ALONG_Y = (math.pi / 2, 0.0, 0.0)  # turns a cylinder's local z axis onto the link's y axis


def cylinder_inertia(mass: float, radius: float, length: float, axis: str) -> tuple[float, float, float]:
    """Principal inertia of a solid cylinder whose axis is x, y or z."""
    axial = 0.5 * mass * radius**2
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return tuple(axial if a == axis else transverse for a in "xyz")  # type: ignore[return-value]


def box_inertia(mass: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (mass * (sy**2 + sz**2) / 12, mass * (sx**2 + sz**2) / 12, mass * (sx**2 + sy**2) / 12)


def sphere_inertia(mass: float, radius: float) -> tuple[float, float, float]:
    moment = 0.4 * mass * radius**2
    return (moment, moment, moment)


def fraction(percent: float) -> float:
    """Segment mass from its de Leva (1996) percentage of body mass."""
    return round(BODY_MASS_KG * percent / 100.0, 3)


# ---- geometry (m), T-pose, link frames at the joint centres ---------------------------------------
PELVIS_HEIGHT = 0.95  # pelvis frame above the floor
HIP_OFFSET = (0.0, 0.09, -0.07)
THIGH_LENGTH, SHANK_LENGTH = 0.42, 0.40
ABDOMEN_OFFSET = (0.0, 0.0, 0.10)  # lumbar joint above the pelvis frame
NECK_OFFSET = (0.0, 0.0, 0.42)  # neck base above the lumbar joint
SHOULDER_OFFSET = (0.0, 0.19, 0.37)  # shoulder centre from the lumbar joint (left; mirrored on the right)
UPPER_ARM_LENGTH, FOREARM_LENGTH, HAND_LENGTH = 0.29, 0.26, 0.18

# ---- limits --------------------------------------------------------------------------------------
# Left side; the right side mirrors x and z (sign flip of the range) and keeps y (twist) symmetric.
# Left arm: shoulder_x < 0 lowers the arm, shoulder_z < 0 swings it forward, elbow > 0 flexes.
LEFT_HINGES: dict[str, Hinge] = {
    "shoulder_x": Hinge(-1.70, 1.60, 6.0, 80.0, 0.5),
    "shoulder_y": Hinge(-1.50, 1.50, 6.0, 60.0, 0.5),
    "shoulder_z": Hinge(-2.20, 0.80, 6.0, 80.0, 0.5),
    "elbow": Hinge(0.0, 2.50, 8.0, 60.0, 0.3),
    "wrist_x": Hinge(-1.10, 1.10, 10.0, 15.0, 0.05),
    "wrist_y": Hinge(-1.30, 1.30, 10.0, 10.0, 0.05),
    "wrist_z": Hinge(-0.50, 0.50, 10.0, 15.0, 0.05),
}
CENTRE_HINGES: dict[str, Hinge] = {
    "abdomen_x": Hinge(-0.50, 0.50, 3.0, 200.0, 2.0),
    "abdomen_y": Hinge(-0.40, 0.80, 3.0, 200.0, 2.0),
    "abdomen_z": Hinge(-0.70, 0.70, 3.0, 150.0, 2.0),
    "neck_x": Hinge(-0.60, 0.60, 5.0, 30.0, 0.3),
    "neck_y": Hinge(-0.70, 0.90, 5.0, 30.0, 0.3),
    "neck_z": Hinge(-1.20, 1.20, 5.0, 30.0, 0.3),
}


# Maximum accelerations (rad/s^2) for planners; URDF has no field for them. Human gesture strokes
# reach a few hundred deg/s^2 at the shoulder and more at the distal joints.
ACCELERATION_LIMITS: dict[str, float] = {
    "shoulder_x": 40.0, "shoulder_y": 40.0, "shoulder_z": 40.0, "elbow": 60.0,
    "wrist_x": 80.0, "wrist_y": 80.0, "wrist_z": 80.0,
    "abdomen_x": 15.0, "abdomen_y": 15.0, "abdomen_z": 15.0,
    "neck_x": 30.0, "neck_y": 30.0, "neck_z": 30.0,
}

# Rest pose (rad): arms hanging slightly away from the thighs, elbows a little bent, palms facing the
# thighs. Left side given; the right side mirrors it like the limits.
LEFT_REST_POSE: dict[str, float] = {
    "shoulder_x": -1.40, "shoulder_y": 0.0, "shoulder_z": -0.10, "elbow": 0.25,
    "wrist_x": 0.0, "wrist_y": 0.0, "wrist_z": 0.0,
}


def mirrored(name: str, hinge: Hinge) -> Hinge:
    """Right-side limits: hinges about x and z (and the elbow, whose axis is -z on the left) flip sign."""
    if name.endswith("_y") or name == "elbow":
        return hinge
    return Hinge(-hinge.upper, -hinge.lower, hinge.velocity, hinge.effort, hinge.damping)


def fmt(values: tuple[float, ...]) -> str:
    return " ".join(f"{v:.6g}" if abs(v) > 1e-12 else "0" for v in values)


def shape_xml(tag: str, shape: Shape, with_material: bool) -> str:
    if shape.kind == "box":
        geometry = f'<box size="{fmt(shape.size)}"/>'
    elif shape.kind == "cylinder":
        geometry = f'<cylinder radius="{shape.size[0]:.6g}" length="{shape.size[1]:.6g}"/>'
    elif shape.kind == "sphere":
        geometry = f'<sphere radius="{shape.size[0]:.6g}"/>'
    else:
        raise ValueError(f"unknown primitive {shape.kind!r}")
    material = f'\n      <material name="{shape.material}"/>' if with_material else ""
    return (
        f"    <{tag}>\n"
        f'      <origin xyz="{fmt(shape.xyz)}" rpy="{fmt(shape.rpy)}"/>\n'
        f"      <geometry>{geometry}</geometry>{material}\n"
        f"    </{tag}>\n"
    )


def link_xml(link: Link) -> str:
    ixx, iyy, izz = link.inertia
    body = (
        f'  <link name="{link.name}">\n'
        "    <inertial>\n"
        f'      <origin xyz="{fmt(link.com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{link.mass:.6g}"/>\n'
        f'      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/>\n'
        "    </inertial>\n"
    )
    body += "".join(shape_xml("visual", s, True) for s in link.visuals)
    body += "".join(shape_xml("collision", s, False) for s in link.collisions)
    return body + "  </link>\n"


def fixed_xml(name: str, parent: str, child: str, xyz: tuple[float, float, float]) -> str:
    return (
        f'  <joint name="{name}" type="fixed">\n'
        f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
        "  </joint>\n"
    )


def revolute_xml(
    name: str, parent: str, child: str, xyz: tuple[float, float, float], axis: tuple[float, ...], hinge: Hinge
) -> str:
    return (
        f'  <joint name="{name}" type="revolute">\n'
        f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
        f'    <axis xyz="{fmt(axis)}"/>\n'
        f'    <limit lower="{hinge.lower:.6g}" upper="{hinge.upper:.6g}" '
        f'velocity="{hinge.velocity:.6g}" effort="{hinge.effort:.6g}"/>\n'
        f'    <dynamics damping="{hinge.damping:.6g}" friction="0"/>\n'
        "  </joint>\n"
    )


def intermediate(name: str) -> Link:
    return Link(name, INTERMEDIATE_MASS_KG, (0.0, 0.0, 0.0), (INTERMEDIATE_INERTIA,) * 3)


def ball_chain(
    joint: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    hinges: dict[str, Hinge],
    out: list[str],
    links: list[Link],
) -> None:
    """Three hinges x -> y -> z between parent and child (the BVH Z X Y order, see module docstring)."""
    chain = [parent, f"{joint}_x_link", f"{joint}_y_link", child]
    links.extend([intermediate(chain[1]), intermediate(chain[2])])
    for i, axis_name in enumerate("xyz"):
        axis = tuple(1.0 if a == axis_name else 0.0 for a in "xyz")
        origin = xyz if i == 0 else (0.0, 0.0, 0.0)
        out.append(revolute_xml(f"{joint}_{axis_name}", chain[i], chain[i + 1], origin, axis, hinges[axis_name]))


def side_links(side: str, sign: float) -> tuple[Link, Link, Link, Link, Link, Link]:
    """Upper arm, forearm, hand, thigh, shank, foot of one side (sign +1 left, -1 right)."""
    ua, fa, hd = UPPER_ARM_LENGTH, FOREARM_LENGTH, HAND_LENGTH
    m_ua, m_fa, m_hd = fraction(2.71), fraction(1.62), fraction(0.61)
    upper_arm = Link(
        f"{side}_upper_arm", m_ua, (0.0, sign * 0.42 * ua, 0.0), cylinder_inertia(m_ua, 0.045, ua, "y"),
        visuals=(
            Shape("sphere", (0.055,), material="shirt"),
            Shape("cylinder", (0.045, ua - 0.04), (0.0, sign * ua / 2, 0.0), ALONG_Y, "shirt"),
        ),
        collisions=(Shape("cylinder", (0.045, ua - 0.04), (0.0, sign * ua / 2, 0.0), ALONG_Y),),
    )
    forearm = Link(
        f"{side}_forearm", m_fa, (0.0, sign * 0.43 * fa, 0.0), cylinder_inertia(m_fa, 0.037, fa, "y"),
        visuals=(
            Shape("sphere", (0.042,), material="skin"),
            Shape("cylinder", (0.037, fa - 0.03), (0.0, sign * fa / 2, 0.0), ALONG_Y, "skin"),
            Shape("sphere", (0.032,), (0.0, sign * fa, 0.0), material="skin"),
        ),
        collisions=(Shape("cylinder", (0.037, fa - 0.03), (0.0, sign * fa / 2, 0.0), ALONG_Y),),
    )
    # palm down at the zero pose: thin along z; at the rest pose (arms down) the palms face the thighs
    hand = Link(
        f"{side}_hand", m_hd, (0.0, sign * 0.08, 0.0), box_inertia(m_hd, 0.085, 0.16, 0.03),
        visuals=(
            Shape("box", (0.09, 0.11, 0.035), (0.0, sign * 0.06, 0.0), material="skin"),
            Shape("box", (0.08, 0.075, 0.025), (0.0, sign * 0.145, 0.0), material="skin"),
            Shape("cylinder", (0.013, 0.055), (0.05, sign * 0.065, 0.0), ALONG_Y, "skin"),
        ),
        collisions=(Shape("box", (0.085, hd, 0.03), (0.0, sign * hd / 2, 0.0)),),
    )
    m_th, m_sh, m_ft = fraction(14.16), fraction(4.33), fraction(1.37)
    thigh = Link(
        f"{side}_thigh", m_th, (0.0, 0.0, -0.41 * THIGH_LENGTH), cylinder_inertia(m_th, 0.07, THIGH_LENGTH, "z"),
        visuals=(Shape("cylinder", (0.07, THIGH_LENGTH), (0.0, 0.0, -THIGH_LENGTH / 2), material="trousers"),),
        collisions=(Shape("cylinder", (0.07, THIGH_LENGTH), (0.0, 0.0, -THIGH_LENGTH / 2)),),
    )
    shank = Link(
        f"{side}_shank", m_sh, (0.0, 0.0, -0.44 * SHANK_LENGTH), cylinder_inertia(m_sh, 0.05, SHANK_LENGTH, "z"),
        visuals=(
            Shape("sphere", (0.058,), material="trousers"),
            Shape("cylinder", (0.05, SHANK_LENGTH), (0.0, 0.0, -SHANK_LENGTH / 2), material="trousers"),
        ),
        collisions=(Shape("cylinder", (0.05, SHANK_LENGTH), (0.0, 0.0, -SHANK_LENGTH / 2)),),
    )
    foot_height = PELVIS_HEIGHT + HIP_OFFSET[2] - THIGH_LENGTH - SHANK_LENGTH
    foot_box = Shape("box", (0.25, 0.095, foot_height), (0.05, 0.0, -foot_height / 2), material="shoes")
    foot = Link(
        f"{side}_foot", m_ft, (0.05, 0.0, -foot_height / 2), box_inertia(m_ft, 0.25, 0.095, foot_height),
        visuals=(foot_box,), collisions=(Shape("box", foot_box.size, foot_box.xyz),),
    )
    return upper_arm, forearm, hand, thigh, shank, foot


def build() -> str:
    links: list[Link] = [Link("world", 0.0, (0, 0, 0), (0, 0, 0))]
    joints: list[str] = []
    m_pelvis, m_torso, m_head = fraction(11.17), fraction(16.33 + 15.96), fraction(6.94)
    links.append(Link(
        "pelvis", m_pelvis, (0.0, 0.0, -0.01), box_inertia(m_pelvis, 0.19, 0.31, 0.15),
        visuals=(
            Shape("box", (0.19, 0.31, 0.15), (0.0, 0.0, -0.01), material="trousers"),
            Shape("box", (0.195, 0.315, 0.025), (0.0, 0.0, 0.07), material="shoes"),
        ),
        collisions=(Shape("box", (0.19, 0.31, 0.15), (0.0, 0.0, -0.01)),),
    ))
    joints.append(fixed_xml("world_to_pelvis", "world", "pelvis", (0.0, 0.0, PELVIS_HEIGHT)))
    # torso: abdomen and chest above the lumbar joint (one rigid link, as in the report's skeleton)
    links.append(Link(
        "torso", m_torso, (0.0, 0.0, 0.20), box_inertia(m_torso, 0.21, 0.32, 0.40),
        visuals=(
            Shape("box", (0.18, 0.29, 0.22), (0.0, 0.0, 0.05), material="shirt"),
            Shape("box", (0.21, 0.34, 0.22), (0.0, 0.0, 0.24), material="shirt"),
            Shape("cylinder", (0.075, 0.30), (0.0, 0.0, 0.33), ALONG_Y, "shirt"),
        ),
        collisions=(
            Shape("box", (0.18, 0.29, 0.22), (0.0, 0.0, 0.05)),
            Shape("box", (0.21, 0.34, 0.30), (0.0, 0.0, 0.26)),
        ),
    ))
    ball_chain("abdomen", "pelvis", "torso", ABDOMEN_OFFSET,
               {a: CENTRE_HINGES[f"abdomen_{a}"] for a in "xyz"}, joints, links)
    links.append(Link(
        "head", m_head, (0.02, 0.0, 0.12), sphere_inertia(m_head, 0.10),
        visuals=(
            Shape("cylinder", (0.045, 0.10), (0.0, 0.0, 0.03), material="skin"),
            Shape("sphere", (0.10,), (0.015, 0.0, 0.14), material="skin"),
            Shape("sphere", (0.097,), (-0.012, 0.0, 0.165), material="hair"),
            Shape("sphere", (0.013,), (0.105, 0.036, 0.155), material="eye"),
            Shape("sphere", (0.013,), (0.105, -0.036, 0.155), material="eye"),
            Shape("box", (0.03, 0.022, 0.04), (0.115, 0.0, 0.125), material="skin"),
            Shape("sphere", (0.022,), (0.005, 0.098, 0.135), material="skin"),
            Shape("sphere", (0.022,), (0.005, -0.098, 0.135), material="skin"),
        ),
        collisions=(
            Shape("cylinder", (0.045, 0.10), (0.0, 0.0, 0.03)),
            Shape("sphere", (0.10,), (0.015, 0.0, 0.14)),
        ),
    ))
    ball_chain("neck", "torso", "head", NECK_OFFSET, {a: CENTRE_HINGES[f"neck_{a}"] for a in "xyz"}, joints, links)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        upper_arm, forearm, hand, thigh, shank, foot = side_links(side, sign)
        links.extend([upper_arm, forearm, hand, thigh, shank, foot])
        hinges = {n: h if sign > 0 else mirrored(n, h) for n, h in LEFT_HINGES.items()}
        shoulder = (SHOULDER_OFFSET[0], sign * SHOULDER_OFFSET[1], SHOULDER_OFFSET[2])
        ball_chain(f"{side}_shoulder", "torso", upper_arm.name, shoulder,
                   {a: hinges[f"shoulder_{a}"] for a in "xyz"}, joints, links)
        # elbow axis -z on the left, +z on the right: positive angle flexes the forearm forward
        joints.append(revolute_xml(f"{side}_elbow", upper_arm.name, forearm.name,
                                   (0.0, sign * UPPER_ARM_LENGTH, 0.0), (0.0, 0.0, -sign), hinges["elbow"]))
        ball_chain(f"{side}_wrist", forearm.name, hand.name, (0.0, sign * FOREARM_LENGTH, 0.0),
                   {a: hinges[f"wrist_{a}"] for a in "xyz"}, joints, links)
        hip = (HIP_OFFSET[0], sign * HIP_OFFSET[1], HIP_OFFSET[2])
        joints.append(fixed_xml(f"{side}_hip", "pelvis", thigh.name, hip))
        joints.append(fixed_xml(f"{side}_knee", thigh.name, shank.name, (0.0, 0.0, -THIGH_LENGTH)))
        joints.append(fixed_xml(f"{side}_ankle", shank.name, foot.name, (0.0, 0.0, -SHANK_LENGTH)))

    out = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by urdf/make_gesture_humanoid.py; edit that script, not this file. -->\n",
        '<robot name="gesture_humanoid">\n',
        "  <mujoco>\n"
        '    <compiler discardvisual="false" fusestatic="false" balanceinertia="true" angle="radian"/>\n'
        "  </mujoco>\n",
    ]
    out += [
        f'  <material name="{name}"><color rgba="{fmt(rgba)}"/></material>\n' for name, rgba in MATERIALS.items()
    ]
    out += [link_xml(link) if link.name != "world" else '  <link name="world"/>\n' for link in links]
    out += joints
    out.append("</robot>\n")
    return "".join(out)


def hinge_names() -> list[str]:
    """Every revolute joint, in URDF order."""
    arm = [*(f"shoulder_{a}" for a in "xyz"), "elbow", *(f"wrist_{a}" for a in "xyz")]
    return [
        *(f"abdomen_{a}" for a in "xyz"), *(f"neck_{a}" for a in "xyz"),
        *(f"left_{n}" for n in arm), *(f"right_{n}" for n in arm),
    ]


def side_free_name(joint: str) -> str:
    return joint.removeprefix("left_").removeprefix("right_")


def limits_yaml() -> str:
    """Acceleration limits in the ros2_control / MoveIt ``joint_limits.yaml`` layout."""
    lines = [
        "# Generated by urdf/make_gesture_humanoid.py. Acceleration limits (rad/s^2) of the revolute",
        "# joints of gesture_humanoid.urdf, in the ros2_control / MoveIt joint_limits.yaml layout.",
        "# Position, velocity and effort limits live in the URDF <limit> tags.",
        "joint_limits:",
    ]
    for joint in hinge_names():
        lines += [
            f"  {joint}:",
            "    has_acceleration_limits: true",
            f"    max_acceleration: {ACCELERATION_LIMITS[side_free_name(joint)]:.6g}",
        ]
    return "\n".join(lines) + "\n"


def rest_pose_yaml() -> str:
    lines = [
        "# Generated by urdf/make_gesture_humanoid.py. The character's rest pose (rad): arms down by the",
        "# sides. The zero pose of gesture_humanoid.urdf is a T-pose (the BVH rest pose); the simulator",
        "# starts here and planners return here.",
        "rest_pose:",
    ]
    for joint in hinge_names():
        name = side_free_name(joint)
        value = LEFT_REST_POSE.get(name, 0.0)
        if joint.startswith("right_") and not (name.endswith("_y") or name == "elbow"):
            value = -value
        lines.append(f"  {joint}: {value + 0.0:.6g}")
    return "\n".join(lines) + "\n"


def outputs() -> dict[Path, str]:
    return {URDF_PATH: build(), LIMITS_PATH: limits_yaml(), REST_POSE_PATH: rest_pose_yaml()}


if __name__ == "__main__":
    for path, text in outputs().items():
        path.write_text(text)
        print(f"wrote {path}")
