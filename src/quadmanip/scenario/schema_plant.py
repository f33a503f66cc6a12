"""The scenario's ``[plant]`` section: which engine integrates the team (issue 15, item 3).

``engine = "native"`` (the default) is quadmanip's own compiled plant (22); ``"mujoco"``
writes the team as MJCF (:mod:`quadmanip.model.mjcf`) and steps it with MuJoCo's RK4 at
``solver.dt`` under the same sampled controller (docs/mujoco.md). MuJoCo runs the sampled
loop only (a zero-order hold at ``control.rate``) and without the fault stages, which act
inside the native plant's loop: both are refused here, in one line, when the section is
given. ``contacts`` gives every body a box that collides, and a ground plane at z = 0.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationInfo

__all__ = ["PlantConfig", "PlantSection"]


class PlantConfig(BaseModel):
    """The plant under the controller: quadmanip's own or MuJoCo."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)

    engine: Literal["native", "mujoco"] = "native"
    contacts: bool = False  # mujoco only: bodies collide with each other and the ground

    @property
    def mujoco(self) -> bool:
        return self.engine == "mujoco"


def _runnable(plant: PlantConfig, info: ValidationInfo) -> PlantConfig:
    """MuJoCo needs a sampled scenario without faults (the other sections, validated first)."""
    if not plant.mujoco:
        if plant.contacts:
            raise ValueError("contacts = true needs engine = 'mujoco' (the native plant has none)")
        return plant
    control: Any = info.data.get("control")
    if control is not None and control.rate is None:
        raise ValueError(
            "engine = 'mujoco' runs the sampled loop only; set control.rate (Hz), "
            "e.g. control.rate = 1000, or use engine = 'native'"
        )
    faults: Any = info.data.get("faults")
    if faults is not None and faults.any_active:
        raise ValueError(
            "engine = 'mujoco' runs without the fault stages (they act inside the native "
            "plant's loop); turn [faults] off or use engine = 'native'"
        )
    return plant


#: The Scenario's field type: declared after ``control`` and ``faults``, which it checks.
PlantSection = Annotated[PlantConfig, AfterValidator(_runnable)]
