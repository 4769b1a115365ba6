"""The kernels compiled in a second process at a cold start (:mod:`lmpc_cvx.kernels.background`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

import numba
import pytest

from lmpc_cvx.kernels import background

two_cpus = pytest.mark.skipif(background._cpus() < 2, reason="the background compilation needs two CPUs")

#: A process with an empty cache that runs a few steps of both forms and prints, as JSON, the
#: kernels it compiled itself with their argument types (``sys.argv[1]``: ``"all"``, on one vehicle
#: with Euler; or
#: ``"elsewhere"``/``"here"``, with the background off, the kernels the step hands to the
#: second process or the others, and only those, on two vehicles with Euler and RK4).
_PROCESS = """
import json, sys
from numba.core import event
import lmpc_cvx.step.phases as phases
from lmpc_cvx.kernels import linking

mode, compiled = sys.argv[1], []
ELSEWHERE = ("linearize", "condense", "sparse_values")
if mode != "all":
    def address(kernel, argtypes):
        if (kernel.py_func.__name__ in ELSEWHERE) == (mode == "elsewhere"):
            return linking.address(kernel, argtypes)
        return 0
    phases.address = address


class Compiles(event.Listener):
    def on_start(self, e):
        function = e.data["dispatcher"].py_func
        compiled.append((f"{function.__module__}.{function.__qualname__}", str(e.data["args"])))

    def on_end(self, e):
        pass


event.register("numba:compile", Compiles())
from lmpc_cvx import LMPC, run_scenario, scenario

for name in ("paper-case1-disturbed", "paper-case2")[: 1 if mode == "all" else 2]:
    sc = scenario(name)
    for backend, form in (("daqp", "condensed"), ("osqp", "sparse")):
        for integrator in ("euler", "rk4")[: 1 if mode == "all" else 2]:
            ctrl = LMPC(sc.model, sc.trajectory, backend, form=form, integrator=integrator)
            if mode == "all":
                run_scenario(sc, ctrl, steps=2)
            else:
                ctrl.pipeline.settings(1.0, True, True)
print(json.dumps([c for c in compiled if c[0].startswith(("lmpc_cvx", "solvers"))]))
"""


def _compiled(tmp_path: Any, mode: str, switch: str = "1") -> list[tuple[str, str]]:
    """The kernels a fresh process with an empty cache (``tmp_path``) compiled itself, with their types."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), background.SWITCH: switch}
    run = subprocess.run(
        [sys.executable, "-c", _PROCESS, mode], env=env, capture_output=True, text=True, check=True, timeout=600
    )
    return [tuple(c) for c in json.loads(run.stdout.splitlines()[-1])]


@two_cpus
def test_a_cold_start_compiles_the_linearization_and_the_qp_elsewhere(tmp_path: Any) -> None:
    """In an empty cache the step's linearization and QP kernels are compiled by the second process, not by this one
    (the others are)."""
    here = {name for name, _ in _compiled(tmp_path, "all")}
    assert "lmpc_cvx.kernels.horizon.predict" in here and "lmpc_cvx.step.phases.prepare_condensed" in here
    for kernel in ("horizon.linearize", "qp.condense", "qp.sparse_values"):
        assert f"lmpc_cvx.kernels.{kernel}" not in here, here


def test_the_two_processes_compile_a_shared_kernel_for_the_same_types(tmp_path: Any) -> None:
    """A kernel both processes compile (a helper of either side) has the same argument types in both, on every form,
    integrator and vehicle: Numba's cache then gives both the same entry (two types at once could swap two entries'
    object code, as its index is written by whoever writes last)."""
    elsewhere, here = _compiled(tmp_path / "a", "elsewhere", "0"), _compiled(tmp_path / "b", "here", "0")
    types_elsewhere: dict[str, set[str]] = {}
    types_here: dict[str, set[str]] = {}
    for compiled, types in ((elsewhere, types_elsewhere), (here, types_here)):
        for name, args in compiled:
            types.setdefault(name, set()).add(args)
    assert {"lmpc_cvx.kernels.qp.condense", "lmpc_cvx.kernels.horizon.linearize"} <= set(types_elsewhere)
    shared = set(types_elsewhere) & set(types_here)
    assert shared  # the dynamics' helpers, at least
    for name in shared:
        assert types_elsewhere[name] == types_here[name], name


@pytest.fixture
def twice(tmp_path: Any, monkeypatch: Any) -> Any:
    """A cached kernel of a module of its own (cached next to it, or in ``NUMBA_CACHE_DIR`` under its own path)."""
    (tmp_path / "only_here.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "only_here", raising=False)
    import only_here  # type: ignore[import-not-found]

    return only_here.twice


def test_nothing_starts_for_a_compiled_kernel_or_with_the_switch_off(twice: Any, monkeypatch: Any) -> None:
    """A kernel compiled in this process is not compiled again elsewhere; ``LMPC_CVX_BACKGROUND_COMPILE=0`` starts
    nothing."""
    monkeypatch.setenv(background.SWITCH, "0")
    job = (twice, (numba.float64,))
    assert background.start([job]).names == () and background.start([job]).wait()
    monkeypatch.setenv(background.SWITCH, "1")
    assert twice(1.5) == 3.0
    assert background.start([job]).names == ()


@two_cpus
def test_a_failed_second_process_leaves_the_kernel_to_this_one(twice: Any, monkeypatch: Any) -> None:
    """A second process that fails says so in :meth:`~background.Compilation.wait`, and this process compiles the
    kernel when it is called."""
    monkeypatch.setattr(background, "_BOOTSTRAP", "import sys; sys.exit(1)")
    compilation = background.start([(twice, (numba.float64,))])
    assert compilation.names == ("only_here.twice",)
    assert compilation.wait() is False
    assert twice.signatures == [] and twice(1.5) == 3.0


@two_cpus
def test_a_second_process_leaves_the_kernel_in_the_cache(twice: Any) -> None:
    """The second process's compilation is loaded from the cache here: the kernel is not compiled in this process."""
    compilation = background.start([(twice, (numba.float64,))])
    assert compilation.names == ("only_here.twice",) and compilation.wait() is True
    twice.compile((numba.float64,))
    assert twice.stats.cache_hits and not twice.stats.cache_misses
    assert twice(1.5) == 3.0
