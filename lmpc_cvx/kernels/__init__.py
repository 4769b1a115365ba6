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
  first thrust.

Every kernel is compiled with :data:`KERNEL` (``@njit(cache=True)``, without the C callback
wrapper that only a first-class function needs): a machine compiles each one once, on its first
use, and later processes load it from Numba's cache. The private helpers (a leading
underscore), which only other kernels call, are compiled with :data:`HELPER`: without an entry
point from Python either (Numba's CPython wrapper, compiled for nothing otherwise). Such a
helper cannot be called from Python (Numba would crash): call the public kernel that uses it.

A function called from one place of each kernel that uses it is a :data:`STAGE`: Numba inlines it into its
caller and never compiles it alone (called from Python, it compiles as any kernel). This is
what keeps a cold start short: Numba compiles a kernel together with everything it calls, so
each kernel between an entry and the leaves would compile its whole subtree once more; the
stages make the tree of one step two or three kernels deep (an entry of
:mod:`lmpc_cvx.step.compiled`, the kernels called from several places, the leaves).
"""

from typing import Any

from numba import njit as njit

#: The options of the kernels: cached; no C callback wrapper (a kernel is not a first-class function).
KERNEL: dict[str, Any] = {"cache": True, "no_cfunc_wrapper": True}
#: The options of the private helpers: as :data:`KERNEL`, and no entry point from Python.
HELPER: dict[str, Any] = {**KERNEL, "no_cpython_wrapper": True}
#: The options of a stage (called from one place of each kernel that uses it): inlined there.
STAGE: dict[str, Any] = {"inline": "always"}
