"""Gains for a physically consistent robot, chosen from its inertias (issue 4).

The paper's gains (Sec. 5.1) were set for its impossible quadrotor (inertia ~50× a real
1 kg airframe, errata 4) and make the arm loop's time constant ~50 µs (errata 16): the
closed loop is stiff and a sampled controller needs > 20 kHz. On a real robot the same
*laws* are fine; only the gains must follow the inertias.

The rule (:func:`bandwidth_gains`): the sliding dynamics of the attitude and arm loops
are M22 ṡ_φ = −K_φ s_φ and M33 ṡ_α = −K¹_α s_α (Theorems 4.3-4.4, with the cancelled
terms gone), so K = ω_s · diag(M(q_hover)) block by block gives every sliding mode the
rate ω_s at hover (the arm hanging, where link 1's axial inertia is smallest, so ω_s
is the fastest it ever gets). The references' rates Λ_φ, Λ_α are set below ω_s, and
ω_s below a tenth of the control rate: at 1 kHz with ω_s = 50 1/s, T·rate = 0.05
against the zero-order hold's stability limit 2
(``sim.fast.build.check_control_rate_fast``), and the continuous closed loop's fastest
eigenvalue is ~50 1/s, not ~2·10⁴, so it is not stiff. K²_α = 0: the K²_α coupling of
(78) needs K¹_α − λ_max(A) K²_α > 0, which a k-nearest graph with up to ~2k neighbours
makes tight; 0 always satisfies it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from quadmanip.model.spec import AerialManipulatorSpec


@dataclass(frozen=True)
class TunedGains:
    """Diagonal gains of (76)-(78) (the fields of the scenario's [gains] table)."""

    k_p: tuple[float, float, float]
    k_phi: tuple[float, float, float]
    lambda_phi: tuple[float, float, float]
    k_alpha1: tuple[float, ...]
    k_alpha2: tuple[float, ...]
    lambda_alpha: tuple[float, ...]

    def as_table(self) -> dict[str, list[float]]:
        return {
            name: list(getattr(self, name))
            for name in ("k_p", "k_phi", "lambda_phi", "k_alpha1", "k_alpha2", "lambda_alpha")
        }


def hover_mass_matrix(spec: AerialManipulatorSpec) -> np.ndarray:
    """M at q = 0 (level, yaw 0, arm hanging), from the symbolic model (no compilation)."""
    from quadmanip.model.symbolic import build_symbolic_model

    sym = build_symbolic_model(spec)
    fun = ca.Function("mass", [sym.q], [sym.mass_matrix])
    return np.array(fun(np.zeros(spec.n_dof)))


def _round(values: np.ndarray, digits: int = 3) -> tuple[float, ...]:
    return tuple(float(f"{v:.{digits}g}") for v in values)


def bandwidth_gains(
    spec: AerialManipulatorSpec,
    sliding_rate: float = 50.0,
    lambda_phi: float = 10.0,
    lambda_alpha: float = 5.0,
    k_p: float = 1.0,
) -> TunedGains:
    """K_φ = ω_s diag(M22), K¹_α = ω_s diag(M33) at hover (3 significant digits)."""
    mass = hover_mass_matrix(spec)
    p = spec.n_joints
    k_phi = sliding_rate * np.diag(mass)[3:6]
    k_alpha1 = sliding_rate * np.diag(mass)[6:]
    return TunedGains(
        k_p=(k_p, k_p, k_p),
        k_phi=_round(k_phi),  # type: ignore[arg-type]
        lambda_phi=(lambda_phi, lambda_phi, lambda_phi),
        k_alpha1=_round(k_alpha1),
        k_alpha2=tuple(0.0 for _ in range(p)),
        lambda_alpha=tuple(lambda_alpha for _ in range(p)),
    )
