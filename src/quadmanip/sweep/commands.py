"""``quadmanip sweep`` and ``quadmanip sweep-plot`` (registered by the main command line)."""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Any

from quadmanip.errors import QuadmanipInputError

EXIT_INTERRUPTED = 130

__all__ = ["add_sweep_commands", "cmd_sweep", "cmd_sweep_plot"]


def _positive_int(text: str) -> int:
    from quadmanip.sweep.spec import MAX_WORKERS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ 1, got {text!r}") from None
    if not 1 <= value <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(
            f"expected a whole number from 1 to {MAX_WORKERS}, got {value}"
        )
    return value


def add_sweep_commands(subparsers: Any) -> None:
    """Register ``sweep`` and ``sweep-plot`` on the main parser's subparsers object."""
    sweep = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep / Monte Carlo campaign on Dask",
        description="Run every point of a sweep file (docs/sweeps.md) on an embedded Dask "
        "LocalCluster or an existing Dask cluster. Started again with the same command, it "
        "skips the runs already finished in --out; a folder that holds another sweep is "
        "refused unless --overwrite.",
    )
    sweep.add_argument("sweep_file", metavar="SWEEP.toml", help="the sweep file")
    sweep.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder: runs/<run_id>.json rows and runs.parquet",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="an existing Dask scheduler, e.g. tcp://HOST:8786 (default: the "
        "sweep file's [execution] scheduler, else a LocalCluster)",
    )
    sweep.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="LocalCluster worker processes (default: one per core)",
    )
    sweep.add_argument(
        "--overwrite",
        action="store_true",
        help="run into a folder that holds another sweep (replacing its table)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=cmd_sweep)

    plot = subparsers.add_parser(
        "sweep-plot",
        help="plot a metric of a sweep over its swept fields",
        description="A heatmap of METRIC over --x and --y, or a line plot over --x only; "
        "repetitions are averaged. METRIC 'status' shows how the runs ended.",
    )
    plot.add_argument("dir", metavar="DIR", help="a sweep output folder (quadmanip sweep --out)")
    plot.add_argument("--x", required=True, metavar="FIELD", help="swept field on the x axis")
    plot.add_argument("--y", metavar="FIELD", help="swept field on the y axis (a heatmap)")
    plot.add_argument(
        "--metric",
        default="formation_time",
        metavar="METRIC",
        help="a numeric column (default formation_time) or 'status'",
    )
    plot.add_argument(
        "--where",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="keep only runs with this value (repeatable)",
    )
    plot.add_argument("--out", metavar="PNG", help="output file (default DIR/sweep_METRIC.png)")
    plot.set_defaults(func=cmd_sweep_plot)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def cmd_sweep(args: argparse.Namespace) -> int:
    from quadmanip.sweep.execute import FAILED_STATUSES, run_sweep
    from quadmanip.sweep.spec import load_sweep

    spec = load_sweep(args.sweep_file)
    if not spec.runs:
        raise QuadmanipInputError(f"{args.sweep_file}: the sweep has no runs")
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        outcome = run_sweep(
            spec,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            progress=not args.quiet,
            overwrite=args.overwrite,
        )
    except KeyboardInterrupt:
        print(
            f"quadmanip: interrupted; finished rows are in {args.out}/runs.parquet — run "
            "the same command again to finish the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
    counts = ", ".join(f"{n} {status}" for status, n in sorted(outcome.counts.items()))
    print(
        f"{spec.name}: {outcome.finished}/{outcome.total} runs ({counts}); "
        f"{outcome.ran} ran now, {outcome.skipped} already done"
    )
    print(f"  table: {outcome.table}")
    failed = sum(
        n
        for status, n in outcome.counts.items()
        if status in (*FAILED_STATUSES, "timeout", "stalled")
    )
    unphysical = outcome.counts.get("unphysical", 0)
    if unphysical:
        from quadmanip.sim.monitor import TIME_SCALE_FLOOR

        print(
            f"  {unphysical} run(s) unphysical (the closed loop's time scale fell below "
            f"{TIME_SCALE_FLOOR * 1e6:g} µs): the 'message' column names the agent and what "
            "its controller commanded"
        )
    if failed:
        print(
            f"  {failed} run(s) failed, stalled or timed out: see the 'message' column",
            file=sys.stderr,
        )
    if outcome.lost:
        print(
            f"quadmanip: {outcome.lost} run(s) were lost with the cluster; run the same "
            "command again to finish them",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_sweep_plot(args: argparse.Namespace) -> int:
    from quadmanip.sweep.plot import sweep_plot

    path = sweep_plot(
        args.dir, x=args.x, y=args.y, metric=args.metric, out=args.out, where=args.where
    )
    print(f"wrote {path}")
    return 0
