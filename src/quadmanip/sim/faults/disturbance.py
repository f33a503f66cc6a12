"""The disturbance protocol: external forces on the robots' bodies (kind "disturbance").

Each robot is a chain of rigid bodies: the airframe ("quadrotor"), each link of the arm,
the grasped "component". A disturbance answers, at time t, the force F_b on every body of
every agent, world frame, N, acting at the body's centre of mass; the plant adds the
generalised force Σ_b J_v,bᵀ F_b (J_v,b the exact centre-of-mass Jacobian) to eq. (22).
What it may read is :class:`Bodies`: the bodies' names, their drag coefficients k_b
(``[faults.wind.drag]``), and their centres c_b and velocities v_b, (n, nb, 3) each.

Two ways to write one:

* :class:`BodyForce` — write ``force(t, bodies)`` -> (n, nb, 3). The compiled kernels
  take external forces in the wind's layout (the air velocity w_b at each body, and k_b),
  so a force is passed as w_b = v_b + F_b / k̂ with k̂ = 1 N·s/m, which k̂ (w_b − v_b)
  turns back into F_b to round-off; the drag coefficients play no part (the stiff
  solver's Jacobian then holds a damping of k̂ that the force has not: Newton absorbs it).
* :class:`AirFlow` — the air's velocity ``air_velocity(t, points)`` at points (…, 3);
  each body then feels the linear drag F_b = k_b (w(t, c_b) − v_b), computed inside the
  compiled kernel (with its exact Jacobian). ``uniform`` says the air moves the same
  everywhere: ``air_velocity(t, None)`` is then one (3,) vector and a sampled run steps
  the plant in one compiled RK4 call. The built-in "wind" (constant, gusts, Dryden
  turbulence; :mod:`.wind`) is one.

``breakpoints()`` lists the times where the force has a kink (a continuous run's solver
restarts there). A scenario picks one by ``faults.disturbance.kind`` (default "wind", the
``[faults.wind]`` table) with ``faults.disturbance.options``; both paths run it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from quadmanip import registry
from quadmanip.errors import QuadmanipInputError

__all__ = [
    "FORCE_DRAG",
    "GIVEN",
    "AirFlow",
    "Bodies",
    "BodyForce",
    "Disturbance",
    "WindField",
    "checked_force",
    "kernel_wind",
    "make_disturbance",
    "parameters",
]

#: k̂ (N·s/m): the drag coefficient through which a force disturbance reaches the kernels.
FORCE_DRAG = 1.0

Lazy = Callable[[], np.ndarray]


class Bodies:
    """The team's bodies at one instant: what a disturbance may read.

    ``names`` (nb): "quadrotor", the links, "component" (if carried); ``drag`` (nb,) the
    k_b of ``[faults.wind.drag]``, N·s/m; ``n`` agents. ``centres`` and ``velocities``
    (n, nb, 3): c_b (m) and v_b = J_v,b q̇ (m/s), world frame, computed on first use.
    """

    def __init__(
        self, names: tuple[str, ...], drag: np.ndarray, n: int, centres: Lazy, velocities: Lazy
    ) -> None:
        self.names, self.drag, self.n = names, drag, n
        self._lazy = {"centres": centres, "velocities": velocities}
        self._known: dict[str, np.ndarray] = {}

    @property
    def nb(self) -> int:
        return len(self.names)

    def _get(self, what: str) -> np.ndarray:
        value = self._known.get(what)
        if value is None:
            value = np.asarray(self._lazy[what](), dtype=float).reshape(self.n, self.nb, 3)
            self._known[what] = value
        return value

    @property
    def centres(self) -> np.ndarray:
        return self._get("centres")

    @property
    def velocities(self) -> np.ndarray:
        return self._get("velocities")

    def index(self, name: str) -> int:
        """The position of body ``name`` in the bodies' axis."""
        return self.names.index(name)


@runtime_checkable
class Disturbance(Protocol):
    """External forces (registered with ``@register("disturbance", NAME)``)."""

    def breakpoints(self) -> list[float]: ...

    def force(self, t: float, bodies: Bodies) -> np.ndarray: ...


@runtime_checkable
class AirFlow(Protocol):
    """A disturbance given as the air's velocity; the bodies feel k_b (w(t, c_b) − v_b)."""

    uniform: bool

    def breakpoints(self) -> list[float]: ...

    def air_velocity(self, t: float, points: np.ndarray | None) -> np.ndarray: ...

    def force(self, t: float, bodies: Bodies) -> np.ndarray: ...


class BodyForce:
    """Base of a force disturbance: no kinks; subclasses write ``force(t, bodies)``."""

    def breakpoints(self) -> list[float]:
        return []

    def force(self, t: float, bodies: Bodies) -> np.ndarray:
        raise NotImplementedError


class WindField:
    """Base of an air flow: not uniform, no kinks, its drag force from ``air_velocity``;
    subclasses write ``air_velocity(t, points)`` -> (…, 3) at points (…, 3)."""

    uniform: bool = False

    def breakpoints(self) -> list[float]:
        return []

    def air_velocity(self, t: float, points: np.ndarray | None) -> np.ndarray:
        raise NotImplementedError

    def force(self, t: float, bodies: Bodies) -> np.ndarray:
        points = None if self.uniform else bodies.centres
        air = self.air_velocity(t, points)
        return bodies.drag[None, :, None] * (air - bodies.velocities)


def kernel_wind(disturbance: Any, t: float, bodies: Bodies) -> tuple[np.ndarray, np.ndarray]:
    """What the compiled kernels take for ``disturbance`` at t: (w (n, 3 nb), k (nb,)).

    An :class:`AirFlow` gives its air at the centres (one vector if uniform) with the
    bodies' own drag; any other disturbance its force as w_b = v_b + F_b / k̂, k = k̂.
    """
    n, nb = bodies.n, bodies.nb
    if isinstance(disturbance, AirFlow):
        if disturbance.uniform:
            air = np.tile(disturbance.air_velocity(t, None), nb)
            return np.ascontiguousarray(np.broadcast_to(air, (n, 3 * nb))), bodies.drag
        air = disturbance.air_velocity(t, bodies.centres)
        return np.ascontiguousarray(air.reshape(n, 3 * nb)), bodies.drag
    force = checked_force(disturbance, t, bodies)
    wind = bodies.velocities + force / FORCE_DRAG
    return np.ascontiguousarray(wind.reshape(n, 3 * nb)), np.full(nb, FORCE_DRAG)


def checked_force(disturbance: Any, t: float, bodies: Bodies) -> np.ndarray:
    """``disturbance.force(t, bodies)`` as (n, nb, 3) floats, or one line saying why not."""
    shape = (bodies.n, bodies.nb, 3)
    force = np.asarray(disturbance.force(t, bodies), dtype=float)
    try:
        return np.broadcast_to(force, shape)
    except ValueError:
        raise ValueError(
            f"faults.disturbance.kind: force(t, bodies) returned shape {force.shape}; it must "
            f"be (n, nb, 3) = {shape}, one world-frame force per body (N)"
        ) from None


def parameters(name: str) -> dict[str, bool]:
    """The options the disturbance ``name`` takes, each with whether it is required."""
    return registry.parameters("disturbance", name, field="faults.disturbance.kind")


#: What a factory may take besides its options: the faults' seed and the [faults.wind] table.
GIVEN = ("seed", "wind")


def make_disturbance(faults: Any, seed: int) -> Any:
    """The disturbance of a scenario's ``[faults]`` (None when none acts), by name.

    Its factory gets ``seed`` and ``wind`` (the ``[faults.wind]`` table) if it takes them,
    and ``faults.disturbance.options``; a wrong option is one line naming the field.
    """
    if not faults.disturbance_active:
        return None
    cfg = faults.disturbance
    name = cfg.kind
    field = "faults.disturbance"
    params = parameters(name)
    kwargs: dict[str, Any] = {
        key: value for key, value in (("seed", seed), ("wind", faults.wind)) if key in params
    }
    for key, value in cfg.options.items():
        if key in GIVEN or key not in params:
            choices = [p for p in params if p not in GIVEN]
            raise QuadmanipInputError(
                f"{field}.options.{key}: disturbance {name!r} has no option {key!r}; "
                + (f"its options are {', '.join(choices)}" if choices else "it takes none")
            )
        kwargs[key] = value
    for key, required in params.items():
        if required and key not in kwargs:
            raise QuadmanipInputError(f"{field}.options.{key}: required for kind = {name!r}")
    made = registry.construct(
        "disturbance",
        name,
        kwargs,
        field=f"{field}.kind",
        noun="disturbance",
        protocol=Disturbance,
        members=("breakpoints", "force"),
        hint="subclass quadmanip.sim.faults.disturbance.BodyForce or WindField",
    )
    return made
