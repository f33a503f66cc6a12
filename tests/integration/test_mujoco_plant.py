"""MuJoCo as the plant (issue 15, item 3): the MJCF writer, the state map and the loop.

The comparison target: the same sampled controller (1 kHz) on the native plant and on
MuJoCo, both integrated by RK4 at 1e-4 s, give the same positions to 1e-9 m at every
sample for 10 s of ``example2-smooth``; a plant that applies the rotors' torque about the
base (a body-frame torque) as a world-frame one fails that same check.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from quadmanip import cli  # noqa: E402
from quadmanip.model import presets  # noqa: E402
from quadmanip.model.mjcf import (  # noqa: E402
    euler_of_quaternion,
    quaternion_of_euler,
    team_mjcf,
)
from quadmanip.model.rotations import rotation_body  # noqa: E402
from quadmanip.model.rotors import hex_layout  # noqa: E402
from quadmanip.model.spec import Joint  # noqa: E402
from quadmanip.scenario import load_scenario  # noqa: E402
from quadmanip.scenario.build import plant_for, robot_spec, simulate  # noqa: E402
from quadmanip.scenario.schema_plant import PlantConfig  # noqa: E402
from quadmanip.sim import mujoco_plant  # noqa: E402
from quadmanip.sim.controller import CompiledPlant  # noqa: E402
from quadmanip.sim.interface import Command, ControllerMemory, TeamState  # noqa: E402
from quadmanip.sim.mujoco_plant import MujocoPlant  # noqa: E402

#: example2-smooth sampled at 1 kHz, RK4 at 1e-4 s, every control sample logged
COMPARE = {
    "control.rate": 1000.0,
    "solver.dt": 1e-4,
    "output.sample_dt": 1e-3,
    "duration": 10.0,
}


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of (w, x, y, z) by MuJoCo itself."""
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, quat)
    return out.reshape(3, 3)


def test_quaternion_is_the_papers_rotation_and_inverts() -> None:
    rng = np.random.default_rng(3)
    euler = rng.uniform([-1.4, -3.0, -3.0], [1.4, 3.0, 3.0], size=(50, 3))
    quat = quaternion_of_euler(euler)
    for e, q in zip(euler, quat, strict=True):
        np.testing.assert_allclose(quat_matrix(q), rotation_body(e), atol=1e-14)
    np.testing.assert_allclose(euler_of_quaternion(quat), euler, atol=1e-12)
    # a yaw past π stays on the branch of the angles it came from
    wound = euler + np.array([0.0, 0.0, 2.0 * np.pi])
    np.testing.assert_allclose(euler_of_quaternion(quat, near=wound), wound, atol=1e-12)


def random_command(rng: np.random.Generator, n: int, rotors: int, p: int) -> Command:
    z = np.zeros((n, 0))
    return Command(
        thrusts=rng.uniform(0.0, 8.0, (n, rotors)),
        joint_torques=rng.uniform(-0.5, 0.5, (n, p)),
        euler_desired=np.zeros((n, 3)),
        memory_next=ControllerMemory(z, z),
        generalized_force=np.zeros((n, 6 + p)),
        joint_targets=np.zeros((n, p)),
        saturated=np.zeros((n, rotors), bool),
        joint_saturated=np.zeros((n, p), bool),
    )


def turned_spec():
    """The three-joint arm with fixed joint rotations (URDF's rpy) on a tilted hexarotor."""
    import dataclasses

    spec = presets.three_joint_spec(component=True)
    rot = rotation_body(np.array([0.3, -0.2, 0.5]))
    links = tuple(
        dataclasses.replace(link, joint=Joint(link.joint.axis, link.joint.origin, rot))
        for link in spec.links
    )
    quad = dataclasses.replace(spec.quadrotor, rotors=hex_layout(0.3, 0.02, tilt=0.35))
    return dataclasses.replace(spec, links=links, quadrotor=quad, name="turned-hex")


@pytest.mark.parametrize("which", ["paper", "turned-hex"])
def test_one_step_equals_the_compiled_plant(which: str) -> None:
    """Random states and commands: MuJoCo's RK4 step equals the model's compiled one, for
    the paper's robot (impossible inertia written in after compiling) and for tilted rotors
    with turned joints."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = presets.paper_spec(component=True) if which == "paper" else turned_spec()
    n, p, rotors = 3, spec.n_joints, spec.quadrotor.n_rotors
    rng = np.random.default_rng(7)
    native = CompiledPlant(spec, 1e-4)
    engine = MujocoPlant(spec, n, 1e-4)
    if which == "paper":
        assert set(engine.mjcf.inertia_overrides) == {"a0/base", "a1/base", "a2/base"}
        np.testing.assert_array_equal(engine.model.body_inertia[1], [1.0, 1.0, 2.48])
    for _ in range(5):
        q = np.concatenate(
            [rng.normal(size=(n, 3)), rng.uniform(-0.8, 0.8, (n, 3)), rng.normal(size=(n, p))], 1
        )
        state = TeamState(q, rng.normal(scale=0.5, size=(n, 6 + p)))
        command = random_command(rng, n, rotors, p)
        a = native.step(state, command, 1e-3)
        b = engine.step(state, command, 1e-3)
        np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-11)
        np.testing.assert_allclose(b.qd, a.qd, rtol=0, atol=1e-9)


class WorldTorquePlant(MujocoPlant):
    """A deliberately wrong mapping: the rotors' torque about Σ_b, Σ_k F_k (r_k × a_k +
    s_k c_k a_k) (a body-frame torque, Ω's lower rows (35)), applied as a world-frame one
    (``xfrc_applied``); the thrusts act at the base's origin (sites moved there)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        n, r, p = self.n_agents, self.mjcf.n_rotors, self.mjcf.n_joints
        rows = np.array([i * (r + p) + k for i in range(n) for k in range(r)])
        sites = self.model.actuator_trnid[rows, 0]
        arm = self.model.site_pos[sites]
        axis = self.model.actuator_gear[rows, 0:3]
        moment = np.cross(arm, axis) + self.model.actuator_gear[rows, 3:6]
        self._moment = moment.reshape(n, r, 3)
        self.model.actuator_gear[rows, 3:6] = 0.0
        self.model.site_pos[sites] = 0.0
        self._bases = [self.model.body(f"a{i}/base").id for i in range(n)]

    def step(self, state, command, dt, t=0.0):
        torque = np.einsum("nk,nkj->nj", command.thrusts, self._moment)
        self.data.xfrc_applied[self._bases, 3:6] = torque  # world frame: wrong
        return super().step(state, command, dt, t)


def max_position_gap(native, engine) -> float:
    """The largest gap between two runs' positions over every sample and agent (m)."""
    assert native.status == engine.status == "completed"
    np.testing.assert_array_equal(native.time, engine.time)
    return float(np.abs(native.q[:, :, 0:3] - engine.q[:, :, 0:3]).max())


def assert_engines_agree(native, engine, tol: float = 1e-9) -> None:
    gap = max_position_gap(native, engine)
    assert gap <= tol, f"positions differ by {gap:.3g} m"


#: the same, 5 s, every agent starting at 0.8 rad of yaw (so body and world frames differ
#: by more than the few degrees of tilt example2-smooth flies with)
YAWED = {**COMPARE, "duration": 5.0, **{f"agents.{i}.euler": [0.0, 0.0, 0.8] for i in range(4)}}


def native_and_scenario(overrides: dict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("example2-smooth", overrides=overrides)
        return simulate(scenario), scenario


def on_mujoco(scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario.model_copy(update={"plant": PlantConfig(engine="mujoco")}))


@pytest.fixture(scope="module")
def native_run():
    return native_and_scenario(COMPARE)


@pytest.fixture(scope="module")
def native_yawed():
    return native_and_scenario(YAWED)


@pytest.mark.slow
def test_example2_smooth_native_and_mujoco_agree_to_1e_9(native_run) -> None:
    native, scenario = native_run
    assert native.time.size == 10001 and native.extra["plant"] == "native"
    moved = np.abs(native.q[-1, :, 0:3] - native.q[0, :, 0:3]).max()
    assert moved > 0.5  # the team really flies (a formation forms)
    engine = on_mujoco(scenario)
    assert engine.extra["plant"] == "mujoco"
    assert_engines_agree(native, engine)


@pytest.mark.slow
def test_a_yawed_start_agrees_too(native_yawed) -> None:
    native, scenario = native_yawed
    assert_engines_agree(native, on_mujoco(scenario))


@pytest.mark.slow
def test_a_body_torque_applied_in_the_world_frame_is_caught(
    native_run, native_yawed, monkeypatch
) -> None:
    monkeypatch.setattr(mujoco_plant, "MujocoPlant", WorldTorquePlant)
    for native, scenario in (native_run, native_yawed):
        with pytest.raises(AssertionError, match="positions differ"):
            assert_engines_agree(native, on_mujoco(scenario))


def test_plant_for_and_the_loop_refuse_what_mujoco_cannot_run(tmp_path: Path) -> None:
    from quadmanip.errors import QuadmanipInputError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario(
            "example2", overrides={"plant.engine": "mujoco", "control.rate": 500.0}
        )
        assert isinstance(plant_for(scenario), MujocoPlant)
        with pytest.raises(QuadmanipInputError, match="control.rate"):
            load_scenario("example2", overrides={"plant.engine": "mujoco"})
        with pytest.raises(QuadmanipInputError, match="fault stages"):
            load_scenario(
                "example2",
                overrides={
                    "plant.engine": "mujoco",
                    "control.rate": 500.0,
                    "faults.actuators.thrust_max": 20.0,
                },
            )
        with pytest.raises(QuadmanipInputError, match="contacts = true needs"):
            load_scenario("example2", overrides={"plant.contacts": True})


def test_the_small_team_c_loop_gives_way_to_a_plant_of_its_own() -> None:
    from quadmanip.scenario.build import build_fast_team
    from quadmanip.sim.fast import teamloop
    from quadmanip.sim.monitor import Monitor

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario("example2", overrides={"control.rate": 500.0})
        team = build_fast_team(scenario)[0]
        plant = MujocoPlant(robot_spec(scenario), team.n, 1e-3)
    monitor = Monitor(scenario.avoidance.safe_distance, team.n_dof)
    assert teamloop.obstacle(team, monitor) is None
    assert "MujocoPlant" in (teamloop.obstacle(team, monitor, plant) or "")


def test_export_mjcf_writes_refuses_and_compiles(tmp_path: Path, capsys) -> None:
    out = tmp_path / "team.xml"
    assert cli.main(["export-mjcf", "example2", "--out", str(out)]) == 0
    text = out.read_text()
    assert "break the triangle inequality" in text and text.count("<freejoint") == 4
    assert "note: a0/base" in capsys.readouterr().out
    model = mujoco.MjModel.from_xml_path(str(out))  # the placeholder compiles as it is
    assert model.nu == 4 * (4 + 2) and model.nq == 4 * (7 + 2)
    mujoco.mj_resetDataKeyframe(model, mujoco.MjData(model), 0)
    assert cli.main(["export-mjcf", "example2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (
        f"quadmanip: error: {out}: exists; pass --overwrite to replace it, or choose "
        "another file (--out)"
    )
    assert cli.main(["export-mjcf", "example2", "--out", str(out), "--overwrite"]) == 0
    assert cli.main(["export-mjcf", "example2", "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_contacts_give_a_ground_and_colliding_boxes() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = presets.paper_spec(component=True)
    q0 = np.zeros((2, 8))
    q0[1, 0] = 3.0
    q0[:, 2] = 0.55  # the plate hangs 0.8 m below the base: it touches the ground
    team = team_mjcf(spec, q0, contacts=True)
    model = mujoco.MjModel.from_xml_string(team.xml)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    assert data.ncon > 0
    assert 'contact="disable"' not in team.xml and 'name="ground"' in team.xml


def test_the_plant_is_a_plant_and_a_native_run_never_imports_mujoco() -> None:
    import subprocess
    import sys

    from quadmanip.sim.interface import Plant

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert isinstance(MujocoPlant(presets.paper_spec(), 1), Plant)
    code = (
        "import sys, warnings; warnings.simplefilter('ignore'); import quadmanip; "
        "from quadmanip.scenario import load_scenario; "
        "quadmanip.simulate(load_scenario('example1', overrides={'duration': 0.05, "
        "'control.rate': 500.0})); print('mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
