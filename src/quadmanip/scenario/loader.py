"""Read a scenario from TOML, apply sweep overrides, and check it field by field.

:func:`load_scenario` takes a built-in name (``builtin/*.toml``) or a path. The file is
parsed with :mod:`tomllib` (data only: nothing in it is ever executed), dotted-path
overrides are applied to the raw tables, the result is validated against the typed
:class:`~quadmanip.scenario.schema.Scenario`, and :func:`validate_scenario` runs the
checks that need more than one field (the robot's joint count, hover thrust, the graph,
the avoidance radii, the starting positions, the theorems' gain conditions).

Every problem raises :class:`~quadmanip.errors.QuadmanipInputError` with one line::

    <file>: <toml.path> (line N): <what is wrong>; <what would be right>

The parts live in their own modules: :mod:`~quadmanip.scenario.messages` (the error and
the schema walk), :mod:`~quadmanip.scenario.schema_errors` (pydantic's errors worded),
:mod:`~quadmanip.scenario.overrides`, :mod:`~quadmanip.scenario.toml_lines` (which line),
:mod:`~quadmanip.scenario.limits` (file size, nesting), :mod:`~quadmanip.scenario.checks`,
:mod:`~quadmanip.scenario.theorem`, :mod:`~quadmanip.scenario.runnable` (what a run
would refuse) and :mod:`~quadmanip.scenario.memory` (will the log fit).
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from quadmanip.errors import (
    ModelError,
    QuadmanipInputError,
    one_line,
)
from quadmanip.scenario import deferred
from quadmanip.scenario.checks import (
    check_agents,
    check_avoidance,
    check_graph,
    check_hover,
    check_parts,
    check_timing,
)
from quadmanip.scenario.checks_transport import check_transport
from quadmanip.scenario.law_options import check_law_parameters
from quadmanip.scenario.limits import check_depth, check_file_size, loads
from quadmanip.scenario.memory import check_log_memory
from quadmanip.scenario.messages import ScenarioError, parse_loc, show_value
from quadmanip.scenario.overrides import apply_overrides
from quadmanip.scenario.plugins import check_listed, load_plugins
from quadmanip.scenario.robot_file import resolve_urdf, robot_from_config
from quadmanip.scenario.runnable import check_runnable
from quadmanip.scenario.schema import Scenario
from quadmanip.scenario.schema_errors import validate_schema
from quadmanip.scenario.theorem import check_theorem_gains
from quadmanip.scenario.toml_lines import is_overridden, locate_line

__all__ = [
    "ScenarioError",
    "apply_overrides",
    "list_builtin",
    "load_scenario",
    "validate_scenario",
]

_BUILTIN_PACKAGE = "quadmanip.scenario"
_BUILTIN_DIR = "builtin"
_DEFAULT_JOINT_GAINS = {"k_alpha1": 5.0, "k_alpha2": 2.0, "lambda_alpha": 10.0}


_one_line = one_line  # shared with the sweep files (quadmanip.errors)


# --------------------------------------------------------------------------- files
def _builtin_dir() -> Any:
    return resources.files(_BUILTIN_PACKAGE).joinpath(_BUILTIN_DIR)


def _builtin_names() -> list[str]:
    try:
        entries = list(_builtin_dir().iterdir())
    except (FileNotFoundError, NotADirectoryError):  # pragma: no cover - broken install
        return []
    return sorted(e.name[: -len(".toml")] for e in entries if e.name.endswith(".toml"))


def list_builtin() -> list[tuple[str, str]]:
    """The built-in scenarios as (name, one-line description), sorted by name."""
    out = []
    for name in _builtin_names():
        try:
            raw = tomllib.loads(_builtin_dir().joinpath(f"{name}.toml").read_text("utf-8"))
            description = str(raw.get("description", "")).strip().splitlines()
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):  # pragma: no cover
            description = []
        out.append((name, description[0] if description else ""))
    from quadmanip.scenario.generated import GENERATED

    out += [(name, description) for name, (_, description) in GENERATED.items()]
    return sorted(out)


def _scenario_names() -> list[str]:
    """Every name ``load_scenario`` takes: the TOML built-ins and the generated ones."""
    from quadmanip.scenario.generated import GENERATED

    return sorted({*_builtin_names(), *GENERATED})


def _read_source(name_or_path: str | Path) -> tuple[str, str]:
    """(label for messages, TOML text) of a built-in name or a file path."""
    if isinstance(name_or_path, str):
        names = _builtin_names()
        if name_or_path in names:
            resource = _builtin_dir().joinpath(f"{name_or_path}.toml")
            return f"builtin/{name_or_path}.toml", resource.read_text("utf-8")
    try:
        path = Path(name_or_path)
    except TypeError:
        raise QuadmanipInputError(
            f"scenario: expected a built-in name or a path, got {show_value(name_or_path)}; "
            f"use one of {', '.join(_scenario_names())} or a .toml file"
        ) from None
    label = str(path)
    if not path.exists():
        plain_name = (
            isinstance(name_or_path, str)
            and "/" not in name_or_path
            and ("\\" not in name_or_path)
            and path.suffix == ""
        )
        if plain_name:
            close = difflib.get_close_matches(str(name_or_path), _scenario_names(), n=1)
            fix = (
                f"did you mean '{close[0]}'?"
                if close
                else (f"use one of {', '.join(_scenario_names())} or a path to a .toml file")
            )
            raise QuadmanipInputError(
                _one_line(f"{label}: no such built-in scenario or file; {fix}")
            )
        raise QuadmanipInputError(
            _one_line(
                f"{label}: no such file; give the path of an existing .toml file or one of "
                f"the built-in names ({', '.join(_scenario_names())})"
            )
        )
    if path.is_dir():
        raise QuadmanipInputError(
            _one_line(f"{label}: is a directory, not a file; give the path of a .toml file in it")
        )
    if not path.is_file():
        raise QuadmanipInputError(
            _one_line(f"{label}: is not a regular file; give the path of a .toml file")
        )
    check_file_size(label, path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise QuadmanipInputError(
            _one_line(f"{label}: cannot be read ({exc.strerror or exc}); check its permissions")
        ) from None
    try:
        return label, data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise QuadmanipInputError(
            _one_line(
                f"{label}: (line {line}): not UTF-8 text (byte 0x{data[exc.start]:02x}), so not "
                "TOML; save the file as UTF-8"
            )
        ) from None


def _parse(label: str, text: str) -> dict:
    try:
        raw = loads(text, label)  # tomllib, refusing nesting that would blow the stack
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"line (\d+)", str(exc))
        line = int(found.group(1)) if found else max(1, len(text.splitlines()))
        where = f" (line {line})"
        raise QuadmanipInputError(
            _one_line(
                f"{label}:{where}: not valid TOML: {exc}; fix the syntax there "
                "(key = value, strings in double quotes, [table] headers)"
            )
        ) from None
    if not raw:
        raise QuadmanipInputError(
            f"{label}: the file is empty (no settings); a scenario needs at least name, "
            "duration, one [[agents]] table with a position and an [avoidance] table"
        )
    check_depth(raw, label=label, text=text)  # [a.a.a…] nests without brackets
    return raw


def load_scenario(
    name_or_path: str | Path,
    overrides: Mapping[str, Any] | None = None,
    strict: bool = False,
    agents: int | None = None,
    plugins: Sequence[str | Path] = (),
) -> Scenario:
    """Load a built-in scenario by name, or a TOML file, and validate it completely.

    ``overrides`` maps dotted paths to values (``{"graph.weight": 1.0,
    "agents.0.position": [0, 0, 5]}``), applied before validation. ``strict=True`` (or
    ``robot.strict = true``) makes the paper preset's impossible inertia an error.
    ``agents`` sizes a generated built-in (``swarm``, see
    :mod:`quadmanip.scenario.generated`); other scenarios list their agents themselves.
    ``plugins`` are Python files (relative to the working directory) loaded with the
    scenario's own ``plugins`` (relative to its file) before validation
    (:mod:`quadmanip.scenario.plugins`); the scenario keeps them all as absolute paths.
    Raises :class:`~quadmanip.errors.QuadmanipInputError` with a one-line message.
    """
    from quadmanip.scenario.generated import GENERATED

    text: str | None
    folder: Path | None = None  # what the scenario's plugins are relative to
    if isinstance(name_or_path, str) and name_or_path in GENERATED:
        generate = GENERATED[name_or_path][0]
        raw = generate(agents) if agents is not None else generate()
        label = f"builtin/{name_or_path} (generated, {len(raw['agents'])} agents)"
        text = None
    else:
        if agents is not None:
            raise QuadmanipInputError(
                f"--agents: only generated scenarios ({', '.join(GENERATED)}) take a size; "
                f"{name_or_path} lists its agents itself"
            )
        label, text = _read_source(name_or_path)
        raw = _parse(label, text)
        if not (isinstance(name_or_path, str) and name_or_path in _builtin_names()):
            folder = Path(name_or_path).parent
    try:
        raw = apply_overrides(raw, overrides)
    except ScenarioError as exc:
        raise ScenarioError(exc.path, exc.detail, file=label, override=True) from None
    try:
        with deferred.collected() as caught:  # emitted only if the scenario passes
            load_plugins(raw, folder, plugins, extra_field="plugins argument")  # names first
            resolve_urdf(raw, folder)  # robot.urdf, relative to the scenario file
            scn = validate_scenario(validate_schema(raw), strict=strict)
    except ScenarioError as exc:
        loc = parse_loc(exc.path)
        if is_overridden(loc, overrides):
            raise ScenarioError(exc.path, exc.detail, file=label, override=True) from None
        line = locate_line(text, loc)
        raise ScenarioError(exc.path, exc.detail, file=label, line=line) from None
    except QuadmanipInputError as exc:
        raise QuadmanipInputError(_one_line(f"{label}: {exc}")) from None

    def where(field: str) -> tuple[int | None, bool]:
        loc = parse_loc(field)
        return (None, True) if is_overridden(loc, overrides) else (locate_line(text, loc), False)

    deferred.emit(caught, label, where, scn.robot.preset)
    return scn


# --------------------------------------------------------------------------- cross-field checks
def validate_scenario(scn: Scenario, strict: bool = False) -> Scenario:
    """Check what no single field can: robot, gains, hover, radii, starts, graphs, timing.

    Also what a run would refuse (:mod:`quadmanip.scenario.runnable`: ``solver.backend =
    "fast"`` where it cannot run, inverted fault thrust limits) and a log that cannot fit
    in memory (:mod:`quadmanip.scenario.memory`), so ``check`` refuses all that ``run``
    does. Returns the scenario, or a copy with per-joint gain defaults filled in for arms
    with other than two joints. Raises :class:`ScenarioError` (a QuadmanipInputError) on
    the first problem; warns :class:`~quadmanip.errors.TheoremConditionWarning` for gains
    that break Theorem 4.4's condition on graph A (:mod:`quadmanip.scenario.theorem`).
    """
    check_listed(scn)  # a part from a plugin file: the scenario loads that file
    spec = _robot_spec(scn, strict or scn.robot.strict, by_caller=strict)
    n_joints = spec.n_joints
    gains = _joint_gains(scn, n_joints, spec.name)
    check_hover(scn, spec)
    check_avoidance(scn)
    check_parts(scn)  # the safety filter and the disturbance, by name, with their options
    check_agents(scn, n_joints, spec.name)
    check_law_parameters(scn, n_joints)
    check_graph(scn, "graph", scn.graph)
    if scn.velocity_graph is not None:
        check_graph(scn, "velocity_graph", scn.velocity_graph)
    check_transport(scn)  # pinned agents, shapes, directed graphs' reach (issue 14)
    check_theorem_gains(scn, gains)  # on graph A's actual λ_max, once the graph is sound
    check_timing(scn)
    check_runnable(scn, spec)  # what the simulator would refuse (same functions)
    check_log_memory(scn, n_joints)  # before anything allocates the sample grid
    if gains is not scn.gains:
        return scn.model_copy(update={"gains": gains})
    return scn


def _strict_fix(in_file: bool, by_caller: bool) -> str:
    """How to reproduce the paper anyway, naming what made the inertia an error."""
    undo = [
        *(["set robot.strict = false"] if in_file else []),
        *(["leave out --strict (strict=False in Python)"] if by_caller or not in_file else []),
    ]
    return (
        f"use preset = 'physical' for a real airframe, or {' and '.join(undo)} to reproduce "
        "the paper"
    )


def _robot_spec(scn: Scenario, strict: bool, by_caller: bool = False) -> Any:
    from quadmanip.model import presets  # lazy: the spec only, never the CasADi model

    robot = scn.robot
    spec: Any
    if robot.urdf is not None:  # issue 15: the URDF's robot, checked by robot_from_config
        return robot_from_config(robot, None, strict)
    try:
        if robot.preset == "paper":
            spec = presets.paper_spec(component=robot.component, strict=strict)
        elif robot.preset == "physical":
            spec = presets.physical_spec(component=robot.component)
        else:
            spec = presets.three_joint_spec(component=robot.component)
    except ModelError as exc:
        field, _, detail = str(exc).partition(": ")
        detail = detail.partition("; ")[0]  # the Python fix: the scenario's comes next
        fix = (
            _strict_fix(in_file=scn.robot.strict, by_caller=by_caller)
            if "inertia" in field
            else "choose another preset"
        )
        raise ScenarioError(
            f"robot.{field}" if detail else "robot",
            f"the '{robot.preset}' preset's {field} {detail or exc}; {fix}",
        ) from None
    if robot.rotors is not None:
        spec = robot_from_config(robot, spec, strict)
    if robot.thrust_min is not None or robot.thrust_max is not None:
        lo = robot.thrust_min if robot.thrust_min is not None else spec.quadrotor.thrust_min
        hi = robot.thrust_max if robot.thrust_max is not None else spec.quadrotor.thrust_max
        try:
            quad = replace(spec.quadrotor, thrust_min=lo, thrust_max=hi)
        except ModelError as exc:
            field = "robot.thrust_min" if robot.thrust_min is not None else "robot.thrust_max"
            detail = str(exc).partition(": ")[2] or str(exc)
            raise ScenarioError(
                field, f"{detail} (per-rotor limits in N); give thrust_min < thrust_max"
            ) from None
        spec = _SpecView(spec, quad)
    return spec


class _SpecView:
    """A spec with other rotor limits, without rebuilding (and re-warning about) the spec."""

    def __init__(self, spec: Any, quadrotor: Any) -> None:
        self.quadrotor = quadrotor
        self.n_joints = spec.n_joints
        self.total_mass = spec.total_mass
        self.gravity = spec.gravity
        self.name = spec.name


def _joint_gains(scn: Scenario, n_joints: int, robot_name: str) -> Any:
    gains = scn.gains
    given = gains.model_fields_set
    update: dict[str, list[float]] = {}
    for name, default in _DEFAULT_JOINT_GAINS.items():
        values = getattr(gains, name)
        if len(values) == n_joints:
            continue
        if name in given:
            example = ", ".join(f"{default:g}" for _ in range(n_joints))
            raise ScenarioError(
                f"gains.{name}",
                f"has {len(values)} entries but the '{robot_name}' arm has {n_joints} joints; "
                f"give one per joint, e.g. {name} = [{example}]",
            )
        update[name] = [default] * n_joints
    return gains.model_copy(update=update) if update else gains
