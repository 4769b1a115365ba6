"""The ``lmpc-cvx`` command line.

``lmpc-cvx simulate``   one closed-loop run of a named scenario
``lmpc-cvx scenarios``  list the scenarios
``lmpc-cvx backends``   list the QP backends with their versions
``lmpc-cvx reproduce``  the paper's scenarios, backstepping vs LMPC, Tables I-II
``lmpc-cvx bench``      backstepping, the LMPC on every backend and the NMPC side by side
``lmpc-cvx compare``    every backend on the QPs of a paper run, and the QP-vs-NLP gap

Bad input answers with exit code 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from .errors import LmpcError


def _add_simulate(sub: Any) -> None:
    from .factory import controller_names
    from .scenarios import scenario_names

    p = sub.add_parser("simulate", help="run one closed loop on a named scenario")
    p.add_argument("--scenario", required=True, help=f"one of: {', '.join(scenario_names())}")
    p.add_argument("--controller", default="backstepping", help=f"one of: {', '.join(controller_names())}")
    p.add_argument("--backend", default=None, help="QP backend of the LMPC (see `lmpc-cvx backends`)")
    p.add_argument("--steps", type=int, default=None, help="number of steps (default: the scenario's)")
    p.add_argument("--horizon", type=int, default=None, help="LMPC/NMPC prediction horizon N")
    p.add_argument("--json", default=None, metavar="PATH", help="write the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .errors import SimulationError
    from .factory import run_scenario
    from .reproduce import _progress_factory
    from .scenarios import scenario

    sc = scenario(args.scenario)
    options: dict[str, Any] = {}
    if args.backend is not None:
        if args.controller != "lmpc":
            raise _usage(f"--backend applies to --controller lmpc, not {args.controller!r}")
        options["backend"] = args.backend
    if args.horizon is not None:
        if args.controller not in ("lmpc", "nmpc"):
            raise _usage(f"--horizon applies to --controller lmpc or nmpc, not {args.controller!r}")
        options["horizon"] = args.horizon
    steps = sc.steps if args.steps is None else args.steps
    try:
        result = run_scenario(
            sc, args.controller, steps=steps, progress=_progress_factory(not args.quiet)(sc.name, steps), **options
        )
    except SimulationError as exc:
        if args.json and exc.result is not None:
            exc.result.to_json(args.json)  # type: ignore[attr-defined]
            raise SimulationError(f"{exc} (the steps before it are in {args.json})") from exc
        raise
    label = args.controller + (f" [{result.backend}]" if result.backend else "")
    print(f"scenario {sc.name}: {sc.description}")
    print(f"controller {label}, {result.steps} steps of {result.dt:g} s")
    print(f"{'MSE':>8} {'x [m^2]':>10} {'y [m^2]':>10} {'psi [rad^2]':>12}")
    m = result.mse
    print(f"{'':>8} {m['x']:10.4f} {m['y']:10.4f} {m['psi']:12.4f}")
    print(f"max |thrust| = {result.max_abs_thrust:.1f} N, fallbacks: {sum(result.fallbacks.values())}")
    if args.json:
        path = result.to_json(args.json)
        print(f"wrote {path}")
    return 0


class _UsageError(LmpcError):
    pass


def _usage(message: str) -> _UsageError:
    return _UsageError(message)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import scenario, scenario_names

    for name in scenario_names():
        sc = scenario(name)
        print(f"{name:24s} {sc.steps:4d} steps  {sc.description}")
    return 0


def _cmd_backends(args: argparse.Namespace) -> int:
    import solvers

    installed = set(solvers.available_backends())
    versions = solvers.backend_versions()
    for name in solvers.all_backends():
        state = "installed" if name in installed else "missing"
        print(f"{name:16s} {state:9s} {versions.get(name) or ''}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import importlib.util

    from .reproduce import reproduce

    nmpc = not args.no_nmpc and importlib.util.find_spec("casadi") is not None
    reproduce(out=args.out, backend=args.backend, progress=not args.quiet, nmpc=nmpc, figures=not args.no_figures)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench, format_bench
    from .reproduce import _progress_factory
    from .simulation import write_json_atomic

    backends = args.backends.split(",") if args.backends else None
    data = bench(args.scenario, backends=backends, nmpc=not args.no_nmpc, steps=args.steps,
                 progress=_progress_factory(not args.quiet))
    print(format_bench(data))
    if args.json:
        print(f"wrote {write_json_atomic(args.json, data)}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare, format_compare
    from .simulation import write_json_atomic

    backends = args.backends.split(",") if args.backends else None
    data = compare(args.scenario, backends=backends, steps=args.steps, stride=args.stride, nmpc=not args.no_nmpc,
                   progress=not args.quiet)
    print(format_compare(data))
    if args.json:
        print(f"wrote {write_json_atomic(args.json, data)}")
    return 0


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _cmd_roa(args: argparse.Namespace) -> int:
    import numpy as np

    from ._validation import as_positive
    from .scenarios import scenario
    from .theory import DEFAULT_GAINS, format_region, region_of_attraction, roa_versus_gains

    kp, kd = as_positive("--kp", args.kp), as_positive("--kd", args.kd)
    sc = scenario(args.scenario)
    span = (0.0, sc.steps * sc.dt)
    model, traj = sc.model, sc.trajectory
    roa = region_of_attraction(model, traj, kp, kd, span=span, x0=np.asarray(sc.x0))
    printed = region_of_attraction(model, traj, kp, kd, span=span, x0=np.asarray(sc.x0), printed=True)
    table = roa_versus_gains(model, traj, DEFAULT_GAINS, span=span)
    printed_table = roa_versus_gains(model, traj, DEFAULT_GAINS, span=span, printed=True)
    print(f"scenario {sc.name}: {sc.description}")
    print(format_region(roa, printed=printed, table=table, printed_table=printed_table))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lmpc-cvx``."""
    parser = _Parser(prog="lmpc-cvx", description="Lyapunov-based MPC of the Falcon AUV as QPs.")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate(sub)
    sub.add_parser("scenarios", help="list the named scenarios")
    sub.add_parser("backends", help="list the QP backends and their versions")
    p = sub.add_parser("reproduce", help="reproduce the paper's scenarios, figures and Tables I-II")
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--backend", default=None, help="QP backend of the LMPC (default: the fastest installed)")
    p.add_argument("--no-nmpc", action="store_true", help="leave out the nonlinear MPC reference (run by default "
                   "when CasADi is installed)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    for cmd, text, default in (
        ("bench", "time backstepping, the LMPC on every backend and the NMPC in one process", "paper-case1-disturbed"),
        ("compare", "compare the backends on the QPs of a paper run", "paper-case2-disturbed"),
    ):
        p = sub.add_parser(cmd, help=text)
        p.add_argument("--scenario", default=default, help=f"scenario (default: {default})")
        p.add_argument("--backends", default=None, help="comma-separated backends (default: all installed)")
        p.add_argument("--steps", type=int, default=None, help="number of steps (default: the scenario's)")
        p.add_argument("--no-nmpc", action="store_true", help="leave out the nonlinear reference")
        p.add_argument("--json", default=None, metavar="PATH", help="write the results as JSON")
        if cmd == "compare":
            p.add_argument("--stride", type=int, default=3, help="use every STRIDE-th step's QP (default: 3)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    p = sub.add_parser("roa", help="the guaranteed region of attraction (42) of Theorem 1 for a scenario")
    p.add_argument("--scenario", required=True, help="a scenario name (see `lmpc-cvx scenarios`)")
    p.add_argument("--kp", type=float, default=1.0, help="Kp = kp I (default: 1, the paper's)")
    p.add_argument("--kd", type=float, default=1.0, help="Kd = kd I (default: 1, the paper's)")
    return parser


_COMMANDS = {
    "simulate": _cmd_simulate,
    "scenarios": _cmd_scenarios,
    "backends": _cmd_backends,
    "reproduce": _cmd_reproduce,
    "bench": _cmd_bench,
    "compare": _cmd_compare,
    "roa": _cmd_roa,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lmpc-cvx`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except (LmpcError, ValueError, ImportError) as exc:
        print(f"lmpc-cvx {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lmpc-cvx {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
