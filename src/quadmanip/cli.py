"""Simulate and control teams of aerial manipulators.

Start with `quadmanip scenarios` and `quadmanip run example1`.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import tomllib
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from quadmanip.errors import QuadmanipInputError

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _parse_overrides(items: list[str]) -> dict[str, Any]:
    """``--set graph.weight=1.0`` → {"graph.weight": 1.0} (values are TOML literals)."""
    from quadmanip.scenario.limits import loads as toml_loads

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise QuadmanipInputError(
                f"--set {item!r}: expected FIELD=VALUE, e.g. --set graph.weight=0.5"
            )
        try:
            out[key.strip()] = toml_loads(
                f"v = {value.strip()}", f"--set {key.strip()}", lines=False
            )["v"]  # refuses too-deep nesting
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value.strip()  # a bare word is a string
    return out


def _warning_line(message: Any, category: type, *args: Any, **kwargs: Any) -> str:
    return f"quadmanip: warning: {message}\n"


def _load(args: argparse.Namespace) -> Any:
    from quadmanip.scenario import load_scenario

    overrides = _parse_overrides(getattr(args, "set", None) or [])
    if getattr(args, "duration", None) is not None:
        overrides["duration"] = args.duration
    if getattr(args, "log_every", None) is not None:
        overrides["output.sample_dt"] = args.log_every
    plugins = getattr(args, "plugin", None) or []
    if plugins:
        from quadmanip.registry import load_plugin

        for path in plugins:  # first, so their names are valid choices (and errors name them)
            load_plugin(path, field="--plugin")
    return load_scenario(
        args.scenario,
        overrides=overrides or None,
        strict=args.strict,
        agents=getattr(args, "agents", None),
        plugins=plugins,
    )


#: Simulated time is counted in whole milliseconds, so the count never passes the total
#: by round-off (which made tqdm warn "clamping frac" and show a negative ETA).
_TICKS_PER_SECOND = 1000


def _progress_bar(total: float, enabled: bool, file: Any = None) -> tuple[Any, Any]:
    """A bar in simulated seconds, and the ``progress(t)`` callback that moves it.

    It counts from the first step (not from the kernels' compile), never passes the total,
    and always reads ``[elapsed<remaining, N× real time]``: simulated seconds per second
    of wall clock, "?" until known.
    """
    from tqdm import tqdm

    class SimBar(tqdm):  # type: ignore[type-arg]
        @property
        def format_dict(self) -> dict[str, Any]:
            d = super().format_dict
            rate = d["rate"]
            if rate is None and d["elapsed"] and d["n"]:
                rate = (d["n"] - d["initial"]) / d["elapsed"]
            d["sim"] = d["n"] / _TICKS_PER_SECOND
            d["sim_total"] = (d["total"] or 0) / _TICKS_PER_SECOND
            d["speed"] = f"{rate / _TICKS_PER_SECOND:.3g}" if rate else "?"
            return d

    ticks = max(1, round(total * _TICKS_PER_SECOND))
    bar = SimBar(
        total=ticks,
        disable=not enabled,
        dynamic_ncols=True,
        file=file,
        bar_format="{l_bar}{bar}| {sim:.2f}/{sim_total:.2f} s sim "
        "[{elapsed}<{remaining}, {speed}× real time]",
    )
    step = max(1, ticks // 100)
    state = {"started": False}

    def update(t: float) -> None:
        if bar.disable:
            return
        target = min(max(round(t * _TICKS_PER_SECOND), 0), ticks)
        if not state["started"]:  # the clock starts with the first step, not the compile
            state["started"] = True
            bar.reset(total=ticks)
            bar.n = bar.last_print_n = bar.initial = target
            bar.refresh()
        elif target - bar.n >= step or (target == ticks and bar.n < ticks):
            bar.update(target - bar.n)

    return bar, update


class _BarLogHandler(logging.Handler):
    """Log lines on stderr, above the progress bar (tqdm.write clears and redraws it)."""

    def emit(self, record: logging.LogRecord) -> None:
        from tqdm import tqdm

        try:
            tqdm.write(f"quadmanip: {self.format(record)}", file=sys.stderr)
        except Exception:  # a log line must never break the run
            self.handleError(record)


@contextmanager
def _show_compiles() -> Iterator[None]:
    """Show the library's "compiling kernels …" line (``quadmanip.kernels``, INFO)."""
    from quadmanip.model.compiled import logger

    handler = _BarLogHandler()
    level, propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False  # shown here, not again by a handler on the root logger
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


def _agents_text(agents: tuple[int, ...], limit: int = 6) -> str:
    if not agents:
        return ""
    shown = ", ".join(str(a) for a in agents[:limit])
    more = f", … ({len(agents)} in all)" if len(agents) > limit else ""
    return f"— agent{'s' if len(agents) > 1 else ''} {shown}{more} "


def _event_detail(result: Any, event: Any) -> str:
    """What the logged state shows at the event: the tilt of a flip, a collision's distance."""
    import numpy as np

    try:
        if not len(result.time) or abs(float(result.time[-1]) - event.time) > 1e-6:
            return event.message
        if event.kind == "flipped" and event.agents:
            tilt = np.rad2deg(np.asarray(result.q[-1])[list(event.agents), 3:5])
            parts = []
            for angles in tilt[:3]:
                axis = int(np.argmax(np.abs(angles)))
                parts.append(f"{('roll', 'pitch')[axis]} {angles[axis]:.1f}°")
            return f"{', '.join(parts)} ({event.message})"
        if event.kind == "collision" and len(event.agents) == 2:
            p = np.asarray(result.q[-1])[list(event.agents), 0:3]
            d = float(np.linalg.norm(p[0] - p[1]))
            return f"distance {d:.4f} m <= r = {result.safe_distance:g} m"
    except Exception:  # the words are a courtesy: never let them fail a finished run
        return event.message
    return event.message


def _event_lines(result: Any) -> list[str]:
    """One line per event that stopped the run (not errors: those get their own line)."""
    return [
        f"event: {e.kind} {_agents_text(tuple(e.agents))}at t = {e.time:.4g} s: "
        f"{_event_detail(result, e)}"
        for e in result.events
        if e.kind != "error"
    ]


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


class _DeferSignals:
    """Hold SIGINT and SIGTERM while the results are written; note that one came."""

    def __enter__(self) -> _DeferSignals:
        self.received: int | None = None
        self._previous = {
            sig: signal.signal(sig, self._note) for sig in (signal.SIGINT, signal.SIGTERM)
        }
        return self

    def _note(self, signum: int, frame: Any) -> None:
        self.received = signum

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def cmd_run(args: argparse.Namespace) -> int:
    from quadmanip.io.results import check_out_dir
    from quadmanip.runfolder import FIGURES_MAX_AGENTS

    scenario = _load(args)
    out = Path(args.out) if args.out else Path("results") / scenario.name
    check_out_dir(out, overwrite=args.overwrite, create=True)  # writable, before simulating
    figures = scenario.output.figures and not args.no_figures
    workers = None
    if figures and scenario.n_agents <= FIGURES_MAX_AGENTS:
        from quadmanip.analysis.figure_workers import FigureWorkers

        workers = FigureWorkers()  # forked now: they import matplotlib while the run computes
    try:
        return _simulate_and_write(args, scenario, out, figures, workers)
    finally:
        if workers is not None:
            workers.close()


def _simulate_and_write(
    args: argparse.Namespace, scenario: Any, out: Path, figures: bool, workers: Any
) -> int:
    """The run of ``quadmanip run``: simulate, write the folder, print the summary."""
    from quadmanip.io.results import TRAJECTORIES_NAME
    from quadmanip.io.stream import stream_for
    from quadmanip.runfolder import FIGURES_MAX_AGENTS, write_run
    from quadmanip.scenario.build import simulate

    bar, update = _progress_bar(scenario.duration, not args.quiet)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    sink = stream_for(scenario, out)  # output.stream: samples go to the file as they come
    try:
        with _show_compiles():
            result = simulate(scenario, progress=update, sink=sink)
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
    notes = _event_lines(result)  # before writing: a streamed run's samples move then
    if figures and result.n_agents > FIGURES_MAX_AGENTS:
        figures = False
        notes.insert(
            0,
            f"figures: skipped for {result.n_agents} agents (more than "
            f"{FIGURES_MAX_AGENTS}); the data is in {out / TRAJECTORIES_NAME}",
        )
    with _DeferSignals() as deferred:  # a second Ctrl-C must not cut the writing short
        files = write_run(result, out, overwrite=True, figures=figures, figure_workers=workers)
    if workers is not None:
        workers.close()  # drawn: free their memory before an animation or the exit
    if deferred.received is not None and result.status != "interrupted":
        print("quadmanip: interrupted while writing; the results are complete", file=sys.stderr)
        return EXIT_INTERRUPTED
    if result.status == "error":
        message = result.events[-1].message if result.events else "the run failed"
        print(f"quadmanip: error: {message}; wrote what it had to {out}/", file=sys.stderr)
    if args.animate:
        from quadmanip.analysis.animation import animate_run

        animate_run(out, args.animate, progress=not args.quiet)
    summary = json.loads(files["summary"].read_text())
    keys = [
        "status",
        "sim_time",
        "wall_time",
        "min_pair_distance",
        "safe_distance",
        "collisions",
        "min_body_clearance",
        "body_collisions",
        "assembly_gap",
        "formation_error_final",
        "formation_time",
        "max_tilt_deg",
        "rotor_thrust_min",
        "rotor_thrust_max",
        "joint_error_final",
        "joint_time",
        *(k for k in ("tracking_error_final", "tracking_error_rms") if k in summary),
    ]
    print(f"{scenario.name}: wrote {out}/")
    for key in keys:
        value = summary.get(key)
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"  {key:24s} {value}")
    flt = summary.get("safety_filter")
    if isinstance(flt, dict):  # a per-agent safety filter's counters (issue 13)
        print(
            f"  {'safety_filter':24s} active in {flt.get('active_evaluations', 0)} of "
            f"{flt.get('evaluations', 0)} evaluations, {flt.get('infeasible_evaluations', 0)} "
            f"infeasible, largest correction {float(flt.get('max_correction') or 0.0):.3g} N"
        )
    for line in notes:
        print(line)
    for e in (e for e in summary["events"] if e["kind"] == "body_collision"):  # issue 13
        who = _agents_text(tuple(e["agents"]))
        print(f"event: {e['kind']} {who}at t = {e['time']:.4g} s: {e['message']}")
    if result.status == "interrupted":
        return EXIT_INTERRUPTED
    return 0 if result.status == "completed" else 1


def cmd_scenarios(args: argparse.Namespace) -> int:
    from quadmanip.scenario import list_builtin

    for name, description in list_builtin():
        print(f"{name:18s} {description}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    scenario = _load(args)
    robot = scenario.robot.preset
    if scenario.robot.urdf is not None:  # a URDF robot: its <robot name>, and the file
        from quadmanip.model.urdf import urdf_robot_name

        robot = f"{urdf_robot_name(scenario.robot.urdf)} from {Path(scenario.robot.urdf).name}"
    if scenario.robot.rotors is not None:
        robot += f", rotors {scenario.robot.rotors}"
    print(
        f"{args.scenario}: ok ({scenario.name}: {scenario.n_agents} agents, "
        f"{scenario.duration:g} s, robot {robot})"
    )
    return 0


def cmd_export_mjcf(args: argparse.Namespace) -> int:
    from quadmanip.io.results import atomic_write_text, check_out_file
    from quadmanip.scenario.build import scenario_mjcf

    scenario = _load(args)
    out = check_out_file(args.out)
    if out.exists() and not args.overwrite:
        raise QuadmanipInputError(
            f"{out}: exists; pass --overwrite to replace it, or choose another file (--out)"
        )
    team = scenario_mjcf(scenario)
    atomic_write_text(out, team.xml)
    print(f"{scenario.name}: wrote {out} ({team.n_agents} agents, MuJoCo MJCF)")
    if team.inertia_overrides:  # errata 4: docs/mujoco.md
        print(
            f"note: {', '.join(team.inertia_overrides)}: an inertia no rigid body has (MuJoCo "
            "refuses it); the file holds a placeholder, see its comments and docs/mujoco.md"
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="quadmanip", description=__doc__)
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scenario_args(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "scenario", help="a built-in name (see `quadmanip scenarios`) or a TOML file"
        )
        p.add_argument(
            "--set",
            action="append",
            metavar="FIELD=VALUE",
            help="override a scenario field by dotted path, e.g. graph.weight=1.0",
        )
        p.add_argument(
            "--strict", action="store_true", help="treat physically impossible parameters as errors"
        )
        p.add_argument(
            "--agents", type=int, metavar="N", help="team size of a generated scenario (swarm)"
        )
        p.add_argument(
            "--plugin",
            action="append",
            metavar="FILE",
            help="a Python file that registers parts (a topology, …), loaded "
            "before the scenario; repeatable (docs/extending.md)",
        )

    run = sub.add_parser("run", help="simulate a scenario and write its results")
    scenario_args(run)
    run.add_argument("--out", help="output directory (default results/NAME)")
    run.add_argument("--overwrite", action="store_true", help="replace an earlier run in --out")
    run.add_argument("--duration", type=float, help="override the scenario's duration (s)")
    run.add_argument("--no-figures", action="store_true", help="skip figures/")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument(
        "--log-every",
        type=float,
        metavar="DT",
        help="log one sample every DT seconds (output.sample_dt)",
    )
    run.add_argument(
        "--animate",
        choices=["mp4", "gif", "html"],
        metavar="FORMAT",
        help="also write OUT/animation.FORMAT (mp4, gif or html)",
    )
    run.set_defaults(func=cmd_run)

    lst = sub.add_parser("scenarios", help="list the built-in scenarios")
    lst.set_defaults(func=cmd_scenarios)

    chk = sub.add_parser("check", help="validate a scenario without running it")
    scenario_args(chk)
    chk.set_defaults(func=cmd_check)

    mjx = sub.add_parser("export-mjcf", help="write a scenario's team as MuJoCo MJCF")
    scenario_args(mjx)
    mjx.add_argument("--out", required=True, help="the MJCF file to write, e.g. team.xml")
    mjx.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    mjx.set_defaults(func=cmd_export_mjcf)

    from quadmanip.sweep.commands import add_sweep_commands

    add_sweep_commands(sub)
    from quadmanip.analysis.commands import add_animate_command

    add_animate_command(sub)
    return parser


def _version() -> str:
    from quadmanip.version import __version__

    return f"quadmanip {__version__}"


def main(argv: list[str] | None = None) -> int:
    warnings.formatwarning = _warning_line  # type: ignore[assignment]
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except QuadmanipInputError as exc:
        print(f"quadmanip: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("quadmanip: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
