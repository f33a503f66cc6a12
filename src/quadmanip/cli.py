"""Simulate and control teams of aerial manipulators.

Start with `quadmanip scenarios` and `quadmanip run example1`.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tomllib
import warnings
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
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise QuadmanipInputError(
                f"--set {item!r}: expected FIELD=VALUE, e.g. --set graph.weight=0.5"
            )
        try:
            out[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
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
    return load_scenario(
        args.scenario, overrides=overrides or None, strict=args.strict,
        agents=getattr(args, "agents", None),
    )


def _progress_bar(total: float, enabled: bool) -> tuple[Any, Any]:
    from tqdm import tqdm

    bar = tqdm(
        total=round(total, 3),
        unit="s sim",
        disable=not enabled,
        dynamic_ncols=True,
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s sim [{elapsed}<{remaining}, {rate_fmt}]",
    )
    state = {"t": 0.0}

    def update(t: float) -> None:
        if t - state["t"] >= 0.01 * total or t >= total:
            bar.update(round(t - state["t"], 3))
            state["t"] = t

    return bar, update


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
    from quadmanip.io.results import check_out_dir, write_run
    from quadmanip.sim import simulate

    scenario = _load(args)
    out = Path(args.out) if args.out else Path("results") / scenario.name
    check_out_dir(out, overwrite=args.overwrite)
    bar, update = _progress_bar(scenario.duration, not args.quiet)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    from quadmanip.io.stream import stream_for

    sink = stream_for(scenario, out)  # output.stream: samples go to the file as they come
    try:
        result = simulate(scenario, progress=update, sink=sink)
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
    with _DeferSignals() as deferred:  # a second Ctrl-C must not cut the writing short
        files = write_run(
            result, out, overwrite=True, figures=scenario.output.figures and not args.no_figures
        )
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
        "formation_error_final",
        "formation_time",
        "max_tilt_deg",
        "rotor_thrust_min",
        "rotor_thrust_max",
        "joint_error_final",
        "joint_time",
    ]
    print(f"{scenario.name}: wrote {out}/")
    for key in keys:
        value = summary.get(key)
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"  {key:24s} {value}")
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
    print(
        f"{args.scenario}: ok ({scenario.name}: {scenario.n_agents} agents, "
        f"{scenario.duration:g} s, robot {scenario.robot.preset})"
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
        p.add_argument("--agents", type=int, metavar="N",
                       help="team size of a generated scenario (swarm)")

    run = sub.add_parser("run", help="simulate a scenario and write its results")
    scenario_args(run)
    run.add_argument("--out", help="output directory (default results/NAME)")
    run.add_argument("--overwrite", action="store_true", help="replace an earlier run in --out")
    run.add_argument("--duration", type=float, help="override the scenario's duration (s)")
    run.add_argument("--no-figures", action="store_true", help="skip figures/")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--log-every", type=float, metavar="DT",
                     help="log one sample every DT seconds (output.sample_dt)")
    run.add_argument("--animate", choices=["mp4", "gif", "html"], metavar="FORMAT",
                     help="also write OUT/animation.FORMAT (mp4, gif or html)")
    run.set_defaults(func=cmd_run)

    lst = sub.add_parser("scenarios", help="list the built-in scenarios")
    lst.set_defaults(func=cmd_scenarios)

    chk = sub.add_parser("check", help="validate a scenario without running it")
    scenario_args(chk)
    chk.set_defaults(func=cmd_check)

    from quadmanip.sweep.commands import add_sweep_commands
    add_sweep_commands(sub)
    from quadmanip.analysis.commands import add_animate_command
    add_animate_command(sub)
    return parser


def _version() -> str:
    from quadmanip import __version__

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
