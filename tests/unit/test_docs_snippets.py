"""Every ```python block of README.md and docs/*.md runs as written (issue 10).

Each block is saved as a script in its own temporary folder and run there with this
interpreter, so whatever it writes (results/, small.toml, end.png, …) lands in tmp. A
block that is not meant to run must not be tagged python (use ```text or ```bash).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([^\s`]*)[^\n]*$")
PYTHON = {"python", "py", "python3", "pycon"}


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """(line of the opening fence, code) of every python-tagged fenced block."""
    blocks: list[tuple[int, str]] = []
    lines = path.read_text("utf-8").splitlines()
    k = 0
    while k < len(lines):
        opening = FENCE.match(lines[k])
        if opening is None:
            k += 1
            continue
        indent, fence, lang = opening.groups()
        end = k + 1
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        if lang.lower() in PYTHON:
            body = [
                line[len(indent) :] if line.startswith(indent) else line
                for line in lines[k + 1 : end]
            ]
            blocks.append((k + 1, "\n".join(body) + "\n"))
        k = end + 1
    return blocks


BLOCKS = [
    pytest.param(path, line, code, id=f"{path.relative_to(ROOT)}:{line}")
    for path in DOCS
    for line, code in python_blocks(path)
]


def test_the_extractor_finds_the_blocks(tmp_path: Path) -> None:
    found = {str(p.values[0].relative_to(ROOT)) for p in BLOCKS}  # type: ignore[union-attr]
    assert {"README.md", "docs/animation.md", "docs/sweeps.md"} <= found
    doc = tmp_path / "doc.md"
    doc.write_text(
        "text\n```python\nx = 1\n```\n```text\nnot run\n```\n  ```py\n  y = 2\n  ```\n"
        "````markdown\n```python\ninside another block\n```\n````\n",
        "utf-8",
    )
    assert python_blocks(doc) == [(2, "x = 1\n"), (8, "y = 2\n")]


@pytest.mark.parametrize(("path", "line", "code"), BLOCKS)
def test_python_block_runs(tmp_path: Path, path: Path, line: int, code: str) -> None:
    script = tmp_path / "snippet.py"
    script.write_text(code, "utf-8")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    where = f"{path.relative_to(ROOT)}:{line}"
    assert done.returncode == 0, f"{where} fails:\n{done.stderr[-3000:]}"
    assert "Traceback" not in done.stderr, f"{where}:\n{done.stderr[-3000:]}"
