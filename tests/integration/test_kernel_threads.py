"""The batch kernels split over threads give the serial results bit for bit (issue 16).

Every compiled batch driver (the continuous loop's rhs and Jacobian, the sampled control
kernel, the plant's RK4 step) runs its loop over agents under OpenMP from a threshold on
(sim/fast/threads.py). Agents are independent, so a threaded call must equal the serial
call of the same library exactly; the small-team C loop (serial C) must still equal the
Python loop. Also: the thread count's sources, the serial fallback, a fork after a
threaded call.
"""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import warnings

import casadi as ca
import numpy as np
import pytest

import quadmanip
from quadmanip.model import compiled
from quadmanip.model.presets import paper_spec
from quadmanip.sim.fast import threads
from quadmanip.sim.fast.native import NativeLibrary, library_digest, library_flags
from quadmanip.sim.fast.team import continuous_library, sampled_library

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="needs a C compiler")

CC = compiled.find_compiler() or "cc"
OPENMP = threads.openmp_requested() and threads.openmp_available(CC)


def _bits(a: np.ndarray) -> np.ndarray:
    """The float64 array's bits (so NaN == NaN and −0.0 != 0.0)."""
    return np.ascontiguousarray(a).view(np.int64)


def _inputs(lib: NativeLibrary, name: str, n: int, rng: np.random.Generator) -> list:
    """Per-agent random inputs, but the last one shared by all agents (stride 0)."""
    sizes = lib[name].nnz_in
    out = [rng.uniform(-1.0, 1.0, (n, s)) for s in sizes[:-1]]
    return [*out, rng.uniform(-1.0, 1.0, sizes[-1])]


def _both(lib: NativeLibrary, call, min_work: int):
    """call() serial, then on two threads from ``min_work`` on; the library reset after."""
    try:
        assert lib.set_threads(1) == 1
        serial = call()
        used = lib.set_threads(2, min_work, adaptive=False)  # threaded, whatever it costs
        threaded = call()
    finally:
        lib.set_threads(threads.thread_count())
    return serial, threaded, used


@pytest.mark.parametrize("kind", ["continuous", "sampled"])
@pytest.mark.parametrize(("n", "min_work"), [(600, threads.PARALLEL_MIN_WORK), (37, 0)])
def test_every_batch_function_is_bitwise_serial(kind: str, n: int, min_work: int) -> None:
    spec = paper_spec()
    lib = continuous_library(spec, True) if kind == "continuous" else sampled_library(spec)
    assert lib.openmp is OPENMP
    names = sorted(lib.functions)
    assert {"cl_rhs_f", "cl_jac_f"} <= set(names) if kind == "continuous" else "cl_control" in names
    for name in names:
        inputs = _inputs(lib, name, n, np.random.default_rng(len(name)))
        serial, threaded, used = _both(lib, lambda i=inputs, f=name: lib[f](n, *i), min_work)
        assert used == (2 if OPENMP else 1)
        for a, b in zip(serial, threaded, strict=True):
            assert a.shape[0] == n
            np.testing.assert_array_equal(_bits(a), _bits(b), err_msg=name)


@pytest.mark.parametrize(("n", "substeps", "min_work"), [(300, 4, 256), (5, 3, 0)])
def test_the_rk4_plant_step_is_bitwise_serial(n: int, substeps: int, min_work: int) -> None:
    spec = paper_spec()
    lib = sampled_library(spec)
    k, rng = spec.n_dof, np.random.default_rng(1)
    x = np.zeros((n, 2 * k))
    x[:, :3] = rng.uniform(-5.0, 5.0, (n, 3))
    x[:, 3:k] = rng.uniform(-0.3, 0.3, (n, k - 3))
    x[:, k:] = rng.uniform(-0.5, 0.5, (n, k))
    thrust = rng.uniform(3.0, 7.0, (n, 4))
    torque = rng.uniform(-0.1, 0.1, (n, k - 6))
    serial, threaded, used = _both(
        lib, lambda: lib.rk4(x, thrust, torque, 1e-3, substeps), min_work
    )
    assert used == (2 if OPENMP else 1)
    assert np.isfinite(serial).all() and not np.array_equal(serial, x)
    np.testing.assert_array_equal(_bits(serial), _bits(threaded))


def _run(name: str, count: int, **options) -> quadmanip.Result:
    """simulate() with every batch call over ``count`` threads, however small."""
    threads.set_threads(count, 0, adaptive=False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return quadmanip.simulate(quadmanip.load_scenario(name, **options))
    finally:
        threads.set_threads()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "options"),
    [
        # continuous: the rhs and the exact Jacobian (LSODA)
        ("example2-smooth", {"overrides": {"duration": 0.05, "output.sample_dt": 0.01}}),
        # sampled, 4 agents: the small-team C loop
        ("example2-smooth", {"overrides": {"duration": 0.2, "control.rate": 250.0}}),
        # sampled, 40 agents: the Python loop over cl_control and batch_rk4
        ("swarm", {"agents": 40, "overrides": {"duration": 0.2, "output.sample_dt": 0.05}}),
    ],
    ids=["continuous", "small-team-loop", "sampled-swarm"],
)
def test_a_run_with_every_call_threaded_is_the_serial_run(name: str, options: dict) -> None:
    serial, threaded = _run(name, 1, **options), _run(name, 2, **options)
    assert serial.status == threaded.status
    assert serial.q.shape[0] > 3
    np.testing.assert_array_equal(_bits(serial.q), _bits(threaded.q))
    np.testing.assert_array_equal(_bits(serial.qd), _bits(threaded.qd))
    np.testing.assert_array_equal(_bits(serial.rotor_thrusts), _bits(threaded.rotor_thrusts))


def test_the_thread_count_comes_from_omp_num_threads_else_the_cores(monkeypatch) -> None:
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert threads.thread_count() == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "5,2")  # nested levels: the first
    assert threads.thread_count() == 5
    for bad in ("0", "two", ""):
        monkeypatch.setenv("OMP_NUM_THREADS", bad)
        assert threads.thread_count() >= 1
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert threads.thread_count() == len(os.sched_getaffinity(0))


def test_openmp_is_on_unless_turned_off_and_in_the_cache_key(monkeypatch) -> None:
    monkeypatch.delenv("QUADMANIP_OPENMP", raising=False)
    assert threads.openmp_requested()
    on = library_flags(CC)
    assert ("-fopenmp" in on) is threads.openmp_available(CC)
    digest = library_digest("int f;", CC)
    monkeypatch.setenv("QUADMANIP_OPENMP", "0")
    assert not threads.openmp_requested()
    assert "-fopenmp" not in library_flags(CC)
    if OPENMP:
        assert library_digest("int f;", CC) != digest


def test_a_compiler_without_openmp_builds_a_serial_library(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("QUADMANIP_CACHE", str(tmp_path))
    monkeypatch.setitem(threads._PROBED, CC, False)  # as if -fopenmp failed to link
    x = ca.SX.sym("x", 2)
    lib = NativeLibrary(lambda: ([ca.Function("twice", [x], [2 * x])], None), tag="t")
    assert not lib.openmp and lib.set_threads(4, 0) == 1
    (out,) = lib["twice"](1000, np.ones((1000, 2)))
    np.testing.assert_array_equal(out, 2.0)


def _child(queue) -> None:
    lib = sampled_library(paper_spec())
    inputs = _inputs(lib, "cl_control", 600, np.random.default_rng(3))
    queue.put((lib.threads, lib["cl_control"](600, *inputs)[0].sum()))


def test_a_forked_child_runs_serially_after_the_parent_ran_threads() -> None:
    lib = sampled_library(paper_spec())
    inputs = _inputs(lib, "cl_control", 600, np.random.default_rng(3))
    lib.set_threads(2, 0)
    try:
        expected = lib["cl_control"](600, *inputs)[0].sum()  # the parent's thread pool is up
        ctx = multiprocessing.get_context("fork")
        queue = ctx.Queue()
        child = ctx.Process(target=_child, args=(queue,))
        child.start()
        child.join(timeout=30)
        alive = child.is_alive()
        if alive:
            child.kill()
        assert not alive, "the forked child hung in a threaded kernel"
        assert child.exitcode == 0
        threads_in_child, value = queue.get(timeout=5)
        assert threads_in_child == 1  # serial: GNU OpenMP's pool is not forked
        np.testing.assert_array_equal(value, expected)
    finally:
        lib.set_threads(threads.thread_count())


#: In a fresh process: load a library, then print the environment's OMP_WAIT_POLICY and
#: what GNU OpenMP's runtime reports as its wait policy (omp_display_env, to stderr).
WAIT_SCRIPT = """
import ctypes, os, sys, warnings
warnings.simplefilter("ignore")
from quadmanip.model.presets import paper_spec
from quadmanip.sim.fast.team import sampled_library
sampled_library(paper_spec())
print(os.environ.get("OMP_WAIT_POLICY"))
sys.stdout.flush()
ctypes.CDLL("libgomp.so.1").omp_display_env(0)
"""


@pytest.mark.skipif(not OPENMP, reason="needs a compiler with OpenMP")
@pytest.mark.parametrize(("given", "policy"), [(None, "PASSIVE"), ("active", "ACTIVE")])
def test_idle_threads_sleep_unless_the_user_says_otherwise(given, policy) -> None:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    out = subprocess.run(
        [sys.executable, "-c", WAIT_SCRIPT], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == str(given)  # the environment as it was
    assert f"OMP_WAIT_POLICY = '{policy}'" in out.stderr
