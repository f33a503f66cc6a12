"""The ``[faults]`` table reaches the simulator as plain frozen data (sim.fault_table)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import pydantic
import pytest

import quadmanip
from quadmanip.scenario.build import run_spec
from quadmanip.sim.fault_table import FaultTable

OVERRIDES = {
    "faults.message_delay": 0.05,
    "faults.drop_probability": 0.1,
    "faults.sensing.position_noise": 0.01,
    "faults.sensing.range": 5.0,
    "faults.wind.velocity": [1.0, 0.0, 0.5],
    "faults.wind.turbulence.intensity": 0.3,
    "faults.agent_failure": [{"agent": 1, "time": 2.0, "mode": "fall"}],
    "faults.edge_loss": [{"edge": [0, 1], "time": 1.0, "graphs": "position"}],
}


def _walk(value: object) -> list[object]:
    """Every value reachable through dataclass fields, tuples and mappings."""
    out = [value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            out += _walk(getattr(value, f.name))
    elif isinstance(value, tuple | list):
        for v in value:
            out += _walk(v)
    elif isinstance(value, Mapping):
        for v in value.values():
            out += _walk(v)
    return out


def test_run_spec_holds_no_pydantic_object() -> None:
    scenario = quadmanip.load_scenario("example1", overrides=OVERRIDES)
    run = run_spec(scenario)
    assert run.faults is not None
    table = run.faults.config
    assert isinstance(table, FaultTable)
    assert not [v for v in _walk(run.faults) if isinstance(v, pydantic.BaseModel)]
    section = scenario.faults
    # the same answers as the schema's
    assert table.messages_active == section.messages_active
    assert table.noise_active == section.noise_active
    assert table.disturbance_active == section.disturbance_active
    assert table.wind.active == section.wind.active
    assert table.message_delay == section.message_delay == 0.05
    assert table.sensing.range == 5.0
    assert table.wind.velocity == (1.0, 0.0, 0.5)
    assert table.wind.drag.payload == section.wind.drag.payload
    assert table.agent_failure[0].mode == "fall" and table.agent_failure[0].time == 2.0
    assert table.edge_loss[0].edge == (0, 1) and table.edge_loss[0].graphs == "position"
    with pytest.raises(dataclasses.FrozenInstanceError):
        table.message_delay = 0.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        table.disturbance.options["x"] = 1  # type: ignore[index]


def test_quiet_table() -> None:
    table = FaultTable.of(quadmanip.load_scenario("example1").faults)
    assert table == FaultTable()
    assert not (table.messages_active or table.noise_active or table.disturbance_active)
