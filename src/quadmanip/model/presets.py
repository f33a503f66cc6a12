"""Ready-made robots: the paper's Table 1 robot and others built from the same parts."""

from __future__ import annotations

import math

from quadmanip.errors import ModelError
from quadmanip.model.spec import (
    AerialManipulatorSpec,
    Joint,
    Link,
    Mat3,
    Quadrotor,
    RigidBody,
    solid_cylinder,
    thin_square_plate,
)

GRAVITY = 9.81
LINK_RADIUS = 0.03  # Table 1 gives link 1's radius; link 2's is lost in the text (errata 5)


def diagonal(a: float, b: float, c: float) -> Mat3:
    """A diagonal inertia tensor."""
    return ((a, 0.0, 0.0), (0.0, b, 0.0), (0.0, 0.0, c))


def paper_arm() -> tuple[Link, ...]:
    """The 2-joint arm of Sec. 5 / Table 1, as eqs. (74)-(75) describe it (errata 5).

    Link 1 hangs from the quadrotor's centre of mass along -z_b and turns about z_b by α1.
    Link 2 is jointed at -0.3 z_b about [sin α1, -cos α1, 0] (link 1's -y axis), so its
    direction is u = [cos α1 sin α2, sin α1 sin α2, -cos α2].
    """
    link1 = Link(
        joint=Joint(axis=(0.0, 0.0, 1.0), origin=(0.0, 0.0, 0.0)),
        body=solid_cylinder(0.3, 0.3, LINK_RADIUS, com=(0.0, 0.0, -0.15)),
        length=0.3,
        name="link1",
    )
    link2 = Link(
        joint=Joint(axis=(0.0, -1.0, 0.0), origin=(0.0, 0.0, -0.3)),
        body=solid_cylinder(0.3, 0.5, LINK_RADIUS, com=(0.0, 0.0, -0.25)),
        length=0.5,
        name="link2",
    )
    return (link1, link2)


def paper_component() -> RigidBody:
    """Example 2's part: 0.5 kg thin square plate, 1 m diagonal, centred at link 2's end.

    In link 2's frame (z = -u, y = -joint axis) the plate's normal is x, so it lies
    horizontal when α2 = π/2.
    """
    return thin_square_plate(0.5, 1.0 / math.sqrt(2.0), normal_axis=0, com=(0.0, 0.0, -0.5))


def paper_quadrotor() -> Quadrotor:
    """Table 1: 1 kg, inertia diag(1, 1, 2.48) kg·m² (not physical, errata 4), d = 0.4 m.

    The paper gives no drag factor c; 0.05 is our choice (errata 6).
    """
    return Quadrotor(mass=1.0, inertia=diagonal(1.0, 1.0, 2.48), arm_length=0.4, drag_factor=0.05)


def paper_spec(component: bool = False, strict: bool = False) -> AerialManipulatorSpec:
    """The paper's robot; ``strict=True`` turns the impossible-inertia warning into an error."""
    try:
        return AerialManipulatorSpec(
            quadrotor=paper_quadrotor(),
            links=paper_arm(),
            component=paper_component() if component else None,
            gravity=GRAVITY,
            name="paper+component" if component else "paper",
            physical_inertia="error" if strict else "warn",
        )
    except ModelError as exc:
        if not strict or "inertia" not in str(exc):
            raise
        raise ModelError(
            f"{exc}; use AerialManipulator.physical() for a real airframe, or strict=False "
            "to reproduce the paper"
        ) from None


def physical_quadrotor() -> Quadrotor:
    """A real 1 kg airframe with 0.4 m arms: about 0.02 kg·m² in roll/pitch, 0.04 in yaw.

    Four 60 g motors at 0.4 m give 4·0.06·0.4²/2 ≈ 0.019 kg·m² about x and y, a central
    hub adds a little; Izz ≈ Ixx + Iyy as for any flat frame. Rotors 0..10 N each.
    """
    return Quadrotor(
        mass=1.0,
        inertia=diagonal(0.02, 0.02, 0.039),
        arm_length=0.4,
        drag_factor=0.05,
        thrust_min=0.0,
        thrust_max=10.0,
    )


def physical_spec(component: bool = False) -> AerialManipulatorSpec:
    """The paper's arm (and component) on a physically consistent quadrotor."""
    return AerialManipulatorSpec(
        quadrotor=physical_quadrotor(),
        links=paper_arm(),
        component=paper_component() if component else None,
        gravity=GRAVITY,
        name="physical+component" if component else "physical",
        physical_inertia="error",
    )


def three_joint_spec(component: bool = False) -> AerialManipulatorSpec:
    """A 3-joint arm of our own (yaw, pitch, then a tilted wrist) for generality checks."""
    links = (
        Link(
            Joint(axis=(0.0, 0.0, 1.0), origin=(0.02, -0.01, -0.05)),
            solid_cylinder(0.25, 0.2, 0.025, com=(0.0, 0.0, -0.1)),
            length=0.2,
            name="link1",
        ),
        Link(
            Joint(axis=(0.0, 1.0, 0.0), origin=(0.0, 0.0, -0.2)),
            RigidBody(
                0.2,
                (0.01, 0.0, -0.15),
                ((0.0016, 0.0001, 0.0), (0.0001, 0.0015, 0.0002), (0.0, 0.0002, 0.0004)),
            ),
            length=0.3,
            name="link2",
        ),
        Link(
            Joint(axis=(1.0, 0.2, 0.1), origin=(0.0, 0.0, -0.3)),
            solid_cylinder(0.1, 0.15, 0.02, com=(0.0, 0.0, -0.075)),
            length=0.15,
            name="link3",
        ),
    )
    comp = thin_square_plate(0.2, 0.3, normal_axis=0, com=(0.0, 0.05, -0.18)) if component else None
    return AerialManipulatorSpec(
        quadrotor=physical_quadrotor(),
        links=links,
        component=comp,
        gravity=GRAVITY,
        name="three-joint+component" if component else "three-joint",
    )
