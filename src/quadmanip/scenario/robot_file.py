"""A scenario's robot from a URDF file (``robot.urdf``) and its rotor layout (issue 15).

``robot.urdf`` names a file relative to the scenario file (as ``plugins`` do,
:mod:`quadmanip.scenario.plugins`); a built-in scenario's is relative to the package's
robot data (``quadmanip/model/data``). The loader stores the absolute path, so whoever
runs the scenario elsewhere reads the same file. ``robot.rotors`` picks a layout of
:mod:`quadmanip.model.rotors` for a URDF robot or a preset (``arm_length`` and
``drag_factor`` default to the preset's); ``component_link`` names the URDF's grasped part.
Every problem is a :class:`ScenarioError` on the field at fault, one line.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.model.rotors import LAYOUTS
from quadmanip.model.spec import AerialManipulatorSpec
from quadmanip.model.urdf import PAPER_URDF, spec_from_urdf
from quadmanip.scenario.messages import ScenarioError, show_value

__all__ = ["BUILTIN_ROBOTS", "custom_robot", "resolve_urdf", "robot_from_config"]

#: Where a built-in scenario's ``robot.urdf`` is found.
BUILTIN_ROBOTS = PAPER_URDF.parent


def resolve_urdf(raw: dict[str, Any], folder: Path | None) -> None:
    """Make ``raw["robot"]["urdf"]`` absolute: relative to ``folder`` (the scenario's),
    or to :data:`BUILTIN_ROBOTS` for a built-in scenario (``folder`` None)."""
    robot = raw.get("robot")
    if not isinstance(robot, dict) or "urdf" not in robot:
        return
    entry = robot["urdf"]
    if not isinstance(entry, str) or not entry.strip():
        raise ScenarioError(
            "robot.urdf",
            f"expected the path of a URDF file, got {show_value(entry)}; write "
            'urdf = "my_robot.urdf" (relative to the scenario file)',
        )
    file = Path(entry).expanduser()
    if not file.is_absolute():
        file = (folder if folder is not None else BUILTIN_ROBOTS) / file
    robot["urdf"] = str(file.resolve())


def custom_robot(cfg: Any) -> bool:
    """Whether ``cfg`` (a RobotConfig) asks for more than a preset: a URDF or a layout."""
    return cfg.urdf is not None or cfg.rotors is not None


def robot_from_config(cfg: Any, base: AerialManipulatorSpec | None, strict: bool) -> Any:
    """The spec of a RobotConfig with ``urdf`` or ``rotors``: from the URDF file, or
    ``base`` (the preset's spec) with the layout; a ScenarioError on the field at fault."""
    if cfg.urdf is not None:
        if cfg.arm_length is None:
            raise ScenarioError(
                "robot.arm_length",
                "a URDF robot needs the rotor arm length d in m (URDF has no rotors); "
                "write arm_length = 0.25 under [robot]",
            )
        lo, hi = cfg.thrust_min, cfg.thrust_max
        if lo is not None and hi is not None and lo >= hi:
            raise ScenarioError(
                "robot.thrust_min",
                f"{lo:g} N is not below thrust_max {hi:g} N; give thrust_min < thrust_max",
            )
        try:
            return spec_from_urdf(
                cfg.urdf,
                rotors=cfg.rotors or "+",
                arm_length=cfg.arm_length,
                drag_factor=cfg.drag_factor if cfg.drag_factor is not None else 0.05,
                component=cfg.component_link,
                thrust_min=lo,
                thrust_max=hi,
                physical_inertia="error" if strict else "warn",
                name=Path(cfg.urdf).stem,
            )
        except QuadmanipInputError as exc:
            raise ScenarioError("robot.urdf", one_line(str(exc))) from None
    if cfg.component_link is not None:
        raise ScenarioError(
            "robot.component_link",
            "names a link of a URDF file; give robot.urdf too, or use component = true",
        )
    assert base is not None
    quad = base.quadrotor
    d = cfg.arm_length if cfg.arm_length is not None else quad.arm_length
    c = cfg.drag_factor if cfg.drag_factor is not None else quad.drag_factor
    layout = () if cfg.rotors == "+" else LAYOUTS[cfg.rotors](d, c)
    quad = dataclasses.replace(quad, arm_length=d, drag_factor=c, rotors=layout)
    return dataclasses.replace(base, quadrotor=quad, name=f"{base.name}:{cfg.rotors}")
