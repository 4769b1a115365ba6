"""Problem (12) compiled by cvxpygen: generated once per structure, cached, called directly.

``LMPC(..., backend="cvxpygen")`` (extra ``[codegen]``; a C compiler is needed) has cvxpygen
generate C code for the DPP problem of :mod:`lmpc_cvx.formulation.dpp` (with the user's
constraints) and build it into a Python extension, once per problem structure:

* the folder is keyed by a digest of the structure (the canonical problem data at fixed
  pseudo-random parameter values, which differ between structures with probability one, the
  parameters' and variables' names and shapes, the settings and the versions of cvxpy and
  cvxpygen), under :func:`cache_root` (``$LMPC_CVX_CACHE`` or ``~/.cache/lmpc_cvx``), so
  that later runs and other processes load it;
* a build is done in a private folder renamed into place, under a file lock, so that two
  processes building the same structure at once build it once and never load half a build;
* every step writes the parameters from the kernels' numbers into one vector and calls the
  generated module once (``lmpc_solve``, a binding added to the generated code that passes
  the vector to the generated ``cpg_update_*`` functions and returns the solution in another),
  not cvxpygen's Python wrapper, which validates through cvxpy and resets the solver's
  settings on each call, nor its binding, which converts each parameter entry by entry;
  OSQP's settings are set once, at load.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from solvers.qp import Status

from .._validation import FloatArray
from ..errors import BackendUnavailableError, InvalidArgumentError
from ..formulation.dpp import Problem12, StepData

__all__ = ["OSQP_STATUS", "GeneratedSolver", "cache_root", "structure_key"]

#: OSQP's status texts (as the generated code reports them) as the neutral statuses
OSQP_STATUS = {
    "solved": Status.OPTIMAL,
    "solved inaccurate": Status.OPTIMAL_INACCURATE,
    "primal infeasible": Status.PRIMAL_INFEASIBLE,
    "primal infeasible inaccurate": Status.PRIMAL_INFEASIBLE,
    "dual infeasible": Status.DUAL_INFEASIBLE,
    "dual infeasible inaccurate": Status.DUAL_INFEASIBLE,
    "maximum iterations reached": Status.MAX_ITERATIONS,
    "run time limit reached": Status.TIME_LIMIT,
    "problem non convex": Status.NUMERICAL_ERROR,
}
#: The generated OSQP's settings: those of the native osqp backend (:mod:`solvers.osqp_`), bar
#: polishing, which OSQP's generated code does not have
DEFAULTS = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000}
#: The version of how this module generates and calls the code (part of the key: a cache of an
#: older layout is not loaded)
LAYOUT = 5


def cache_root() -> Path:
    """The folder of the generated solvers: ``$LMPC_CVX_CACHE/cvxpygen`` or ``~/.cache/lmpc_cvx/cvxpygen``.

    Returns
    -------
    Path
        The folder (not created).
    """
    root = os.environ.get("LMPC_CVX_CACHE")
    base = Path(root) if root else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lmpc_cvx"
    return base / "cvxpygen"


def structure_key(problem: Any, settings: dict[str, Any]) -> str:
    """A digest of a DPP problem's structure and the generated solver's settings.

    Parameters
    ----------
    problem : cvxpy.Problem
        The problem (its parameter values are restored afterwards).
    settings : dict
        The solver's settings.

    Returns
    -------
    str
        24 hexadecimal digits.
    """
    import cvxpy as cp
    import cvxpygen
    import scipy.sparse as sp

    digest = hashlib.sha256()
    versions = f"layout {LAYOUT}, cvxpy {cp.__version__}, cvxpygen {getattr(cvxpygen, '__version__', '?')}"
    versions += f", {sorted(settings.items())}"
    digest.update(versions.encode())
    for item in (*problem.parameters(), *problem.variables()):
        digest.update(f"{type(item).__name__} {item.name()} {item.shape};".encode())
    saved = [(p, p.value) for p in problem.parameters()]
    rng = np.random.default_rng(20181)
    try:
        for p, _ in saved:
            p.value = rng.uniform(0.5, 1.5, p.shape)
        data = problem.get_problem_data(cp.OSQP)[0]
    finally:
        for p, value in saved:
            p.value = value
    for key in sorted(k for k in data if isinstance(k, str)):
        value = data[key]
        if sp.issparse(value):
            value = sp.csc_matrix(value)
            for part in (value.data, value.indices, value.indptr, np.asarray(value.shape)):
                digest.update(np.ascontiguousarray(part).tobytes())
        elif isinstance(value, np.ndarray):
            digest.update(np.ascontiguousarray(value, dtype=float).tobytes())
    return digest.hexdigest()[:24]


def _requirements() -> None:
    """cvxpygen, its build tools and a C compiler, or a clear error."""
    missing = [name for name in ("cvxpygen", "pybind11", "scikit_build_core") if importlib.util.find_spec(name) is None]
    if missing:
        raise BackendUnavailableError(f"backend 'cvxpygen' needs {', '.join(missing)}: pip install 'lmpc-cvx[codegen]'")
    given = os.environ.get("CC", "").split()
    compiler = shutil.which(given[0]) if given else shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if compiler is None:
        raise BackendUnavailableError(
            "backend 'cvxpygen' needs a C compiler to build the generated code: cc, gcc or clang on PATH,"
            f" or $CC (now {os.environ.get('CC')!r})"
        )


def prefix(key: str) -> str:
    """The names' prefix of a generated module: its C and C++ names differ from every other structure's.

    Two modules loaded in one process must not share a C++ type name (pybind11 keeps one
    registry of them per process) nor a C symbol.

    Parameters
    ----------
    key : str
        The structure's :func:`structure_key`.

    Returns
    -------
    str
        ``"s<key>"`` (cvxpygen names the module's classes ``<prefix>_cpg_params``, ...).
    """
    return f"s{key}"


def _rename(folder: Path, name: str) -> None:
    """Name the generated extension module ``name`` instead of ``cpg_module``.

    CPython keeps one extension module per name in a process, so each structure's module
    has a name of its own.
    """
    for path, pattern in (
        ("CMakeLists.txt", r"\bcpg_module\b(?!\.)"),  # the target, not the source file cpg_module.cpp
        ("pyproject.toml", r'(?<=name = ")cpg_module(?=")'),
        ("cpp/src/cpg_module.cpp", r"(?<=PYBIND11_MODULE\()cpg_module(?=,)"),
    ):
        target = folder / path
        text, count = re.subn(pattern, name, target.read_text())
        if count == 0:
            raise BackendUnavailableError(f"backend 'cvxpygen': unexpected generated code (no module name in {path})")
        target.write_text(text)


def layout(items: Any) -> list[tuple[str, int, int]]:
    """Where each parameter (or variable) is in the flat vector of :func:`_binding`: ``(name, offset, size)``.

    Parameters
    ----------
    items : iterable of cvxpy.Parameter or cvxpy.Variable
        In the order of the vector.

    Returns
    -------
    list of tuple
        One ``(name, offset, size)`` each.
    """
    out, offset = [], 0
    for item in items:
        out.append((item.name(), offset, int(item.size)))
        offset += int(item.size)
    return out


def _binding(folder: Path, key: str, params: list[tuple[str, int, int]], variables: list[tuple[str, int, int]]) -> None:
    """Add ``lmpc_solve(values, out)`` to the generated module: all parameters in, the variables out, one call.

    The generated binding takes each parameter as a Python sequence (a conversion per entry,
    tens of microseconds a step); this one reads one float64 vector (the parameters
    flattened in column-major order, at the offsets of ``params``), passes each entry to the
    generated ``cpg_update_<name>``, calls ``cpg_solve`` and writes the primal solution into
    ``out`` (at the offsets of ``variables``); it returns OSQP's status text and iteration count.
    """
    names = prefix(key)
    source = folder / "cpp/src/cpg_module.cpp"
    text = source.read_text()
    needed = [f"{names}_cpg_update_{name}" for name, _, _ in params] + [f"{names}_cpg_solve()", f"{names}_CPG_Prim"]
    missing = [name for name in needed if name not in text]
    if missing:
        raise BackendUnavailableError(
            f"backend 'cvxpygen': unexpected generated code (no {missing[0]} in {source.name})"
        )
    total, count = sum(size for _, _, size in params), sum(size for _, _, size in variables)
    lines = [
        "    using vector = py::array_t<double, py::array::c_style>;",
        '    m.def("lmpc_solve", [](vector values, vector out) {',
        f"        if (values.ndim() != 1 || values.shape(0) != {total} || out.ndim() != 1 || out.shape(0) != {count})",
        f'            throw py::value_error("lmpc_solve takes float64 vectors of {total} and {count} entries");',
        "        auto v = values.unchecked<1>();",
        "        auto o = out.mutable_unchecked<1>();",
    ]
    for name, offset, size in params:
        update = f"{names}_cpg_update_{name}"
        lines.append(
            f"        {update}(v({offset}));"
            if size == 1
            else f"        for (int j = 0; j < {size}; j++) {update}(j, v({offset} + j));"
        )
    lines.append(f"        {names}_cpg_solve();")
    for name, offset, size in variables:
        prim = f"{names}_CPG_Prim.{name}"
        lines.append(
            f"        o({offset}) = {prim};"
            if size == 1
            else f"        for (int j = 0; j < {size}; j++) o({offset} + j) = {prim}[j];"
        )
    lines += [
        f"        return py::make_tuple(std::string({names}_CPG_Info.status), (long) {names}_CPG_Info.iter);",
        "    });",
        "",
    ]
    anchor = '    m.def("solve",'
    if anchor not in text or "#include <pybind11/stl.h>" not in text:
        raise BackendUnavailableError(
            f"backend 'cvxpygen': unexpected generated code (no solve binding in {source.name})"
        )
    text = text.replace("#include <pybind11/stl.h>", "#include <pybind11/stl.h>\n#include <pybind11/numpy.h>", 1)
    source.write_text(text.replace(anchor, "\n".join(lines) + "\n" + anchor, 1))


def _build(problem: Any, folder: Path, key: str) -> None:
    """Generate the code of ``problem`` into ``folder`` and build its extension module there (in place)."""
    from cvxpygen import cpg

    with open(os.devnull, "w") as quiet:
        stdout, sys.stdout = sys.stdout, quiet
        try:
            cpg.generate_code(problem, code_dir=str(folder), solver="OSQP", wrapper=False, prefix=prefix(key))
        finally:
            sys.stdout = stdout
    _rename(folder, f"cpg_{key}")
    _binding(folder, key, layout(_parameters(problem)), layout(_solution(problem)))
    command = [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps", "--no-compile"]
    done = subprocess.run([*command, "--quiet", "--target", ".", "."], cwd=folder, capture_output=True, text=True)
    if done.returncode != 0 or not list(folder.glob(f"cpg_{key}*.so")) + list(folder.glob(f"cpg_{key}*.pyd")):
        raise BackendUnavailableError(
            f"backend 'cvxpygen': building the generated code failed (exit {done.returncode}):\n{done.stderr[-2000:]}"
        )


def _parameters(problem: Any) -> list[Any]:
    """The problem's parameters in the order of :func:`_binding`'s vector (by name)."""
    return sorted(problem.parameters(), key=lambda p: p.name())


def _solution(problem: Any) -> list[Any]:
    """The variables :func:`_binding` writes out: the QP's point (``dx``, ``w``; no slacks)."""
    return sorted((v for v in problem.variables() if v.name() in ("dx", "w")), key=lambda v: v.name())


def built_module(problem: Any, settings: dict[str, Any], root: Path | None = None) -> tuple[Any, Path, float]:
    """The generated module of ``problem``, built first when the cache has none (under a lock).

    Parameters
    ----------
    problem : cvxpy.Problem
        The DPP problem.
    settings : dict
        The solver's settings (part of the key).
    root : Path, optional
        The cache folder; default :func:`cache_root`.

    Returns
    -------
    module : module
        The extension module (``lmpc_solve``, ``set_solver_*``, and cvxpygen's own ``solve``
        with ``<prefix>_cpg_params``; :func:`prefix`).
    folder : Path
        Where it is.
    build_time : float
        Seconds spent generating and building (0 when it was cached).
    """
    import fcntl

    root = cache_root() if root is None else Path(root)
    root.mkdir(parents=True, exist_ok=True)
    key = structure_key(problem, settings)
    folder = root / key
    start = time.perf_counter()
    built = 0.0
    if not (folder / "done").exists():
        with open(root / f"{folder.name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # another process building the same structure: wait for it
            if not (folder / "done").exists():
                work = Path(tempfile.mkdtemp(prefix=f"{folder.name}.", dir=root))
                try:
                    _build(problem, work / "code", key)
                    (work / "code" / "done").write_text("built\n")
                    shutil.rmtree(folder, ignore_errors=True)
                    os.rename(work / "code", folder)
                finally:
                    shutil.rmtree(work, ignore_errors=True)
                built = time.perf_counter() - start
    name = f"cpg_{key}"
    path = next(iter(sorted(folder.glob(f"{name}*.so")) + sorted(folder.glob(f"{name}*.pyd"))))
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, folder, built


class GeneratedSolver:
    """Problem (12) solved by the code cvxpygen generated for it (OSQP), called directly.

    Parameters
    ----------
    problem : Problem12
        The problem (with the user's constraints).
    options : dict
        ``eps_abs``, ``eps_rel``, ``max_iter`` (defaults :data:`DEFAULTS`), and ``cache_dir``
        (default :func:`cache_root`).

    Attributes
    ----------
    name : str
        ``"cvxpygen"``.
    folder : Path
        The generated code and module.
    build_time : float
        Seconds its generation and build took in this process (0: loaded from the cache).

    Raises
    ------
    BackendUnavailableError
        Without cvxpygen, its build tools or a C compiler (the message says which).
    InvalidArgumentError
        For an unknown option.
    """

    name = "cvxpygen"

    def __init__(self, problem: Problem12, options: dict[str, Any]) -> None:
        unknown = set(options) - {*DEFAULTS, "cache_dir"}
        if unknown:
            raise InvalidArgumentError(
                f"backend 'cvxpygen' has no options {sorted(unknown)}; it takes {sorted({*DEFAULTS, 'cache_dir'})}"
            )
        _requirements()
        settings = {key: options.get(key, value) for key, value in DEFAULTS.items()}
        for key in ("eps_abs", "eps_rel"):
            if not (isinstance(settings[key], (int, float)) and settings[key] >= 0):
                raise InvalidArgumentError(
                    f"backend 'cvxpygen': {key} must be a nonnegative number, got {settings[key]!r}"
                )
        if not (isinstance(settings["max_iter"], int) and settings["max_iter"] > 0):
            raise InvalidArgumentError(
                f"backend 'cvxpygen': max_iter must be a positive integer, got {settings['max_iter']!r}"
            )
        cache = options.get("cache_dir")
        self.module, self.folder, self.build_time = built_module(problem.problem, settings, cache)
        m = self.module
        m.set_solver_eps_abs(float(settings["eps_abs"]))
        m.set_solver_eps_rel(float(settings["eps_rel"]))
        m.set_solver_max_iter(int(settings["max_iter"]))
        parameters = _parameters(problem.problem)
        self._in = np.zeros(sum(p.size for p in parameters))
        self._out = np.zeros(sum(v.size for v in _solution(problem.problem)))
        # per parameter: its name, a view of the input vector in its shape (column-major), and
        # whether it is one of problem (12)'s own (else a user constraint's, read from cvxpy)
        self._slots = [
            (p.name(), self._in[offset : offset + size].reshape(p.shape, order="F"), p.name() in problem.parameters, p)
            for p, (_, offset, size) in zip(parameters, layout(parameters))
        ]
        self._own = [name for name, _, own, _ in self._slots if own]
        self._user = any(not own for _, _, own, _ in self._slots)
        self._solution = [
            (v.name(), self._out[offset : offset + size].reshape(v.shape, order="F"))
            for v, (_, offset, size) in zip(_solution(problem.problem), layout(_solution(problem.problem)))
        ]

    def solve_step(
        self, problem: Problem12, data: StepData, time_limit: float | None
    ) -> tuple[Status, str, int | None, float, FloatArray | None]:
        """Set the module's parameters from the step's numbers, solve, read the point of the form's QP.

        Parameters
        ----------
        problem : Problem12
            The problem.
        data : StepData
            The step's numbers.
        time_limit : float or None
            Not used (the generated OSQP has no time limit).

        Returns
        -------
        tuple
            The status, message, iterations, solve time [s] and the point (``None`` unless usable).
        """
        if problem.checks:  # the user constraints are measured through the cvxpy parameters
            problem.fill(data)
        elif self._user:
            problem.update_user(data.u_prev is None)
        values = problem.values(data, self._own)
        for name, slot, own, parameter in self._slots:
            slot[...] = values[name] if own else parameter.value
        start = time.perf_counter()
        text, iterations = self.module.lmpc_solve(self._in, self._out)
        solve_time = time.perf_counter() - start
        status = OSQP_STATUS.get(text, Status.UNKNOWN)
        z = problem.form.point({name: value for name, value in self._solution}) if status.is_usable else None
        return status, f"{text} (cvxpygen OSQP)", int(iterations), solve_time, z
