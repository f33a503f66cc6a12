"""The sampled loop of a small team in one C call: its CasADi pieces and its C driver.

A sampled run's Python loop (:func:`quadmanip.sim.fast.run.run_sampled_fast`) pays a fixed
cost per control period (~80 µs) that dominates teams of a few agents. For small teams
the sampled library also holds ``quadmanip_team_loop``, a C function that runs many
control periods per call: per period the cheap event checks, the messages
w = s(t)(W_pos x + c_pos) + W_rest x + c_rest(t) (the linear part of
:mod:`.messages`, its matrices built there by ``linear_blocks``), the avoidance over all
pairs (eq. 44) with the potential's coefficient c(d²) of eq. (43) generated from
:func:`quadmanip.control.avoidance.coefficient_and_slope` (the one implementation, here
over CasADi's ``if_else``), the law (``cl_control``), the φ_d filter (``cl_filter``, from
:func:`euler_filter_step`, which the Python loop calls too) and the plant's RK4 sub-steps
(``cl_plant_step``). Nothing of a law, a coupling or the model is written in the driver's
C: it sums what the generated functions and the numpy matrices give it.

The driver returns early, before a period's controller runs, when one of the cheap checks
that the Python loop makes fires (state beyond the divergence bound, roll or pitch at the
flip angle, two agents within r): Python then runs that period itself and
:class:`quadmanip.sim.monitor.Monitor` decides and words the event, at the same sample.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca

from quadmanip.control.avoidance import coefficient_and_slope

__all__ = [
    "CASADI_OPS",
    "LOOP_SYMBOL",
    "euler_filter_step",
    "loop_functions",
    "team_loop_source",
]

#: The array namespace of :func:`coefficient_and_slope` for CasADi SX.
CASADI_OPS = SimpleNamespace(where=ca.if_else, logical_and=ca.logic_and)
#: The C driver's exported name.
LOOP_SYMBOL = "quadmanip_team_loop"
#: The cl_control outputs, in order (symbolic.sampled_functions).
THRUST, THRUST_RAW, TORQUE, TORQUE_RAW, EULER_D, U, MEMORY_NEXT = range(7)


def euler_filter_step(z: Any, euler_desired: Any, blend: Any) -> Any:
    """One control period of the φ_d filter φ̇_d = (φ_d − z)/τ, discretised exactly:
    z ← z + (1 − e^(−T/τ))(φ_d − z) (``blend`` = 1 − e^(−T/τ)); numpy arrays or SX."""
    return z + blend * (euler_desired - z)


def loop_functions() -> list[ca.Function]:
    """cl_filter(z, φ_d, blend) -> z_next and cl_pair_coef(d², R², r²) -> c of eq. (43)."""
    z, e, blend = ca.SX.sym("z", 3), ca.SX.sym("e", 3), ca.SX.sym("blend")
    d2, big, small = ca.SX.sym("d2"), ca.SX.sym("R2"), ca.SX.sym("r2")
    coef = coefficient_and_slope(d2, big, small, ops=CASADI_OPS)[0]
    opts = {"cse": True}
    return [
        ca.Function(
            "cl_filter",
            [z, e, blend],
            [euler_filter_step(z, e, blend)],
            ["z", "e", "blend"],
            ["z_next"],
            opts,
        ),
        ca.Function("cl_pair_coef", [d2, big, small], [coef], ["d2", "R2", "r2"], ["c"], opts),
    ]


def _work(funs: list[ca.Function]) -> tuple[int, int, int, int]:
    return (
        max(max(f.sz_arg() for f in funs), 8),
        max(max(f.sz_res() for f in funs), 8),
        max(f.sz_iw() for f in funs) + 1,
        max(f.sz_w() for f in funs) + 1,
    )


def team_loop_source(functions: dict[str, ca.Function]) -> str:
    """C of ``quadmanip_team_loop`` for a sampled library's functions ("" if it has not all
    of cl_control, cl_plant_step, cl_filter and cl_pair_coef)."""
    need = ("cl_control", "cl_plant_step", "cl_filter", "cl_pair_coef")
    if not all(name in functions for name in need):
        return ""
    control, plant = functions["cl_control"], functions["cl_plant_step"]
    k = control.nnz_in(0)
    nx, m, nref = 2 * k, control.nnz_in(2), control.nnz_in(4)
    mem = control.nnz_in(6) if control.n_in() > 6 else 0
    offsets = [0]
    for o in range(control.n_out()):
        offsets.append(offsets[-1] + control.nnz_out(o))
    cw = offsets[-1]
    n_arg, n_res, n_iw, n_w = _work([functions[name] for name in need])
    res_lines = "\n".join(f"      res[{o}] = out + {offsets[o]};" for o in range(control.n_out()))
    memory_copy = (
        f"      for (int i = 0; i < {mem}; ++i)\n"
        f"        mem[a * {mem} + i] = out[{offsets[MEMORY_NEXT]} + i];"
        if mem
        else ""
    )
    return f"""
/* quadmanip: the sampled loop of a small team (sim/fast/loopkernel.py). */
#include <math.h>
#pragma GCC push_options
#pragma GCC optimize ("fp-contract=off")
CASADI_SYMBOL_EXPORT int {LOOP_SYMBOL}(
    long long n, double* x, double* z, double* mem,
    long long k0, long long k1, long long last,
    const double* scale, long long scale_stride,
    const double* ref, long long ref_stride,
    const double* c_rest, long long c_rest_stride, const double* c_pos,
    const long long* wp_ptr, const long long* wp_idx, const double* wp_val,
    const long long* wr_ptr, const long long* wr_idx, const double* wr_val,
    const double* par, long long rate_on, double blend,
    long long avoid, double big_r2, double small_r2,
    double h, long long sub, double bound, double flip, double safe2,
    double* ctl_log, double* x_log, double* min_d2, long long* reached, long long* steps) {{
  const casadi_real* arg[{n_arg}];
  casadi_real* res[{n_res}];
  casadi_int iw[{n_iw}];
  casadi_real work[{n_w}];
  const long long nm = n * {m};
  double w[nm > 0 ? nm : 1];
  double g[n * 3];
  double ctl[n * {cw} > 0 ? n * {cw} : 1];
  double buf[2][{nx}];
  double zeros[3] = {{0.0, 0.0, 0.0}};
  double znext[3];
  double coef;
  *steps = 0;
  for (long long k = k0; k <= k1; ++k) {{
    const long long ik = k - k0;
    *reached = k;
    /* the cheap checks of run.py's _maybe_event: Python re-runs this period if one fires */
    for (long long i = 0; i < n * {nx}; ++i)
      if (!(fabs(x[i]) <= bound)) return 1;
    for (long long a = 0; a < n; ++a)
      if (fabs(x[a * {nx} + 3]) >= flip || fabs(x[a * {nx} + 4]) >= flip) return 1;
    double dmin = INFINITY;
    for (long long i = 0; i < n; ++i)
      for (long long j = i + 1; j < n; ++j) {{
        const double* pi = x + i * {nx};
        const double* pj = x + j * {nx};
        double dx = pi[0] - pj[0], dy = pi[1] - pj[1], dz = pi[2] - pj[2];
        double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 < dmin) dmin = d2;
      }}
    if (n > 1 && dmin <= safe2) return 1;
    if (n > 1 && dmin < *min_d2) *min_d2 = dmin;
    /* the messages' linear part, from the numpy matrices (messages.linear_blocks) */
    const double s = scale[ik * scale_stride];
    const double* cr = c_rest + ik * c_rest_stride;
    for (long long r = 0; r < nm; ++r) {{
      double acc = c_pos[r];
      for (long long q = wp_ptr[r]; q < wp_ptr[r + 1]; ++q) acc += wp_val[q] * x[wp_idx[q]];
      double rest = cr[r];
      for (long long q = wr_ptr[r]; q < wr_ptr[r + 1]; ++q) rest += wr_val[q] * x[wr_idx[q]];
      w[r] = s * acc + rest;
    }}
    /* avoidance over all pairs: +c d on i, -c d on j (eq. 44); w subtracts it (45) */
    if (avoid && n > 1 && dmin < big_r2) {{
      for (long long i = 0; i < n * 3; ++i) g[i] = 0.0;
      for (long long i = 0; i < n; ++i)
        for (long long j = i + 1; j < n; ++j) {{
          const double* pi = x + i * {nx};
          const double* pj = x + j * {nx};
          double d[3] = {{pi[0] - pj[0], pi[1] - pj[1], pi[2] - pj[2]}};
          double d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
          arg[0] = &d2; arg[1] = &big_r2; arg[2] = &small_r2; res[0] = &coef;
          if (cl_pair_coef(arg, res, iw, work, 0)) return -2;
          for (int c = 0; c < 3; ++c) {{
            g[i * 3 + c] += coef * d[c];
            g[j * 3 + c] -= coef * d[c];
          }}
        }}
      for (long long a = 0; a < n; ++a)
        for (int c = 0; c < 3; ++c) w[a * {m} + c] -= g[a * 3 + c];
    }}
    /* the law, its memory and the φ_d filter, agent by agent */
    for (long long a = 0; a < n; ++a) {{
      double* out = ctl + a * {cw};
      arg[0] = x + a * {nx}; arg[1] = x + a * {nx} + {k}; arg[2] = w + a * {m};
      arg[3] = rate_on ? z + a * 3 : zeros; arg[4] = ref + ik * ref_stride + a * {nref};
      arg[5] = par; arg[6] = {"mem + a * " + str(mem) if mem else "0"};
{res_lines}
      if (cl_control(arg, res, iw, work, 0)) return -1;
{memory_copy}
      if (rate_on) {{
        arg[0] = z + a * 3; arg[1] = out + {offsets[EULER_D]}; arg[2] = &blend; res[0] = znext;
        if (cl_filter(arg, res, iw, work, 0)) return -3;
        for (int i = 0; i < 3; ++i) z[a * 3 + i] = znext[i];
      }}
    }}
    if (k == k1) {{
      for (long long i = 0; i < n * {cw}; ++i) ctl_log[i] = ctl[i];
      for (long long i = 0; i < n * {nx}; ++i) x_log[i] = x[i];
    }}
    if (k == last) break;
    /* the plant: sub RK4 steps under the held commands (native.batch_rk4's loop) */
    for (long long a = 0; a < n; ++a) {{
      int cur = 0;
      for (int i = 0; i < {nx}; ++i) buf[0][i] = x[a * {nx} + i];
      arg[1] = ctl + a * {cw} + {offsets[THRUST]};
      arg[2] = ctl + a * {cw} + {offsets[TORQUE]};
      arg[3] = &h;
      for (long long step = 0; step < sub; ++step) {{
        arg[0] = buf[cur]; res[0] = buf[1 - cur];
        if ({plant.name()}(arg, res, iw, work, 0)) return -4;
        cur = 1 - cur;
      }}
      for (int i = 0; i < {nx}; ++i) x[a * {nx} + i] = buf[cur][i];
    }}
    *steps += 1;
  }}
  return 0;
}}
#pragma GCC pop_options
"""
