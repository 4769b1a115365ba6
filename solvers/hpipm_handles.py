"""The active-set guess of a set-up HPIPM backend, for a caller that loads and guesses from compiled code.

:class:`GuessHandles` is the part of :class:`solvers.hpipm_.HPIPMBackend` that such a caller uses
(:mod:`lmpc_cvx.step` with HPIPM on the sparse form): the backend's arrays for
:func:`~solvers.hpipm_held.guess_step` (:meth:`~GuessHandles.guess_handles`), the count of a
compiled answer, and the answer :meth:`~solvers.BackendBase.resolve` gives where the compiled guess
did not answer, solved on from what the compiled call left loaded.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numba import types

from .hpipm_kernels import BROKEN_INEQUALITIES, BROKEN_STRUCTURE
from .packing import array, template

__all__ = ["HANDLES", "GuessHandles"]

_I, _F = types.int64, types.float64
_I1, _I2, _F1, _F2, _B1 = array(_I), array(_I, 2), array(_F), array(_F, 2), array(types.boolean)
#: The inequalities' tables: ``(bounds, rows, sides, masks)`` (:func:`~solvers.hpipm_kernels.free_solve`).
_INEQUALITIES = template(template(_I1, _I1), _I2, template(_I1, _I1), template(_B1, _B1))
#: HPIPM's solution arrays ``u``, ``x``, ``pi``.
_SOLUTION = template(_F1, _F1, _F1)
#: The type of :meth:`GuessHandles.guess_handles`, as :mod:`solvers.packing` packs it: the load's
#: arrays; the free solve's addresses (``set_all``, ``ipm_solve``, ``sol_get_all``, ``get_status``)
#: and their pointer arguments (27, 4, 12 and 2: the C functions' arities), its arrays and
#: tolerance; the check's; the held guess's (``seed_set_zero``, ``seed_set_seed_r``, ``_q``,
#: ``ipm_sens_frw``, ``sol_get_all``, the seed, then 5 and 12 pointers), seeds' tables, scratch.
HANDLES = template(
    template(_I1, _F1, _I1, _F1, _F1, template(_I1, _I1, _I1)),
    template(
        template(_I, _I, _I, _I, template(*[_I] * 27), template(*[_I] * 4), template(*[_I] * 12), template(_I, _I)),
        _SOLUTION,
        _F1,
        _INEQUALITIES,
        _F1,
        _F,
        _I1,
        _B1,
    ),
    template(_F1, template(*[_I1] * 7), _F1, _F1, _F),
    template(
        template(
            template(*[_I] * 6, template(*[_I] * 5), template(*[_I] * 12)),
            template(*[_I1] * 5, _I2, _I1, _F1),
            _SOLUTION,
            _INEQUALITIES,
            template(_F2, _F2, _F2, _F1, _F1, _F1),
            template(_I1, _B1, _F1, _I1),
        ),
        _F1,
        _F1,
    ),
)

#: The names whose instance attributes rule out the handles (a patched instance).
_OWN = frozenset(("_update", "_load", "_solve", "_run", "_primal", "_complete", "_stationary", "solve", "resolve"))


class GuessHandles:
    """The compiled caller's access to an HPIPM backend's guess (a mixin of :class:`~solvers.hpipm_.HPIPMBackend`).

    The class that mixes it in sets ``_native_class = True`` in its own body: a subclass of it (which
    may load, solve or read answers otherwise) gets no handles.
    """

    _guess_handles: tuple[Any, Any, int] | None = None  # (the problem, its handles, the instance dict's size)
    _preloaded: tuple[np.ndarray | None, int] | None = None  # what a compiled call left loaded (guess_answer)
    _problem: Any
    _guess: Any
    _structure: Any
    _loaded_time_limit: Any
    _call_time_limit: Any
    _P_indices: Any
    _packed: bool
    updates: int

    def guess_handles(self, structure: Any, P: Any) -> Any:
        """The backend's arrays for :func:`~solvers.hpipm_held.guess_step`, or ``None``.

        For a caller that loads a QP of the set-up structure and makes the active-set guess in
        compiled code: the same load into the same arrays, the same calls of HPIPM and the same
        check as :meth:`~solvers.BackendBase.resolve` makes. After the call the caller reports a
        guessed answer with :meth:`guess_solved` or asks for the answer with :meth:`guess_answer`;
        it must not use the handles after another setup.

        Parameters
        ----------
        structure : QPStructure
            The structure of the caller's QP: no handles unless the solver is set up for it.
        P : scipy.sparse.csc_matrix
            The caller's Hessian: no handles unless it has the set-up pattern (the same index array).

        Returns
        -------
        tuple or None
            ``None`` before a setup, for another structure or pattern, with a time limit (the
            backend's or a loaded one),
            without the guess (a QP without stages, ``guess=False``, no Numba), for a subclass or an
            instance with a method of its own.
        """
        problem, guess = getattr(self, "_problem", None), getattr(self, "_guess", None)
        if problem is None or guess is None or guess._calls is None or self._structure is None:
            return None
        if structure is not self._structure and structure != self._structure:
            return None
        if self._loaded_time_limit is not None or getattr(self, "time_limit", None) is not None:
            return None  # a time limit caps the interior point by the time the guess took: resolve's
        if "_native_class" not in type(self).__dict__ or not (sp.isspmatrix_csc(P) and P.indices is self._P_indices):
            return None
        found, own = self._guess_handles, vars(self)
        if found is None or found[0] is not problem:
            if not _OWN.isdisjoint(own):
                return None
            self._guess_handles = found = (problem, self._make_guess_handles(), -1)
        if len(own) != found[2]:  # an attribute added since the last look: patched methods rule the handles out
            if not _OWN.isdisjoint(own):
                return None
            self._guess_handles = found = (problem, found[1], len(own))
        return found[1]

    def _make_guess_handles(self) -> tuple[Any, ...]:
        backend: Any = self
        guess = self._guess
        load = (backend._bases, backend._values_buffer, backend._gather, backend._sign, self._problem.block)
        check = (np.zeros(sum(guess._n_lam)), backend._maps, np.empty(backend._m), np.empty(backend._n))
        held = (guess._held, np.empty(guess.z_size), np.zeros(sum(guess._n_lam)))
        free = guess.free_arguments(np.empty(guess.z_size))
        return ((*load, backend._checks), free, (*check, float(backend.eps_abs)), held)

    def guess_solved(self) -> None:
        """Count a compiled load and guess that answered, as :meth:`resolve` counts its own."""
        self.updates += 1
        self._call_time_limit = None
        self._packed = False  # HPIPM's own QP was not packed: an interior point packs it first

    def guess_answer(self, qp: Any, route: int, code: int, handles: Any) -> Any:
        """What :meth:`resolve` returns for ``qp`` where the compiled guess did not answer.

        Solved on from what the call left: its load and its free solve (the inequalities it broke
        are held here, as the guess holds them, or the interior point runs); a broken structure
        (nothing loaded) is resolved from the start, which names the broken entry.

        Parameters
        ----------
        qp : QP
            The QP whose numbers the call loaded.
        route, code : int
            :func:`~solvers.hpipm_held.guess_step`'s answer.
        handles : tuple
            The handles of the call (:meth:`guess_handles`).

        Returns
        -------
        LeanAnswer or QPSolution
            As :meth:`resolve`'s.
        """
        backend: Any = self
        if route == BROKEN_STRUCTURE:
            return backend.resolve(qp)
        z = handles[1][2]
        self._packed = False  # the call loaded the stage arrays, not HPIPM's own QP
        self._preloaded = (z, code) if route == BROKEN_INEQUALITIES else (None, -1)
        try:
            return backend.resolve(qp)
        finally:
            self._preloaded = None
