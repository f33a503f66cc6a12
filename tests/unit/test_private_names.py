"""No module imports another's private name (issue 11, "clean layers").

A name with a leading underscore is its module's own business; one that another module
needs is public (no underscore, in ``__all__`` where the module has one). The layers
themselves are checked by ``lint-imports`` (pyproject.toml, [tool.importlinter]).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "quadmanip"

#: Left inside the simulator core, which is being rewritten (issue 11, "clean layers");
#: (importing file, module, name). Delete an entry with its import: this list only shrinks.
LEFT_IN_SIM = {
    ("sim/fast/native.py", "quadmanip.model.compiled", "_compiler"),
    ("sim/faults/philox.py", "quadmanip.model.compiled", "_compiler"),
}


def private_imports() -> set[tuple[str, str, str]]:
    found = set()
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if not isinstance(node, ast.ImportFrom) or not (node.module or "").startswith(
                "quadmanip"
            ):
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.add((path.relative_to(SRC).as_posix(), str(node.module), alias.name))
    return found


def test_no_module_imports_a_private_name_of_another() -> None:
    new = sorted(private_imports() - LEFT_IN_SIM)
    assert not new, (
        "private names imported across modules (make them public, or stop importing them): "
        + "; ".join(f"{f} imports {m}.{n}" for f, m, n in new)
    )
