#!/usr/bin/env python3
"""Writes the dual-arm cell's two Panda-proportioned arms as URDF.

Kinematics: the Panda's modified (Craig) DH table and joint limits from
../shared/notes/robots.md; a joint's URDF origin is
xyz = (a, -sin(alpha) d, cos(alpha) d), rpy = (alpha, 0, 0).
Collision shapes are simple: one cylinder per link along the segment to
the next joint (a sphere where that segment is empty), boxes for the hand
and fingers. Inertias are isotropic: a solid cylinder's largest moment
(the segment's length and the link's radius and mass), about the segment's middle.

    python3 scripts/dual_arm/make_urdf.py   # rewrites assets/dual_arm/*.urdf
"""
import math
import os

DH = [  # a (m), d (m), alpha (rad)
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
]
FLANGE_D = 0.107
Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
DQ_MAX = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
TAU_MAX = [87, 87, 87, 87, 12, 12, 12]
MASS = [0.63, 4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74]  # link0..link7
RADIUS = [0.06, 0.06, 0.06, 0.055, 0.055, 0.05, 0.05, 0.045]
HAND_MASS, FINGER_MASS = 0.73, 0.015
FINGER_OFFSET, FINGER_STROKE, FINGER_FORCE = 0.0584, 0.04, 100.0


def origin(a, d, alpha):
    return (a, -math.sin(alpha) * d, math.cos(alpha) * d), (alpha, 0.0, 0.0)


def f(v):
    return " ".join(f"{x:.6g}" if abs(x) > 1e-12 else "0" for x in v)


def segment_shape(p, radius):
    """A cylinder from the link origin to p (URDF cylinders run along z)."""
    length = math.sqrt(sum(x * x for x in p))
    if length < 1e-9:
        return f'<geometry><sphere radius="{radius}"/></geometry>', (0, 0, 0), (0, 0, 0), radius
    dx, dy, dz = (x / length for x in p)
    # Rotation taking z to (dx, dy, dz): pitch about y, then yaw about z.
    pitch = math.acos(max(-1.0, min(1.0, dz)))
    yaw = math.atan2(dy, dx)
    mid = tuple(x / 2 for x in p)
    return (
        f'<geometry><cylinder radius="{radius}" length="{length:.6g}"/></geometry>',
        mid,
        (0.0, pitch, yaw),
        length,
    )


def inertial(mass, radius, length, com=(0, 0, 0)):
    ixx = mass * (3 * radius**2 + length**2) / 12
    i = (max(ixx, mass * radius**2 / 2, 1e-5),)
    return (
        f'    <inertial><origin xyz="{f(com)}" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{i[0]:.6g}" ixy="0" ixz="0" iyy="{i[0]:.6g}" iyz="0" izz="{i[0]:.6g}"/></inertial>\n'
    )


def link(name, mass, radius, seg):
    geom, mid, rpy, length = segment_shape(seg, radius)
    return (
        f'  <link name="{name}">\n'
        + inertial(mass, radius, length, mid)
        + f'    <visual><origin xyz="{f(mid)}" rpy="{f(rpy)}"/>{geom}</visual>\n'
        + f'    <collision name="{name}"><origin xyz="{f(mid)}" rpy="{f(rpy)}"/>{geom}</collision>\n'
        + "  </link>\n"
    )


def arm(prefix):
    out = []
    origins = [origin(*row) for row in DH] + [((0, 0, FLANGE_D), (0, 0, 0))]
    for k in range(8):
        out.append(link(f"{prefix}_link{k}", MASS[k], RADIUS[k], origins[k][0]))
    for j in range(7):
        xyz, rpy = origins[j]
        out.append(
            f'  <joint name="{prefix}_joint{j + 1}" type="revolute">\n'
            f'    <parent link="{prefix}_link{j}"/><child link="{prefix}_link{j + 1}"/>\n'
            f'    <origin xyz="{f(xyz)}" rpy="{f(rpy)}"/><axis xyz="0 0 1"/>\n'
            f'    <limit lower="{Q_MIN[j]}" upper="{Q_MAX[j]}" effort="{TAU_MAX[j]}" velocity="{DQ_MAX[j]}"/>\n'
            "  </joint>\n"
        )
    return out


def pregrasp():
    out = arm("pregrasp")
    # A plain end effector: a rod and a ball, the ball's centre 0.10 m past the flange.
    out.append(
        '  <link name="pregrasp_ee">\n'
        + inertial(0.3, 0.02, 0.1, (0, 0, 0.05))
        + '    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.015" length="0.1"/></geometry></visual>\n'
        '    <collision name="pregrasp_ee_rod"><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.015" length="0.1"/></geometry></collision>\n'
        '    <collision name="pregrasp_ee_tip"><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><sphere radius="0.025"/></geometry></collision>\n'
        "  </link>\n"
        '  <joint name="pregrasp_flange" type="fixed">\n'
        '    <parent link="pregrasp_link7"/><child link="pregrasp_ee"/>\n'
        f'    <origin xyz="0 0 {FLANGE_D}" rpy="0 0 0"/>\n'
        "  </joint>\n"
    )
    return out


def grasp():
    out = arm("grasp")
    out.append(
        '  <link name="grasp_hand">\n'
        + inertial(HAND_MASS, 0.03, 0.2, (0, 0, 0.03))
        + '    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.06"/></geometry></visual>\n'
        '    <collision name="grasp_hand"><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.06"/></geometry></collision>\n'
        "  </link>\n"
        '  <joint name="grasp_hand_joint" type="fixed">\n'
        '    <parent link="grasp_link7"/><child link="grasp_hand"/>\n'
        f'    <origin xyz="0 0 {FLANGE_D}" rpy="0 0 {-math.pi / 4:.6g}"/>\n'
        "  </joint>\n"
    )
    for side, sign in (("left", 1), ("right", -1)):
        out.append(
            f'  <link name="grasp_finger_{side}">\n'
            + inertial(FINGER_MASS, 0.01, 0.05, (0, sign * 0.0075, 0.025))
            + f'    <visual><origin xyz="0 {sign * 0.0075} 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.05"/></geometry></visual>\n'
            f'    <collision name="grasp_finger_{side}"><origin xyz="0 {sign * 0.0075} 0.025" rpy="0 0 0"/><geometry><box size="0.02 0.015 0.05"/></geometry></collision>\n'
            "  </link>\n"
            f'  <joint name="grasp_finger_joint_{side}" type="prismatic">\n'
            f'    <parent link="grasp_hand"/><child link="grasp_finger_{side}"/>\n'
            f'    <origin xyz="0 0 {FINGER_OFFSET}" rpy="0 0 0"/><axis xyz="0 {sign} 0"/>\n'
            f'    <limit lower="0" upper="{FINGER_STROKE}" effort="{FINGER_FORCE}" velocity="0.2"/>\n'
            "  </joint>\n"
        )
    return out


def write(name, body):
    root = os.path.join(os.path.dirname(__file__), "..", "..", "assets", "dual_arm")
    os.makedirs(root, exist_ok=True)
    text = (
        '<?xml version="1.0"?>\n'
        f"<!-- Written by scripts/dual_arm/make_urdf.py: Panda proportions (modified DH, limits, masses\n"
        f"     from ../shared/notes/robots.md), simple collision shapes. Do not edit by hand. -->\n"
        f'<robot name="{name}">\n' + "".join(body) + "</robot>\n"
    )
    with open(os.path.join(root, f"{name}.urdf"), "w") as fh:
        fh.write(text)


write("panda_pregrasp", pregrasp())
write("panda_grasp", grasp())
