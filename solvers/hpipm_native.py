"""HPIPM's OCP QP solver called through its C API, from the library that CasADi ships.

CasADi's wheels (3.6 and later) carry ``libhpipm.so`` and ``libblasfeo.so`` beside their own
libraries, with HPIPM's whole C interface exported. This module loads them with
:mod:`ctypes` and holds one problem of a fixed :class:`~solvers.stages.Stages` size: the
dimension, QP, solution, argument and workspace structs in memory it owns, and per stage
the column-major arrays that ``d_ocp_qp_set_all`` packs and ``d_ocp_qp_sol_get_all``
unpacks. A solve is three C calls (``set_all``, ``ipm_solve``, ``sol_get_all``) on these
arrays, which the backend (:mod:`solvers.hpipm_`) fills from each QP.

HPIPM's problem, for stages ``k = 0 .. N``::

    min  sum_k 0.5 [u_k; x_k]' [R_k S_k; S_k' Q_k] [u_k; x_k] + r_k' u_k + q_k' x_k
    s.t. x_{k+1} = A_k x_k + B_k u_k + b_k                 (k < N)
         lbu_k <= u_k[idxbu_k] <= ubu_k,  lbx_k <= x_k[idxbx_k] <= ubx_k
         lg_k <= C_k x_k + D_k u_k <= ug_k

A side that is infinite is switched off by HPIPM's mask of that side (``d_mask``), so only
finite numbers reach the solver; the components without any finite bound are left out of
``idxbx``/``idxbu``. Equality sides (``l = u``) are declared as such (``idxe``).
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import NativeSolverError
from .hpipm_library import library, library_path

__all__ = ["FIELDS", "SOL_FIELDS", "HPIPMProblem", "field_sizes", "library", "library_path"]

#: The pointer arrays of ``d_ocp_qp_set_all``, in its order: (name, stages, integer?).
#: ``stages`` is ``"N"`` for the dynamics (stages 0 .. N-1), ``"N+1"`` for the others.
FIELDS: tuple[tuple[str, str, bool], ...] = (
    ("A", "N", False),
    ("B", "N", False),
    ("b", "N", False),
    ("Q", "N+1", False),
    ("S", "N+1", False),
    ("R", "N+1", False),
    ("q", "N+1", False),
    ("r", "N+1", False),
    ("idxbx", "N+1", True),
    ("lbx", "N+1", False),
    ("ubx", "N+1", False),
    ("idxbu", "N+1", True),
    ("lbu", "N+1", False),
    ("ubu", "N+1", False),
    ("C", "N+1", False),
    ("D", "N+1", False),
    ("lg", "N+1", False),
    ("ug", "N+1", False),
    ("Zl", "N+1", False),
    ("Zu", "N+1", False),
    ("zl", "N+1", False),
    ("zu", "N+1", False),
    ("idxs", "N+1", True),
    ("idxs_rev", "N+1", True),
    ("ls", "N+1", False),
    ("us", "N+1", False),
)
#: The pointer arrays of ``d_ocp_qp_sol_get_all``, in its order.
SOL_FIELDS = ("u", "x", "ls", "us", "pi", "lam_lb", "lam_ub", "lam_lg", "lam_ug", "lam_ls", "lam_us")

#: The settings of HPIPM's IPM argument: name -> C type of its ``d_ocp_qp_ipm_arg_set_<name>``.
ARG_SETTINGS: dict[str, type] = {
    "iter_max": ctypes.c_int,
    "alpha_min": ctypes.c_double,
    "mu0": ctypes.c_double,
    "tol_stat": ctypes.c_double,
    "tol_eq": ctypes.c_double,
    "tol_ineq": ctypes.c_double,
    "tol_comp": ctypes.c_double,
    "reg_prim": ctypes.c_double,
    "warm_start": ctypes.c_int,
    "pred_corr": ctypes.c_int,
    "cond_pred_corr": ctypes.c_int,
    "ric_alg": ctypes.c_int,
    "comp_res_exit": ctypes.c_int,
    "lam_min": ctypes.c_double,
    "t_min": ctypes.c_double,
    "tau_min": ctypes.c_double,
    "split_step": ctypes.c_int,
    "t_lam_min": ctypes.c_int,
}

#: HPIPM's modes of ``d_ocp_qp_ipm_arg_set_default`` (``enum hpipm_mode``).
MODES = {"speed_abs": 0, "speed": 1, "balance": 2, "robust": 3}

_VOID = ctypes.c_void_p


def field_sizes(
    nx: Sequence[int], nu: Sequence[int], ng: Sequence[int], nbx: Sequence[int], nbu: Sequence[int]
) -> dict[str, list[int]]:
    """The per-stage sizes of every field of :data:`FIELDS` and, as ``"sol_" + name``, of :data:`SOL_FIELDS`.

    Parameters
    ----------
    nx, nu, ng, nbx, nbu : sequence of int
        Per stage: the states, inputs, general rows, bounded states and bounded inputs.

    Returns
    -------
    dict of str to list of int
        The number of entries of each stage's array (column-major matrices).
    """
    N = len(nx) - 1
    stages = range(N + 1)
    nb = [nbu[k] + nbx[k] for k in stages]
    zero = [0] * (N + 1)
    sizes = {
        "A": [nx[k + 1] * nx[k] for k in range(N)],
        "B": [nx[k + 1] * nu[k] for k in range(N)],
        "b": [nx[k + 1] for k in range(N)],
        "Q": [nx[k] * nx[k] for k in stages],
        "S": [nu[k] * nx[k] for k in stages],
        "R": [nu[k] * nu[k] for k in stages],
        "q": list(nx),
        "r": list(nu),
        "idxbx": list(nbx),
        "lbx": list(nbx),
        "ubx": list(nbx),
        "idxbu": list(nbu),
        "lbu": list(nbu),
        "ubu": list(nbu),
        "C": [ng[k] * nx[k] for k in stages],
        "D": [ng[k] * nu[k] for k in stages],
        "lg": list(ng),
        "ug": list(ng),
        "idxs_rev": [nb[k] + ng[k] for k in stages],  # -1: no constraint is soft
    }
    for name, _, _ in FIELDS:
        sizes.setdefault(name, zero)
    solution = {"u": list(nu), "x": list(nx), "pi": [nx[k + 1] for k in range(N)] + [0]}
    solution.update({"lam_lb": nb, "lam_ub": nb, "lam_lg": list(ng), "lam_ug": list(ng)})
    for name in SOL_FIELDS:
        sizes["sol_" + name] = solution.get(name, zero)
    return sizes


def _memory(nbytes: int) -> tuple[np.ndarray, int]:
    """Zeroed memory of ``nbytes`` bytes aligned to 64 bytes: the array that owns it and the address."""
    owner = np.zeros(int(nbytes) // 8 + 16)
    start = owner.ctypes.data
    return owner, start + (-start) % 64


class HPIPMProblem:
    """One HPIPM OCP QP of fixed sizes, its solver and its arrays.

    Parameters
    ----------
    nx, nu, ng : sequence of int
        The states, inputs and general rows of stages ``0 .. N``.
    idxbx, idxbu : sequence of ndarray of int
        Per stage, the components of ``x_k`` and ``u_k`` with a finite bound.
    idxe : sequence of ndarray of int
        Per stage, the constraints among ``[bu, bx, g]`` that are equalities.
    masks : sequence of (ndarray, ndarray)
        Per stage, HPIPM's lower and upper masks of ``[bu, bx, g]`` (1.0: the side is on).
    mode : str
        The default set of HPIPM (a key of :data:`MODES`).
    settings : dict of str to number
        Values for ``d_ocp_qp_ipm_arg_set_<name>`` (names of :data:`ARG_SETTINGS`).

    Attributes
    ----------
    data : dict of str to list of ndarray
        Per field of :data:`FIELDS`, the stage arrays that ``set_all`` packs (column-major
        matrices, flattened); each field's arrays are consecutive views of ``flat[field]``.
    flat : dict of str to ndarray
        Per field, the one array holding its stages.
    block, start : ndarray and dict of str to int
        The one array of every float field's ``flat`` (in the order of :data:`FIELDS`) and
        where each field starts in it.
    sol, sol_flat : dict
        The same for the solution's fields (:data:`SOL_FIELDS`).
    """

    def __init__(
        self,
        nx: Sequence[int],
        nu: Sequence[int],
        ng: Sequence[int],
        idxbx: Sequence[np.ndarray],
        idxbu: Sequence[np.ndarray],
        idxe: Sequence[np.ndarray],
        masks: Sequence[tuple[np.ndarray, np.ndarray]],
        mode: str,
        settings: dict[str, Any],
    ) -> None:
        self._lib = library()
        N = len(nx) - 1
        self.N = N
        self._keep: list[Any] = []  # every array whose address HPIPM holds
        nbx = [len(i) for i in idxbx]
        nbu = [len(i) for i in idxbu]
        self._structs(nx, nu, ng, nbx, nbu, idxe, mode, settings)
        sizes = field_sizes(nx, nu, ng, nbx, nbu)
        self._arrays(sizes, idxbx, idxbu)
        self.set_all()  # loads the indices, then the masks and equalities on top
        self._masks(masks, idxe, [a + b for a, b in zip(nbu, nbx)], ng)
        self.sol_flat, self.sol, sol_pointers = {}, {}, []
        for name in SOL_FIELDS:
            flat, views, ptrs = self._stage_arrays(sizes["sol_" + name], np.float64)
            self.sol_flat[name], self.sol[name] = flat, views
            sol_pointers.append(ptrs)
        self._get_all_args = [self.qp_sol] + [_VOID(p.ctypes.data) for p in sol_pointers]
        self._status, self._iter = ctypes.c_int(), ctypes.c_int()
        self._status_ref, self._iter_ref = ctypes.byref(self._status), ctypes.byref(self._iter)

    def _structs(
        self,
        nx: Sequence[int],
        nu: Sequence[int],
        ng: Sequence[int],
        nbx: Sequence[int],
        nbu: Sequence[int],
        idxe: Sequence[np.ndarray],
        mode: str,
        settings: dict[str, Any],
    ) -> None:
        """The dimension, QP, solution, argument and workspace structs."""
        lib, N = self._lib, self.N
        ns = [0] * (N + 1)
        dim = self._struct(lib.d_ocp_qp_dim_strsize(), lib.d_ocp_qp_dim_memsize(N))
        lib.d_ocp_qp_dim_create(N, _VOID(dim[0]), _VOID(dim[1]))
        ints = [self._ints(v) for v in (nx, nu, nbx, nbu, ng, ns)]
        lib.d_ocp_qp_dim_set_all(*[_VOID(a.ctypes.data) for a in ints], _VOID(dim[0]))
        for k in range(N + 1):
            e = np.asarray(idxe[k])
            nbue = int(np.sum(e < nbu[k]))
            nbxe = int(np.sum((e >= nbu[k]) & (e < nbu[k] + nbx[k])))
            lib.d_ocp_qp_dim_set_nbue(k, nbue, _VOID(dim[0]))
            lib.d_ocp_qp_dim_set_nbxe(k, nbxe, _VOID(dim[0]))
            lib.d_ocp_qp_dim_set_nge(k, int(e.size) - nbue - nbxe, _VOID(dim[0]))
        self.dim = _VOID(dim[0])
        qp = self._struct(lib.d_ocp_qp_strsize(), lib.d_ocp_qp_memsize(self.dim))
        lib.d_ocp_qp_create(self.dim, _VOID(qp[0]), _VOID(qp[1]))
        self.qp = _VOID(qp[0])
        lib.d_ocp_qp_set_all_zero(self.qp)
        sol = self._struct(lib.d_ocp_qp_sol_strsize(), lib.d_ocp_qp_sol_memsize(self.dim))
        lib.d_ocp_qp_sol_create(self.dim, _VOID(sol[0]), _VOID(sol[1]))
        self.qp_sol = _VOID(sol[0])
        arg = self._struct(lib.d_ocp_qp_ipm_arg_strsize(), lib.d_ocp_qp_ipm_arg_memsize(self.dim))
        lib.d_ocp_qp_ipm_arg_create(self.dim, _VOID(arg[0]), _VOID(arg[1]))
        self.arg = _VOID(arg[0])
        lib.d_ocp_qp_ipm_arg_set_default(MODES[mode], self.arg)
        for name, value in settings.items():
            self.set_argument(name, value)
        ws = self._struct(lib.d_ocp_qp_ipm_ws_strsize(), lib.d_ocp_qp_ipm_ws_memsize(self.dim, self.arg))
        lib.d_ocp_qp_ipm_ws_create(self.dim, self.arg, _VOID(ws[0]), _VOID(ws[1]))
        self.ws = _VOID(ws[0])

    def _arrays(self, sizes: dict[str, list[int]], idxbx: Sequence[np.ndarray], idxbu: Sequence[np.ndarray]) -> None:
        """The stage arrays of ``set_all`` (the float ones in :attr:`block`) and their pointer arrays."""
        N = self.N
        self.flat, self.data, self.start, pointers = {}, {}, {}, []
        total = sum(sum(sizes[name]) for name, _, integer in FIELDS if not integer)
        self.block = np.zeros(max(total, 1))  # every float field, one after the other
        self._keep.append(self.block)
        at = 0
        for name, _, integer in FIELDS:
            if integer:
                flat, views, ptrs = self._stage_arrays(sizes[name], np.int32)
            else:
                size = sum(sizes[name])
                self.start[name] = at
                flat, views, ptrs = self._stage_arrays(sizes[name], np.float64, self.block[at : at + size])
                at += size
            self.flat[name], self.data[name] = flat, views
            pointers.append(ptrs)
        for k in range(N + 1):
            self.data["idxbx"][k][...] = idxbx[k]
            self.data["idxbu"][k][...] = idxbu[k]
        self.flat["idxs_rev"][...] = -1
        self._set_all_args = [_VOID(p.ctypes.data) for p in pointers] + [self.qp]

    def _masks(
        self,
        masks: Sequence[tuple[np.ndarray, np.ndarray]],
        idxe: Sequence[np.ndarray],
        nb: list[int],
        ng: Sequence[int],
    ) -> None:
        """The masks of the infinite sides and the equalities, per stage."""
        lib = self._lib
        for k in range(self.N + 1):
            lower, upper = (self._floats(m) for m in masks[k])
            if nb[k] + ng[k] and not (lower.all() and upper.all()):
                lib.d_ocp_qp_set_lb_mask(k, _VOID(lower[: nb[k]].ctypes.data), self.qp)
                lib.d_ocp_qp_set_ub_mask(k, _VOID(upper[: nb[k]].ctypes.data), self.qp)
                lib.d_ocp_qp_set_lg_mask(k, _VOID(lower[nb[k] :].ctypes.data), self.qp)
                lib.d_ocp_qp_set_ug_mask(k, _VOID(upper[nb[k] :].ctypes.data), self.qp)
            if len(idxe[k]):
                lib.d_ocp_qp_set_idxe(k, _VOID(self._ints(idxe[k]).ctypes.data), self.qp)

    # ------------------------------------------------------------------ memory
    def _struct(self, strsize: int, memsize: int) -> tuple[int, int]:
        """A struct and its memory: their addresses (the owners kept alive)."""
        s_owner, s = _memory(strsize)
        m_owner, m = _memory(memsize)
        self._keep += [s_owner, m_owner]
        return s, m

    def _ints(self, values: Sequence[int] | np.ndarray) -> np.ndarray:
        a = np.ascontiguousarray(values, dtype=np.int32)
        self._keep.append(a)
        return a

    def _floats(self, values: np.ndarray) -> np.ndarray:
        a = np.ascontiguousarray(values, dtype=np.float64)
        self._keep.append(a)
        return a

    def _stage_arrays(
        self, sizes: Sequence[int], dtype: Any, flat: np.ndarray | None = None
    ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
        """One array of ``sum(sizes)`` entries (``flat``, or a new one), its stage views, their addresses (uint64)."""
        offsets = np.concatenate(([0], np.cumsum(sizes, dtype=np.int64)))
        if flat is None or flat.size == 0:
            flat = np.zeros(max(int(offsets[-1]), 1), dtype=dtype)
        views = [flat[offsets[k] : offsets[k + 1]] for k in range(len(sizes))]
        base, item = flat.ctypes.data, flat.itemsize
        pointers = np.array([base + int(offsets[k]) * item for k in range(len(sizes))], dtype=np.uint64)
        self._keep += [flat, pointers]
        return flat, views, pointers

    # ------------------------------------------------------------------ calls
    def set_argument(self, name: str, value: Any) -> None:
        """Set one IPM setting (``d_ocp_qp_ipm_arg_set_<name>``) by the C type of :data:`ARG_SETTINGS`.

        Parameters
        ----------
        name : str
            A key of :data:`ARG_SETTINGS`.
        value : int or float
            Its value.
        """
        c_value = ARG_SETTINGS[name](value)
        getattr(self._lib, f"d_ocp_qp_ipm_arg_set_{name}")(ctypes.byref(c_value), self.arg)

    def set_mode(self, mode: str, settings: dict[str, Any]) -> None:
        """Load HPIPM's default set ``mode`` into the IPM argument, then ``settings`` over it.

        Only between modes whose workspace is the same (``"balance"`` and ``"robust"``: both
        with the LQ factorization and the square-root Riccati; ``"speed"`` has no LQ workspace).

        Parameters
        ----------
        mode : str
            A key of :data:`MODES`.
        settings : dict of str to number
            As the constructor's.
        """
        self._lib.d_ocp_qp_ipm_arg_set_default(MODES[mode], self.arg)
        for name, value in settings.items():
            self.set_argument(name, value)

    def read(self, other: HPIPMProblem, fields: Sequence[str]) -> None:
        """Let :meth:`set_all` pack ``fields`` from ``other``'s stage arrays instead of this problem's.

        Parameters
        ----------
        other : HPIPMProblem
            A problem whose stage arrays of ``fields`` have this problem's sizes.
        fields : sequence of str
            Names of float fields of :data:`FIELDS`.

        Raises
        ------
        NativeSolverError
            If a field's stage sizes differ.
        """
        names = [name for name, _, _ in FIELDS]
        for name in fields:
            if [v.size for v in self.data[name]] != [v.size for v in other.data[name]]:
                raise NativeSolverError(f"hpipm: field {name!r} has other stage sizes in the problem to read from")
            i = names.index(name)
            self._set_all_args[i] = other._set_all_args[i]
        self._keep.append(other)  # its arrays, which set_all reads

    def set_all(self) -> None:
        """Pack the stage arrays of :attr:`data` into HPIPM's QP (``d_ocp_qp_set_all``)."""
        self._lib.d_ocp_qp_set_all(*self._set_all_args)

    def solve(self) -> tuple[int, int]:
        """HPIPM's IPM on the packed QP, then its solution into :attr:`sol`.

        Returns
        -------
        status, iterations : int
            HPIPM's status (0 success, 1 iteration limit, 2 minimal step, 3 NaN, 4
            inconsistent equalities) and its iterations.
        """
        lib = self._lib
        lib.d_ocp_qp_ipm_solve(self.qp, self.qp_sol, self.arg, self.ws)
        lib.d_ocp_qp_sol_get_all(*self._get_all_args)
        lib.d_ocp_qp_ipm_get_status(self.ws, self._status_ref)
        lib.d_ocp_qp_ipm_get_iter(self.ws, self._iter_ref)
        return self._status.value, self._iter.value

    def residuals(self) -> dict[str, float]:
        """HPIPM's own measures of the last solve: its residuals, duality gap and objective.

        Returns
        -------
        dict of str to float
            ``res_stat``, ``res_eq``, ``res_ineq``, ``res_comp``, ``dual_gap``, ``obj``.
        """
        out = {}
        for name, fn in (
            ("res_stat", "max_res_stat"),
            ("res_eq", "max_res_eq"),
            ("res_ineq", "max_res_ineq"),
            ("res_comp", "max_res_comp"),
            ("dual_gap", "dual_gap"),
            ("obj", "obj"),
        ):
            value = ctypes.c_double()
            getattr(self._lib, f"d_ocp_qp_ipm_get_{fn}")(self.ws, ctypes.byref(value))
            out[name] = value.value
        return out
