"""MuJoCo as the plant (issue 15, item 3; docs/mujoco.md): a :class:`~.interface.Plant`.

:class:`MujocoPlant` compiles the team's MJCF (:func:`quadmanip.model.mjcf.team_mjcf`),
writes the true moments of an inertia MuJoCo refuses into ``model.body_inertia`` (errata
4) and, per :meth:`~MujocoPlant.step`, holds the command in ``data.ctrl`` (rotor thrusts
on site motors, joint torques on hinge motors: actuators, as a real airframe's are) for
⌈dt/plant_dt⌉ steps of MuJoCo's own RK4 (``mj_step``). The state goes both ways through
the free joint's map (quaternion ↔ Z-X-Y Euler angles (2), ω_b = Q φ̇ (3)). ``mujoco`` is
imported here only, when a plant is built (the extra ``quadmanip[mujoco]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmanip.errors import ModelError
from quadmanip.model.mjcf import TeamMJCF, euler_of_quaternion, quaternion_of_euler, team_mjcf
from quadmanip.model.rotations import euler_rate_matrix
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.sim.controller import substeps
from quadmanip.sim.interface import Command, TeamState
from quadmanip.sim.layout import EULER, JOINTS, POSITION

__all__ = ["MujocoPlant", "compile_team", "mujoco_module"]


def mujoco_module() -> Any:
    """The ``mujoco`` package, or a one-line error naming the extra that installs it."""
    try:
        import mujoco
    except ImportError:
        raise ModelError(
            "plant.engine = 'mujoco' needs the mujoco package: pip install 'quadmanip[mujoco]'"
        ) from None
    return mujoco


def compile_team(team: TeamMJCF) -> Any:
    """The compiled ``mujoco.MjModel`` of ``team``, with the inertia overrides written in."""
    mujoco = mujoco_module()
    try:
        model = mujoco.MjModel.from_xml_string(team.xml)
    except ValueError as exc:
        raise ModelError(f"MuJoCo refused the team's model: {str(exc).splitlines()[0]}") from None
    for name, moments in team.inertia_overrides.items():
        model.body_inertia[model.body(name).id] = moments
    return model


class MujocoPlant:
    """n agents of ``spec`` in one MuJoCo model, stepped by its RK4 at ``plant_dt`` or less.

    ``q0``: where the model's bodies are written (the exported file's start; the state
    given to :meth:`step` is what counts). ``contacts``: boxes that collide and a ground
    plane (off: MuJoCo's contact stage is disabled, as quadmanip's plant has none).
    """

    engine = "mujoco"  # summary.json's "plant"

    def __init__(
        self,
        spec: AerialManipulatorSpec,
        n_agents: int,
        plant_dt: float = 1e-4,
        q0: np.ndarray | None = None,
        contacts: bool = False,
    ) -> None:
        if not plant_dt > 0.0:
            raise ValueError(f"plant_dt must be > 0, got {plant_dt!r}")
        mujoco = mujoco_module()
        start = np.zeros((n_agents, spec.n_dof)) if q0 is None else np.asarray(q0, dtype=float)
        self.spec = spec
        self.plant_dt = float(plant_dt)
        self.n_agents = int(n_agents)
        self.n_dof = spec.n_dof
        self.mjcf = team_mjcf(spec, start, timestep=self.plant_dt, contacts=contacts)
        self.model = compile_team(self.mjcf)
        self.data = mujoco.MjData(self.model)
        self._step = mujoco.mj_step
        self._forward = mujoco.mj_forward
        self._last: TeamState | None = None
        p = spec.n_joints
        if self.model.nq != n_agents * (7 + p) or self.model.nu != n_agents * (
            self.mjcf.n_rotors + p
        ):
            raise ModelError("the team's MJCF does not have the layout the plant expects")

    def __repr__(self) -> str:
        n, dt = self.n_agents, self.plant_dt
        return f"MujocoPlant({self.spec.name!r}, {n} agents, plant_dt={dt:g})"

    # ------------------------------------------------------------------ the state map
    def set_state(self, state: TeamState) -> None:
        """Write (q, q̇) into ``data``: qpos = [p, quat(φ, θ, ψ), α], qvel = [ṗ, Q φ̇, α̇]."""
        q, qd = state.q, state.qd
        omega = np.einsum("nij,nj->ni", euler_rate_matrix(q[:, EULER]), qd[:, EULER])
        quat = quaternion_of_euler(q[:, EULER])
        self.data.qpos[:] = np.concatenate([q[:, POSITION], quat, q[:, JOINTS]], axis=1).ravel()
        self.data.qvel[:] = np.concatenate([qd[:, POSITION], omega, qd[:, JOINTS]], axis=1).ravel()
        self._last = state

    def state(self, near: np.ndarray | None = None) -> TeamState:
        """(q, q̇) of ``data``: Euler angles of the quaternion (θ, ψ on the branch nearest
        ``near``'s, (n, 3)), φ̇ = Q⁻¹ ω_b."""
        n, p = self.n_agents, self.spec.n_joints
        qpos = self.data.qpos.reshape(n, 7 + p)
        qvel = self.data.qvel.reshape(n, 6 + p)
        quat = qpos[:, 3:7] / np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
        euler = euler_of_quaternion(quat, near=near)
        rates = np.linalg.solve(euler_rate_matrix(euler), qvel[:, 3:6, None])[:, :, 0]
        q = np.concatenate([qpos[:, 0:3], euler, qpos[:, 7:]], axis=1)
        qd = np.concatenate([qvel[:, 0:3], rates, qvel[:, 6:]], axis=1)
        return TeamState(q, qd)

    # ------------------------------------------------------------------ the protocol
    def step(self, state: TeamState, command: Command, dt: float, t: float = 0.0) -> TeamState:
        """The state ``dt`` seconds on: ⌈dt/plant_dt⌉ RK4 steps of ``mj_step`` under the held
        command. MuJoCo's own state carries on when ``state`` is the one the previous call
        returned (no round trip through Euler angles); otherwise ``state`` is written in."""
        if state.n_agents != self.n_agents or state.n_dof != self.n_dof:
            raise ValueError(
                f"state is {state.n_agents} × {state.n_dof}, the plant "
                f"{self.n_agents} × {self.n_dof}"
            )
        count, h = substeps(float(dt), self.plant_dt)
        if self.model.opt.timestep != h:
            self.model.opt.timestep = h
        if state is not self._last:
            self.set_state(state)
        ctrl = np.concatenate([command.thrusts, command.joint_torques], axis=1)
        self.data.ctrl[:] = ctrl.ravel()
        self._step(self.model, self.data, nstep=count)
        out = self.state(near=state.q[:, EULER])
        self._last = out
        return out
