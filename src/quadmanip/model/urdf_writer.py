"""A spec written as URDF: what :func:`quadmanip.model.urdf.spec_from_urdf` reads back.

The base link ``base`` is Σ_b (its inertial at the origin), each arm link is the child of
a revolute joint with the spec's origin, fixed rotation (as ``rpy``) and axis, and the
component a link ``component`` on a fixed joint. Numbers are written with ``repr``, so a
spec whose joints have no fixed rotation reads back bit for bit. The rotors are not URDF;
they stay arguments of ``from_urdf``. The package's ``model/data/paper.urdf`` and
``paper-component.urdf`` are this writer's text of the paper's robot (Table 1).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from quadmanip.model.spec import AerialManipulatorSpec, Mat3

__all__ = ["rpy_of", "urdf_text"]


def _num(values: Iterable[float]) -> str:
    return " ".join(repr(float(v) + 0.0) for v in values)


def rpy_of(rotation: Mat3) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw of R = Rz(y) Ry(p) Rx(r)."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: put it all in roll
        return (math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0)
    return (math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0]))


def _inertial(mass: float, com: Iterable[float], inertia: Mat3) -> list[str]:
    i = inertia
    return [
        "    <inertial>",
        f'      <origin xyz="{_num(com)}" rpy="0 0 0"/>',
        f'      <mass value="{mass!r}"/>',
        f'      <inertia ixx="{i[0][0]!r}" ixy="{i[0][1]!r}" ixz="{i[0][2]!r}" '
        f'iyy="{i[1][1]!r}" iyz="{i[1][2]!r}" izz="{i[2][2]!r}"/>',
        "    </inertial>",
    ]


def urdf_text(spec: AerialManipulatorSpec) -> str:
    """The URDF of ``spec`` (robot name = ``spec.name``)."""
    quad = spec.quadrotor
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- {spec.name}: written by quadmanip.model.urdf_writer; rotors are not URDF:"
        f" d = {quad.arm_length!r} m, c = {quad.drag_factor!r} -->",
        f'<robot name="{spec.name}">',
        '  <link name="base">',
        *_inertial(quad.mass, (0.0, 0.0, 0.0), quad.inertia),
        "  </link>",
    ]
    parent = "base"
    for j, link in enumerate(spec.links):
        child = link.name or f"link{j + 1}"
        joint = link.joint
        rpy = rpy_of(joint.rotation) if joint.turned else (0.0, 0.0, 0.0)
        lines += [
            f'  <link name="{child}">',
            *_inertial(link.body.mass, link.body.com, link.body.inertia),
            "  </link>",
            f'  <joint name="{link.joint_name or f"joint{j + 1}"}" type="revolute">',
            f'    <origin xyz="{_num(joint.origin)}" rpy="{_num(rpy)}"/>',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <axis xyz="{_num(joint.axis)}"/>',
            '    <limit effort="1000" lower="-1e9" upper="1e9" velocity="1000"/>',
            "  </joint>",
        ]
        parent = child
    if spec.component is not None:
        comp = spec.component
        lines += [
            '  <link name="component">',
            *_inertial(comp.mass, comp.com, comp.inertia),
            "  </link>",
            '  <joint name="grasp" type="fixed">',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>',
            f'    <parent link="{parent}"/>',
            '    <child link="component"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
