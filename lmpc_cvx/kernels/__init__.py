"""The numeric source of every per-step formula: Numba kernels on typed records.

One definition each, in the order of a step (the readable NumPy reference of the same formulas
is :mod:`lmpc_cvx.vehicles`, :mod:`lmpc_cvx.reference`, :mod:`lmpc_cvx.backstepping` and
:mod:`lmpc_cvx.formulation`; the tests compare the two to 1e-12):

* :mod:`~lmpc_cvx.kernels.records` - the typed records the kernels take (the vehicle's arrays,
  the thrust box, the gains, the reference, the warm start, the linearization, the QP's numbers);
* :mod:`~lmpc_cvx.kernels.dynamics` - eq. (6) in Fossen's planar form, its Jacobian, one Euler or
  RK4 step and its sensitivities;
* :mod:`~lmpc_cvx.kernels.reference` - the augmented reference (7)-(10) and the built-in
  trajectories' derivatives;
* :mod:`~lmpc_cvx.kernels.law` - the backstepping law (23) and the row ``g`` of (12e);
* :mod:`~lmpc_cvx.kernels.horizon` - the warm-start rollout under ``h_sat`` and the linearization
  along it;
* :mod:`~lmpc_cvx.kernels.qp` - the condensed QP, the sparse QP's changing numbers and the
  normalized row of (12e);
* :mod:`~lmpc_cvx.kernels.finish` - a solution's plan, its objective and the certification of the
  first thrust;
* :mod:`~lmpc_cvx.kernels.linking` - calls of a kernel by its address, and the hint that a
  kernel of glue code be compiled for size.
* :mod:`~lmpc_cvx.kernels.background` - at a cold start, kernels compiled by a second process
  meanwhile.

A kernel called from Python is compiled with :data:`KERNEL` (``@njit(cache=True)``, without the
C callback wrapper that only a first-class function needs): a machine compiles each one once, on
its first use, and later processes load it from Numba's cache. A kernel that only other kernels
call is compiled with :data:`HELPER`: without an entry point from Python either (Numba's CPython
wrapper, compiled for nothing otherwise). Such a helper cannot be called from Python (Numba
would crash): call a kernel that uses it.

Numba compiles a kernel together with a copy of everything it calls (linked into the caller and
optimized and compiled there again), so a large kernel is called by address instead
(:func:`~lmpc_cvx.kernels.linking.by_address`; :mod:`lmpc_cvx.step.phases` makes the step's
calls so): compiled once, alone, whoever calls it. A small function called from one place of each
kernel that uses it is a :data:`STAGE`: Numba inlines it into its caller and never compiles it
alone (called from Python, it compiles as any kernel).

Numba's compilation costs about ten milliseconds per line of a kernel, and LLVM unrolls and
vectorizes loops of known length into much more code: the kernels write sums as loops (in the
order of the sums written out, so that the numbers do not change by a bit), and a loop around a
loop of run-time length runs over a length read at run time (6 is not unrolled there).
"""

from typing import Any

from numba import njit as njit

#: The options of the kernels: cached; no C callback wrapper (a kernel is not a first-class function).
KERNEL: dict[str, Any] = {"cache": True, "no_cfunc_wrapper": True}
#: The options of the helpers (kernels only compiled code calls): as :data:`KERNEL`, and no entry point from Python.
HELPER: dict[str, Any] = {**KERNEL, "no_cpython_wrapper": True}
#: The options of a stage (called from one place of each kernel that uses it): inlined there.
STAGE: dict[str, Any] = {"inline": "always"}
