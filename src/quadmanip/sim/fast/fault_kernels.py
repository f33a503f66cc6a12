"""The compiled kernels the fault stages add (:mod:`quadmanip.sim.fast.faults`): the wind's
(body centres, drag, the plant with drag) and the bodies' centre-of-mass velocities."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.fast import native, symbolic
from quadmanip.sim.fast.vm import load_library

__all__ = ["motion_library", "wind_library"]


@lru_cache(maxsize=8)
def wind_library(spec: AerialManipulatorSpec, vm: bool = False) -> native.NativeLibrary:
    """The compiled (cl_coms, cl_drag, cl_plant_wind) kernels of :func:`symbolic.wind_functions`."""

    def build() -> tuple[list[Any], Any]:
        return list(symbolic.wind_functions(spec)), None

    return load_library(build, tag="cl_wind", robot=spec.name, vm=vm)


@lru_cache(maxsize=8)
def motion_library(spec: AerialManipulatorSpec, vm: bool = False) -> native.NativeLibrary:
    """cl_com_velocity(q, q̇) -> the bodies' centre-of-mass velocities J_v,b q̇ (3 nb), for
    a disturbance that reads them (a force passed in the wind's layout)."""

    def build() -> tuple[list[Any], Any]:
        import casadi as ca

        from quadmanip.model.symbolic import symbolic_bodies

        q, qd = ca.SX.sym("q", spec.n_dof), ca.SX.sym("qd", spec.n_dof)
        coms = ca.vertcat(*[b.com for b in symbolic_bodies(spec, q)])
        vel = ca.Function(
            "cl_com_velocity",
            [q, qd],
            [ca.jacobian(coms, q) @ qd],
            ["q", "qd"],
            ["velocity"],
            {"cse": True},
        )
        return [vel], None

    return load_library(build, tag="cl_motion", robot=spec.name, vm=vm)
