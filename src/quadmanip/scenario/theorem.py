"""Theorem 4.4's gain condition on the scenario's actual arm-coupling graph.

The arm law (78) couples each agent to its neighbours in the position graph A, with 0/1
weights (:func:`quadmanip.control.manipulator.arm_torque`), and the closed loop
M33 ṡ + C33 s + (K¹ I − K² A) s = 0 is stable when K¹_α − λ_max(A)·K²_α > 0 per joint.
The paper's ring has λ_max = 2 (its K¹ − 2K² > 0); a 3-nearest graph of 20 agents has
λ_max ≈ 5, so gains that are fine on the ring break the theorem there.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from quadmanip.errors import TheoremConditionWarning

#: From this many agents λ_max of a graph without a closed form comes from a sparse
#: eigensolver.
_SPARSE_MIN = 256


def arm_lambda_max(scn: Any) -> float:
    """λ_max of the 0/1 adjacency of the position graph A (the arm's coupling graph)."""
    cfg, n = scn.graph, scn.n_agents
    if n < 2:
        return 0.0
    closed = {  # the spectra of the regular topologies, in closed form
        "ring": 2.0 if n > 2 else 1.0,
        "complete": float(n - 1),
        "star": math.sqrt(n - 1),
        "path": 2.0 * math.cos(math.pi / (n + 1)),
    }
    if cfg.topology in closed:
        return closed[cfg.topology]
    from quadmanip.control.topology import adjacency_of, from_settings

    positions = np.array([a.position for a in scn.agents], dtype=float)
    adjacency = adjacency_of(from_settings(cfg), positions, cfg.topology)
    pattern = (adjacency > 0).astype(float)
    if getattr(cfg, "directed", False):  # the largest real part; the row sums bound it
        if n <= _SPARSE_MIN:
            return float(np.max(np.linalg.eigvals(pattern.toarray()).real))
        return float(pattern.sum(axis=1).max())
    if n <= _SPARSE_MIN:
        return float(np.max(np.linalg.eigvalsh(pattern.toarray())))
    import scipy.sparse.linalg as sla

    try:
        return float(sla.eigsh(pattern, k=1, which="LA", return_eigenvectors=False)[0])
    except sla.ArpackNoConvergence:  # the largest degree bounds λ_max from above
        return float(pattern.sum(axis=1).max())


def check_theorem_gains(scn: Any, gains: Any) -> None:
    """Warn (TheoremConditionWarning) for each joint with K¹_α − λ_max(A)·K²_α ≤ 0."""
    k1 = np.asarray(gains.k_alpha1, dtype=float)
    k2 = np.asarray(gains.k_alpha2, dtype=float)
    if not np.any(k2 > 0.0):
        return  # no coupling: K¹_α > 0 is all the theorem asks
    lam = arm_lambda_max(scn)
    margin = k1 - lam * k2
    bad = [int(j) for j in np.flatnonzero(margin <= 0.0)]
    if not bad:
        return
    cfg = scn.graph
    graph = f"{cfg.topology}" + (f" (k = {cfg.k})" if cfg.topology == "k_nearest" else "")
    parts = [
        f"joint {j} has K¹_α − λ_max·K²_α = {k1[j]:g} − {lam:.4g}·{k2[j]:g} = {margin[j]:.4g} ≤ 0"
        for j in bad
    ]
    fixes = [f"k_alpha1[{j}] > {lam * k2[j]:.4g} or k_alpha2[{j}] < {k1[j] / lam:.4g}" for j in bad]
    warnings.warn(
        f"gains.k_alpha1/k_alpha2: {'; '.join(parts)}, breaking Theorem 4.4's condition "
        f"K¹_α − λ_max(A)·K²_α > 0 on the arm-coupling graph (graph A, {graph} of "
        f"{scn.n_agents} agents, 0/1 weights: λ_max(A) = {lam:.4g}; the paper's ring has 2, "
        "its K¹_α − 2K²_α > 0, printed 'K¹ = 2K²', errata 11); give "
        f"{' and '.join(fixes)}; the run goes ahead without the theorem's guarantee",
        TheoremConditionWarning,
        stacklevel=3,
    )
