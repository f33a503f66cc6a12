"""The per-agent law protocol (quadmanip.control.laws): no compiler needed.

The laws are CasADi expressions; here they are built and evaluated in CasADi's virtual
machine. Their agreement with the numpy oracle (tests/oracle/) on whole runs is
tests/integration/test_laws.py's, per kernel call tests/oracle/test_oracle_properties.py's.
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

from oracle.scheme import DistributedController
from quadmanip import registry
from quadmanip.control.laws import AgentLaw, AgentSymbols, BaseLaw, LawOutput, make_law
from quadmanip.control.laws.protocol import COMMON_PARAMETERS, Parameter
from quadmanip.model.presets import paper_spec
from quadmanip.registry import PluginError
from quadmanip.sim.fast import symbolic


def test_the_built_in_laws_are_registered_agent_laws() -> None:
    assert {"simplified", "full"} <= set(registry.names("law"))
    for name, memory in [("simplified", 0), ("full", 8)]:
        law = make_law(name)
        assert isinstance(law, AgentLaw) and law.memory_size(8) == memory


def test_an_unknown_law_is_one_line_with_the_choices() -> None:
    with pytest.raises(PluginError) as info:
        make_law("nothing")
    message = str(info.value)  # plugins loaded by other tests may add names between
    assert "\n" not in message and "full, " in message and "simplified" in message


class _Hover(BaseLaw):
    """u = G: gravity compensation only (not registered: passed to the kernel directly)."""

    def __init__(self, u_size: int | None = None, memory: int = 0) -> None:
        self.u_size, self.memory = u_size, memory

    def memory_size(self, n_dof: int) -> int:
        return self.memory

    def build(self, me: AgentSymbols) -> LawOutput:
        u = me.terms.gravity if self.u_size is None else ca.SX.zeros(self.u_size)
        return LawOutput(u=u, euler_desired=ca.SX.zeros(3))


def test_a_law_is_composed_with_allocation_and_plant() -> None:
    """u = G holds a robot at rest: q̈ = 0, the rotors carrying its weight."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = paper_spec()
    rhs, _, _ = symbolic.continuous_functions(spec, filtered=False, law=_Hover())
    k = spec.n_dof
    x = np.zeros(2 * k)
    x[2], x[6:k] = 5.0, [0.3, -0.4]
    par = symbolic.parameter_vector(
        spec.n_joints,
        _Hover(),
        k_p=1.0,
        k_phi=1.0,
        lambda_phi=1.0,
        k_alpha1=1.0,
        lambda_alpha=1.0,
        feedforward=0.0,
        rate_on=0.0,
        memory_time=0.05,
        period=0.0,
        thrust_low=-np.inf,
        thrust_high=np.inf,
        torque_limit=np.inf,
    )
    out = rhs(x=x, w=np.zeros(3 + spec.n_joints), ref=np.zeros(2 * spec.n_joints), par=par)
    assert np.abs(np.asarray(out["xdot"])[k:]).max() < 1e-12
    weight = float(np.asarray(out["u"])[2, 0])  # G's z row: the whole robot's weight
    assert weight > 0.0 and np.asarray(out["thrust"]).sum() == pytest.approx(weight, rel=1e-12)


@pytest.mark.parametrize(
    "law,needle",
    [
        (_Hover(u_size=3), "LawOutput.u must be an SX column of 8 entries"),
        (_Hover(memory=2), "LawOutput.memory_rate must be an SX column of 2 entries, got None"),
    ],
)
def test_a_malformed_law_is_named_in_one_line(law: BaseLaw, needle: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = paper_spec()
    with pytest.raises(PluginError) as info:
        symbolic.closed_loop_symbols(spec, law=law)
    message = str(info.value)
    assert "\n" not in message and needle in message and "_Hover" in message


def test_a_law_parameter_may_not_shadow_a_common_one() -> None:
    class Shadow(_Hover):
        parameters = {"k_p": Parameter(size=3)}

    with pytest.raises(PluginError, match="'k_p' is a common one"):
        symbolic.parameter_size(2, Shadow())
    assert [name for name, _ in COMMON_PARAMETERS][:3] == ["k_p", "k_phi", "lambda_phi"]


def test_the_full_law_is_the_numpy_full_law() -> None:
    """The sampled full-law kernel (in CasADi's VM) against DistributedController(law="full")
    with q̈ = (q̇ − m)/T, at random states."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = paper_spec(component=True)
        from quadmanip.model import AerialManipulator

        robot = AerialManipulator(spec)
    from quadmanip.control.data import Gains
    from quadmanip.control.references import JointReference, SoftStart

    control, _, _ = symbolic.sampled_functions(spec, "full")
    k, p, period, tau = spec.n_dof, spec.n_joints, 1e-3, 0.05
    gains = Gains(
        k_p=np.array([5.0, 4.0, 3.0]),
        k_phi=np.array([10.0, 9.0, 8.0]),
        lambda_phi=np.array([20.0, 19.0, 18.0]),
        k_alpha1=np.array([5.0, 4.0]),
        k_alpha2=np.zeros(2),
        lambda_alpha=np.array([10.0, 9.0]),
    )
    target = np.array([[0.2, -0.1]])
    numpy_law = DistributedController(
        gains=gains,
        position_laplacian=np.zeros((1, 1)),
        velocity_laplacian=np.zeros((1, 1)),
        arm_adjacency=np.zeros((1, 1)),
        offsets=np.zeros((1, 3)),
        avoidance=None,
        joint_reference=JointReference(initial=np.zeros((1, p)), target=target, switch_time=0.0),
        soft_start=SoftStart(0.0),
        law="full",
        attitude_feedforward=True,
    )
    par = symbolic.parameter_vector(
        p,
        "full",
        k_p=gains.k_p,
        k_phi=gains.k_phi,
        lambda_phi=gains.lambda_phi,
        k_alpha1=gains.k_alpha1,
        lambda_alpha=gains.lambda_alpha,
        feedforward=1.0,
        rate_on=1.0,
        memory_time=tau,
        period=period,
        thrust_low=-np.inf,
        thrust_high=np.inf,
        torque_limit=np.inf,
    )
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.normal(0.0, 0.3, (1, k))
        q[0, 2] += 5.0
        qd, m, z = (
            rng.normal(0.0, 0.5, (1, k)),
            rng.normal(0.0, 0.5, (1, k)),
            rng.normal(0.0, 0.1, (1, 3)),
        )
        ref = np.concatenate([target, np.zeros((1, p))], axis=1)
        got = control(q=q[0], qd=qd[0], w=np.zeros(3 + p), z=z[0], ref=ref[0], par=par, m=m[0])
        want = numpy_law(0.0, q, qd, robot.dynamics_terms(q, qd), z, tau, acc=(qd - m) / period)
        u = np.asarray(got["u"]).ravel()
        assert np.abs(u - want.u[0]).max() <= 1e-11 * np.abs(want.u).max()
        np.testing.assert_allclose(
            np.asarray(got["euler_d"]).ravel(), want.euler_desired[0], rtol=1e-12, atol=1e-14
        )
        np.testing.assert_array_equal(np.asarray(got["memory_next"]).ravel(), qd[0])
