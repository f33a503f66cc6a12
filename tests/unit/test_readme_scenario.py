"""The complete scenario in the README's "Scenario files" section works as written (issue 10).

The ```toml block is saved to a file and given to ``quadmanip check`` and a short
``quadmanip run`` in-process; the section's prose names only keys the schema has.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, get_args, get_origin

from pydantic import BaseModel

from quadmanip.cli import main
from quadmanip.scenario import Scenario

README = Path(__file__).resolve().parents[2] / "README.md"


def _section() -> str:
    text = README.read_text("utf-8")
    found = re.search(r"^## Scenario files\n(.*?)(?=^## )", text, re.S | re.M)
    assert found, "README.md: no '## Scenario files' section"
    return found.group(1)


def _toml_block() -> str:
    blocks = re.findall(r"^```toml\n(.*?)^```$", _section(), re.S | re.M)
    assert len(blocks) == 1, "the Scenario files section should show one ```toml scenario"
    return blocks[0]


def _schema_names(model: type[BaseModel], names: set[str] | None = None) -> set[str]:
    """Every field name of the scenario schema, at any depth."""
    names = set() if names is None else names
    for name, field in model.model_fields.items():
        names.add(name)
        stack: list[Any] = [field.annotation]
        while stack:
            tp = stack.pop()
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                if tp is not model:
                    _schema_names(tp, names)
            elif get_origin(tp) is not None:
                stack.extend(get_args(tp))
    return names


def test_the_readme_scenario_checks_and_runs(tmp_path, capsys) -> None:
    path = tmp_path / "trio.toml"
    path.write_text(_toml_block(), "utf-8")
    assert main(["check", str(path)]) == 0
    assert "ok (trio: 3 agents" in capsys.readouterr().out
    out = tmp_path / "out"
    assert main(["run", str(path), "--no-figures", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["n_agents"] == 3
    assert summary["collisions"] == 0
    # the README says it forms in about 7 of its 10 simulated seconds
    assert summary["sim_time"] == 10.0
    assert summary["formation_time"] is not None and 5.0 < summary["formation_time"] < 9.0


def test_the_readme_scenario_uses_the_real_keys() -> None:
    block = _toml_block()
    for key in ("name", "duration", "detection_radius", "safe_distance", "topology"):
        assert re.search(rf"^{key} = ", block, re.M), key


def test_the_section_names_only_schema_keys() -> None:
    prose = re.sub(r"^```.*?^```$", "", _section(), flags=re.S | re.M)
    named = {w.strip("[]") for w in re.findall(r"`([\[\]a-z_]+)`", prose)}
    assert {"detection_radius", "safe_distance", "topology", "name"} <= named
    assert named - _schema_names(Scenario) == set()
