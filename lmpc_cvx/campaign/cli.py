"""``lmpc-cvx campaign run | status | report``.

``run SPEC --out DIR [--workers N] [--scheduler ADDRESS] [--samples N]``: compute the runs not yet
in DIR (SPEC is a TOML/JSON file or a built-in campaign's name); ``status DIR``: how many runs are
finished, failed, missing; ``report DIR [--json PATH] [--no-figures]``: the statistics per
condition and controller, and the figures in ``DIR/report/``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_parser(sub: Any, positive_int: Any) -> None:
    """Add the ``campaign`` command and its subcommands to the ``lmpc-cvx`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``lmpc-cvx``.
    positive_int : callable
        The argparse type of an integer >= 1.
    """
    p = sub.add_parser("campaign", help="Monte Carlo campaigns: run, status, report")
    csub = p.add_subparsers(dest="campaign_command", metavar="{run,status,report}", required=True)
    r = csub.add_parser("run", help="run a campaign (resumes an interrupted one)")
    r.add_argument("spec", help="a TOML or JSON spec file, or a built-in campaign (robustness, demo)")
    r.add_argument("--out", required=True, help="the campaign directory")
    r.add_argument("--workers", type=positive_int, default=None, help="local processes (default: the cores)")
    r.add_argument(
        "--scheduler",
        default=None,
        help="run on Dask: tcp://HOST:PORT of a scheduler, or 'local' for a LocalCluster of --workers",
    )
    r.add_argument("--samples", type=positive_int, default=None, help="Monte Carlo samples (overrides the spec)")
    r.add_argument("--retry-failed", action="store_true", help="compute failed runs again")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    s = csub.add_parser("status", help="finished, failed and missing runs of a campaign directory")
    s.add_argument("dir", help="the campaign directory")
    q = csub.add_parser("report", help="statistics and figures of a campaign directory")
    q.add_argument("dir", help="the campaign directory")
    q.add_argument("--json", default=None, metavar="PATH", help="write the report as JSON")
    q.add_argument("--no-figures", action="store_true", help="skip the figures")


def command(args: argparse.Namespace) -> int:
    """Run ``lmpc-cvx campaign ...``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    int
        The exit code (0).
    """
    from . import Campaign, status

    if args.campaign_command == "run":
        campaign = Campaign.load(args.spec)
        if args.samples is not None:
            campaign = campaign.with_samples(args.samples)
        runs = len(campaign.runs())
        where = f"Dask scheduler {args.scheduler}" if args.scheduler else "local processes"
        print(f"campaign {campaign.spec.name}: {runs} runs on {where}, results in {args.out}")
        stats = campaign.run(
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.quiet,
            retry_failed=args.retry_failed,
        )
        print(
            f"{stats.computed} computed, {stats.skipped} already done, {stats.failed} failed "
            f"in {stats.wall_s:.1f} s; table: {stats.table}"
        )
        return 0
    if args.campaign_command == "status":
        st = status(args.dir)
        print(
            f"campaign {st['name']}: {st['finished']}/{st['runs']} runs finished "
            f"({st['ok']} ok, {st['failed']} failed), {st['missing']} missing"
        )
        return 0
    return _report(args)


def _normalize_conditions(report: dict[str, Any]) -> None:
    """Condition values in their spec types: integers as integers, a parameter a run does not take as null."""
    import math

    from .spec import PARAMETERS

    for group in report.get("groups", []):
        condition = group.get("condition", {})
        for name, value in condition.items():
            if isinstance(value, float) and math.isnan(value):
                condition[name] = None
            elif name in PARAMETERS and PARAMETERS[name][0] == "int" and isinstance(value, float):
                condition[name] = int(value)


def _report(args: argparse.Namespace) -> int:
    from ..io import check_output_dir, check_output_path, write_json_atomic
    from .report import format_report, summarize, write_figures
    from .spec import parse_spec
    from .store import CampaignStore

    if args.json is not None:
        check_output_path(args.json)
    store = CampaignStore(args.dir, writable=False)  # the report reads; only its figures are written
    if not args.no_figures:
        check_output_dir(store.root / "report")
    info = store.info()
    spec = parse_spec(info["spec"], source=str(Path(args.dir) / "campaign.json"))
    runs = spec.runs()
    table = store.table([r.key for r in runs], [*spec.grid, *spec.random], {r.key: r for r in runs})
    grid = list(spec.grid)
    report = summarize(table, grid)
    report["campaign"] = spec.name
    _normalize_conditions(report)
    print(format_report(report))
    if args.json is not None:
        print(f"wrote {write_json_atomic(args.json, report)}")
    if not args.no_figures:
        paths = write_figures(table, grid, store.root / "report")
        print(f"wrote {len(paths)} figures in {store.root / 'report'}")
    return 0
