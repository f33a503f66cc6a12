"""A change in model/ rebuilds the fast path's kernels; the same model loads them (issue 10).

The cache key once hashed only the source of sim/fast/symbolic.py and native.py, so a
changed model term loaded the old library. Libraries are now named by a hash of their C,
behind an index keyed on every ``.py`` file of the package (and the spec, compiler, flags,
CasADi, CPU). Here:

* an edit of model/symbolic.py in a copy of the package, run in fresh processes, misses
  the index and builds a new library that computes with the new model; the unchanged
  copy's entry survives across processes and loads without building a function or
  writing C;
* a model function changed in memory (which the index cannot see) with the index cleared
  still writes new C and gets a new library, as an edit would.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import quadmanip
from quadmanip.model import compiled, symbolic
from quadmanip.model.compiled import clear_index
from quadmanip.model.presets import paper_spec
from quadmanip.sim.fast import symbolic as fast_symbolic
from quadmanip.sim.fast.team import sampled_library

pytestmark = pytest.mark.skipif(compiled.find_compiler() is None, reason="needs a C compiler")

#: Run in a fresh process against the package on PYTHONPATH: the sampled loop's library
#: and three RK4 steps. With "hit", building a CasADi function or writing C fails.
SCRIPT = """
import json, sys
import numpy as np
from quadmanip.model import compiled
from quadmanip.model.presets import paper_spec
from quadmanip.sim.fast import native, symbolic
from quadmanip.sim.fast.team import sampled_library

def refuse(*args, **kwargs):
    raise AssertionError("an index hit built CasADi functions or wrote C")

if sys.argv[1] == "hit":
    compiled.generate_c = native.generate_c = symbolic.sampled_functions = refuse
spec = paper_spec()
k = spec.n_dof
x = np.zeros((1, 2 * k)); x[0, 2] = 5.0; x[0, 6:k] = [0.4, -0.3]; x[0, k + 6:] = [0.2, 0.1]
lib = sampled_library(spec)
step = lib.rk4(x, np.full((1, 4), 5.0), np.zeros((1, 2)), 1e-3, 3)
print(json.dumps({"module": compiled.__file__, "library": lib.path.name,
                  "compiled": lib.compiled, "indexed": lib.indexed, "step": step.tolist()}))
"""

#: model/symbolic.py's joint rotation, and the same with a "fixed" joint zero.
JOINT = "    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)\n"
OFFSET_JOINT = "    angle = angle + 0.25\n" + JOINT


def _state(k: int) -> np.ndarray:
    x = np.zeros((1, 2 * k))
    x[0, 2] = 5.0
    x[0, 6:k] = [0.4, -0.3]
    x[0, k + 6 : 2 * k] = [0.2, 0.1]
    return x


def _step(lib, k: int) -> np.ndarray:
    thrust = np.full((1, 4), 5.0)
    return lib.rk4(_state(k), thrust, np.zeros((1, 2)), 1e-3, 3)


def _vm_step(spec, k: int) -> np.ndarray:
    """The same three RK4 steps in CasADi's virtual machine, from freshly built functions."""
    _, step, _ = fast_symbolic.sampled_functions(spec)
    x = _state(k)[0]
    for _ in range(3):
        x = np.asarray(step(x, np.full(4, 5.0), np.zeros(2), 1e-3)).ravel()
    return x


def _fresh_process(src: Path, cache: Path, mode: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "QUADMANIP_CACHE": str(cache)}
    done = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", SCRIPT, mode],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert Path(result["module"]).is_relative_to(src)  # the copy ran, not the checkout
    return result


def test_an_edited_model_source_rebuilds_and_entries_survive_processes(tmp_path) -> None:
    src, cache = tmp_path / "src", tmp_path / "cache"
    package = Path(quadmanip.__file__).parent
    shutil.copytree(package, src / "quadmanip", ignore=shutil.ignore_patterns("__pycache__"))
    model = src / "quadmanip" / "model" / "symbolic.py"
    text = model.read_text()
    assert text.count(JOINT) == 1

    built = _fresh_process(src, cache, "build")
    assert built["compiled"] and not built["indexed"]
    hit = _fresh_process(src, cache, "hit")  # a later process: the entry survived
    assert hit["indexed"] and not hit["compiled"] and hit["library"] == built["library"]
    assert hit["step"] == built["step"]

    model.write_text(text.replace(JOINT, OFFSET_JOINT))  # an edit of a model function
    edited = _fresh_process(src, cache, "build")
    assert edited["compiled"] and not edited["indexed"]
    assert edited["library"] != built["library"]
    assert np.abs(np.subtract(edited["step"], built["step"])).max() > 1e-6

    model.write_text(text)  # the edit undone: its own entry again, still no C written
    undone = _fresh_process(src, cache, "hit")
    assert undone["indexed"] and undone["library"] == built["library"]
    assert len(list(cache.glob("cl_samp_*.so"))) == 2


def test_a_changed_model_term_rebuilds_the_kernels(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("QUADMANIP_CACHE", str(tmp_path))
    spec = paper_spec()
    k = spec.n_dof
    build = sampled_library.__wrapped__  # past the in-process lru_cache, as a new process

    original = build(spec)
    assert original.compiled
    before = _step(original, k)
    np.testing.assert_allclose(before[0], _vm_step(spec, k), rtol=1e-12, atol=1e-12)

    plain = symbolic.sx_axis_angle

    def offset_joints(axis: np.ndarray, angle: ca.SX) -> ca.SX:  # a "fixed" joint zero
        return plain(axis, angle + 0.25)

    monkeypatch.setattr(symbolic, "sx_axis_angle", offset_joints)
    assert build(spec).path == original.path  # the source is unchanged: the index hits
    clear_index()
    changed = build(spec)
    assert changed.compiled and changed.path != original.path
    after = _step(changed, k)
    assert np.abs(after - before).max() > 1e-6  # the new model's numbers …
    np.testing.assert_allclose(after[0], _vm_step(spec, k), rtol=1e-12, atol=1e-12)  # … exactly

    monkeypatch.setattr(symbolic, "sx_axis_angle", plain)
    clear_index()
    again = build(spec)
    assert not again.compiled and again.path == original.path
    np.testing.assert_array_equal(_step(again, k), before)
    assert len(list(tmp_path.glob("cl_samp_*.so"))) == 2
