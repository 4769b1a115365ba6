"""The ``lmpc-cvx`` command line.

``lmpc-cvx simulate``   one closed-loop run of a named scenario
``lmpc-cvx scenarios``  list the scenarios
``lmpc-cvx backends``   list the QP backends with their versions
``lmpc-cvx reproduce``  the paper's scenarios, backstepping vs LMPC, Tables I-II
``lmpc-cvx bench``      backstepping, the LMPC on every backend and the NMPC side by side
``lmpc-cvx bench-table`` the README's speed table from a ``bench --json`` file
``lmpc-cvx compare``    every backend on the QPs of a paper run, and the QP-vs-NLP gap
``lmpc-cvx campaign``   Monte Carlo campaigns: ``run SPEC --out DIR``, ``status DIR``, ``report DIR``
``lmpc-cvx hpipm-library`` HPIPM on a BLASFEO built for AVX2: ``status``, ``install``, ``remove``

Exit codes: 0 on success; 2 on any user error (bad option or value, unknown name, an
output path that cannot be written, a simulation that cannot continue, not enough
memory), with one line on stderr and no traceback; 130 when interrupted (Ctrl-C).
Output paths (``--json``, ``--out``, ``--plot``) are checked before the computation starts.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from .errors import LmpcError, OutputFileError


def _steps_arg(text: str) -> int:
    """``--steps``: an integer from 1 to :data:`~lmpc_cvx.sim.loop.MAX_STEPS`."""
    from .sim import MAX_STEPS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if not 1 <= value <= MAX_STEPS:
        raise argparse.ArgumentTypeError(f"must be an integer from 1 to {MAX_STEPS}, got {text!r}")
    return value


def _positive_int_arg(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def _backends_arg(text: str) -> list[str]:
    """``--backends``: comma-separated names of installed QP backends."""
    from .experiments.checks import check_backends

    names = [name.strip() for name in text.split(",")]
    if any(not name for name in names):
        raise argparse.ArgumentTypeError(f"empty backend name in {text!r}")
    try:
        return check_backends(names)
    except (LmpcError, ImportError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _methods_arg(text: str) -> list[str]:
    """``--methods``: comma-separated NMPC methods (``ipopt``, ``sqpmethod``, ``fatrop``)."""
    from .experiments.checks import check_methods

    names = [name.strip() for name in text.split(",")]
    if any(not name for name in names):
        raise argparse.ArgumentTypeError(f"empty method name in {text!r}")
    try:
        return check_methods(names)
    except LmpcError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _horizons_arg(text: str) -> list[int]:
    """``--horizons``: comma-separated horizons N, each an integer from 1 to the longest accepted."""
    from .experiments.bench import check_horizons

    values = []
    for item in text.split(","):
        try:
            values.append(int(item.strip()))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"each horizon must be an integer, got {item.strip()!r} in {text!r}"
            ) from None
    try:
        return check_horizons(values) or []
    except LmpcError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _forms_arg(text: str) -> list[str]:
    """``--forms``: comma-separated LMPC forms (``condensed``, ``sparse``)."""
    from .experiments.bench import check_forms

    names = [name.strip() for name in text.split(",")]
    if any(not name for name in names):
        raise argparse.ArgumentTypeError(f"empty form name in {text!r}")
    try:
        return check_forms(names) or []
    except LmpcError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _method_arg(text: str) -> str:
    """``--method``: an NMPC method (``ipopt``, ``sqpmethod``, ``fatrop``)."""
    from .control.nlp import METHODS
    from .settings import check_name

    try:
        check_name("method", text, METHODS)
    except LmpcError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _check_file(option: str, path: str) -> None:
    """Refuse an output file that could not be written, before the computation."""
    from .io import check_output_path

    try:
        check_output_path(path)
    except OutputFileError as exc:
        raise _usage(f"{option}: {exc}") from None


def _write_json(option: str, path: str, data: Any) -> str:
    """Write ``data`` to ``path``; a refused path is a usage error naming ``option``."""
    from .io import write_json_atomic

    try:
        return str(write_json_atomic(path, data))
    except OutputFileError as exc:
        raise _usage(f"{option}: {exc}") from None


def _add_simulate(sub: Any) -> None:
    from .factory import controller_names
    from .scenarios import scenario_names

    p = sub.add_parser("simulate", help="run one closed loop on a named scenario")
    p.add_argument("--scenario", required=True, help=f"one of: {', '.join(scenario_names())}")
    p.add_argument("--controller", default="backstepping", help=f"one of: {', '.join(controller_names())}")
    p.add_argument("--backend", default=None, help="QP backend of the LMPC (see `lmpc-cvx backends`)")
    p.add_argument("--steps", type=_steps_arg, default=None, help="number of steps (default: the scenario's)")
    p.add_argument("--horizon", type=int, default=None, help="LMPC/NMPC prediction horizon N")
    p.add_argument(
        "--method", type=_method_arg, default=None, help="NLP method of the NMPC: ipopt (default), sqpmethod or fatrop"
    )
    p.add_argument("--json", default=None, metavar="PATH", help="write the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .errors import SimulationError
    from .experiments.reproduce import progress_factory
    from .factory import run_scenario
    from .scenarios import scenario
    from .sim import SimulationResult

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
    if args.method is not None:
        if args.controller != "nmpc":
            raise _usage(f"--method applies to --controller nmpc, not {args.controller!r}")
        options["method"] = args.method
    steps = sc.steps if args.steps is None else args.steps
    if args.json is not None:
        _check_file("--json", args.json)
    try:
        result = run_scenario(
            sc, args.controller, steps=steps, progress=progress_factory(not args.quiet)(sc.name, steps), **options
        )
    except SimulationError as exc:
        partial = exc.result
        if args.json is not None and isinstance(partial, SimulationResult):
            _write_json("--json", args.json, partial.to_dict())
            raise SimulationError(f"{exc} (the {partial.steps} steps before it are in {args.json})", partial) from exc
        raise
    label = args.controller + (f" [{result.backend}]" if result.backend else "")
    print(f"scenario {sc.name}: {sc.description}")
    print(f"controller {label}, {result.steps} steps of {result.dt:g} s")
    print(f"{'MSE':>8} {'x [m^2]':>10} {'y [m^2]':>10} {'psi [rad^2]':>12}")
    m = result.mse
    print(f"{'':>8} {m['x']:10.4f} {m['y']:10.4f} {m['psi']:12.4f}")
    print(f"max |thrust| = {result.max_abs_thrust:.1f} N, fallbacks: {sum(result.fallbacks.values())}")
    if args.json is not None:
        print(f"wrote {_write_json('--json', args.json, result.to_dict())}")
    return 0


class _UsageError(LmpcError):
    pass


def _usage(message: str) -> _UsageError:
    return _UsageError(message)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import scenario, scenario_names

    names = scenario_names()
    width = max(len(n) for n in names)
    print(f"{'scenario':{width}s} {'vehicle':14s} {'steps':>5s} {'dt [s]':>6s}  description")
    for name in names:
        sc = scenario(name)
        print(f"{name:{width}s} {sc.vehicle:14s} {sc.steps:5d} {sc.dt:6g}  {sc.description}")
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

    from .experiments.reproduce import reproduce
    from .io import check_output_dir

    try:
        check_output_dir(args.out)
    except OutputFileError as exc:
        raise _usage(f"--out: {exc}") from None
    nmpc = not args.no_nmpc and importlib.util.find_spec("casadi") is not None
    reproduce(out=args.out, backend=args.backend, progress=not args.quiet, nmpc=nmpc, figures=not args.no_figures)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .experiments.bench import bench
    from .experiments.benchtable import format_bench
    from .experiments.reproduce import progress_factory

    if args.json is not None:
        _check_file("--json", args.json)
    if args.plot is not None:
        from .experiments.benchplot import check_plotting

        _check_file("--plot", args.plot)
        check_plotting()
    names = args.scenario if args.scenario == "all" else [n.strip() for n in args.scenario.split(",")]
    data = bench(
        names,
        backends=args.backends,
        nmpc=not args.no_nmpc,
        methods=args.methods,
        steps=args.steps,
        rounds=args.rounds,
        horizons=args.horizons,
        forms=args.forms,
        progress=progress_factory(not args.quiet),
    )
    print(format_bench(data))
    if args.json is not None:
        print(f"wrote {_write_json('--json', args.json, data)}")
    if args.plot is not None:
        from .experiments.benchplot import plot_horizons

        print(f"wrote {plot_horizons(data, args.plot)}")
    return 0


def _cmd_bench_table(args: argparse.Namespace) -> int:
    from .experiments.bench import BENCH_SCHEMA, READABLE_SCHEMAS
    from .experiments.benchfile import check_bench
    from .experiments.benchtable import speed_table, update_readme
    from .io import read_json

    data = read_json(args.file)
    if not isinstance(data, dict) or data.get("schema") not in READABLE_SCHEMAS:
        raise _usage(f"{args.file}: not a benchmark file of schema {BENCH_SCHEMA} (or an earlier one it reads)")
    data = check_bench(data, str(args.file))
    if args.readme is None:
        print(speed_table(data))
    else:
        print(f"wrote {update_readme(args.readme, data)}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .experiments.compare import compare, format_compare

    if args.json is not None:
        _check_file("--json", args.json)
    data = compare(
        args.scenario,
        backends=args.backends,
        steps=args.steps,
        stride=args.stride,
        nmpc=not args.no_nmpc,
        methods=args.methods,
        progress=not args.quiet,
    )
    print(format_compare(data))
    if args.json is not None:
        print(f"wrote {_write_json('--json', args.json, data)}")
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


def _add_reproduce(sub: Any) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's scenarios, figures and Tables I-II")
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--backend", default=None, help="QP backend of the LMPC (default: the fastest installed)")
    nmpc = "leave out the nonlinear MPC reference (run by default when CasADi is installed)"
    p.add_argument("--no-nmpc", action="store_true", help=nmpc)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lmpc-cvx``."""
    parser = _Parser(
        prog="lmpc-cvx", description="Lyapunov-based MPC of planar marine vehicles (the Falcon AUV and others) as QPs."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate(sub)
    sub.add_parser("scenarios", help="list the named scenarios")
    sub.add_parser("backends", help="list the QP backends and their versions")
    _add_reproduce(sub)
    for cmd, text, default in (
        ("bench", "time backstepping, the LMPC on every backend and the NMPC in one process", "paper-case1-disturbed"),
        ("compare", "compare the backends on the QPs of a paper run", "paper-case2-disturbed"),
    ):
        p = sub.add_parser(cmd, help=text)
        more = "; for bench also comma-separated names or 'all' (both paper cases and the presets)"
        p.add_argument(
            "--scenario", default=default, help=f"scenario (default: {default}){more if cmd == 'bench' else ''}"
        )
        p.add_argument(
            "--backends", type=_backends_arg, default=None, help="comma-separated backends (default: all installed)"
        )
        p.add_argument("--steps", type=_steps_arg, default=None, help="number of steps (default: the scenario's)")
        p.add_argument("--no-nmpc", action="store_true", help="leave out the nonlinear reference")
        p.add_argument(
            "--methods",
            type=_methods_arg,
            default=None,
            help="comma-separated NLP methods of the NMPC (default: ipopt,fatrop; fatrop when CasADi has it)",
        )
        p.add_argument("--json", default=None, metavar="PATH", help="write the results as JSON")
        if cmd == "compare":
            p.add_argument(
                "--stride", type=_positive_int_arg, default=3, help="use every STRIDE-th step's QP (default: 3)"
            )
        else:
            p.add_argument(
                "--rounds",
                type=_positive_int_arg,
                default=3,
                help="runs of every contender per scenario, taking turns; their step times pooled (default: 3)",
            )
            p.add_argument(
                "--horizons",
                type=_horizons_arg,
                default=None,
                help="comma-separated horizons N, every contender at each (default: the scenario's)",
            )
            p.add_argument(
                "--forms",
                type=_forms_arg,
                default=None,
                help="comma-separated LMPC forms, every backend in each it takes: condensed, sparse"
                " (default: the form form='auto' gives it at the horizon)",
            )
            plot = "write a log-log figure of the step time against N per contender (PNG; needs matplotlib)"
            p.add_argument("--plot", default=None, metavar="PATH", help=plot)
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    p = sub.add_parser("bench-table", help="the README's speed table from a `bench --json` file")
    p.add_argument("file", help="a JSON file written by `lmpc-cvx bench --json`")
    p.add_argument("--readme", default=None, metavar="PATH", help="replace the speed table of this README")
    p = sub.add_parser("roa", help="the guaranteed region of attraction (42) of Theorem 1 for a scenario")
    p.add_argument("--scenario", required=True, help="a scenario name (see `lmpc-cvx scenarios`)")
    p.add_argument("--kp", type=float, default=1.0, help="Kp = kp I (default: 1, the paper's)")
    p.add_argument("--kd", type=float, default=1.0, help="Kd = kd I (default: 1, the paper's)")
    from .campaign.cli import add_parser as add_campaign
    from .library_cli import add_parser as add_library

    add_campaign(sub, _positive_int_arg)
    add_library(sub)
    return parser


def _cmd_campaign(args: argparse.Namespace) -> int:
    from .campaign.cli import command

    return command(args)


def _cmd_hpipm_library(args: argparse.Namespace) -> int:
    from .library_cli import command as library_command

    return library_command(args)


_COMMANDS = {
    "simulate": _cmd_simulate,
    "scenarios": _cmd_scenarios,
    "backends": _cmd_backends,
    "reproduce": _cmd_reproduce,
    "bench": _cmd_bench,
    "bench-table": _cmd_bench_table,
    "compare": _cmd_compare,
    "roa": _cmd_roa,
    "campaign": _cmd_campaign,
    "hpipm-library": _cmd_hpipm_library,
}


def _one_line(exc: BaseException) -> str:
    """The exception's message on one line (its type's name if it has none)."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lmpc-cvx`` console script.

    Parameters
    ----------
    argv : sequence of str or None
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 on success, 2 on a user error (one line on stderr), 130 when
        interrupted.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (already printed on one line), --help
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        return _COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print(f"lmpc-cvx {args.command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError as exc:
        detail = _one_line(exc)
        detail = "" if detail == "MemoryError" else f": {detail}"
        print(f"lmpc-cvx {args.command}: error: out of memory{detail}", file=sys.stderr)
        return 2
    except (LmpcError, ValueError, ImportError, OSError) as exc:
        print(f"lmpc-cvx {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
