"""The LMPC's QP form and backend when they are not given: ``form="auto"`` and ``backend=None``.

The condensed form (``nN`` thrusts as variables, a dense Hessian) is the cheapest QP at short
horizons: its size is small and a dense active-set solver (DAQP) solves it in a few
microseconds. Its Hessian grows as ``(nN)^2`` and condensing as ``N^2``, while the sparse form
(states and thrusts, the dynamics as equality rows) grows linearly in ``N`` for a solver that
exploits its structure (HPIPM's Riccati recursion on the declared stages). The rule below is
where one overtakes the other, in the size of the condensed QP (``nN`` variables for ``n``
thrusters), measured on this machine with ``lmpc-cvx bench --horizons ... --forms
condensed,sparse --no-nmpc`` on paper-case1-disturbed (the Falcon, ``n = 4``) and
supply-vessel-long (``n = 6``): every native backend in both forms, the closed loops of each
horizon in turns (docs/performance.md, "Choosing the form", has the tables). All of it is in
this module:

* :data:`SPARSE_FROM`, :data:`SPARSE_BACKENDS` - for a named backend, the size from which its
  sparse step is faster than its condensed one; the other backends (DAQP and ProxQP, which are
  dense only, HiGHS, the cvxpy backends, a backend of your own) stay condensed;
* :data:`AUTO_SPARSE_FROM`, :data:`SHORT`, :data:`LONG` - with no backend named, the backends
  in order of preference below and from that size, fastest first; the first installed one is
  taken, in the form of :func:`auto_form`. On the Falcon that is DAQP on the condensed form
  for N < 15 (the paper's N = 5 included) and HPIPM on the sparse form from N = 15 on; on a
  six-thruster vessel, from N = 10.

A dense-only solver (a backend whose class sets ``dense_only = True``: DAQP's and ProxQP's) is
never handed the sparse form:
``form="sparse"`` with DAQP or ProxQP is refused (:func:`check_form`), since the backend
would scatter the sparse QP into dense arrays and solve a larger dense problem than the
condensed one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..errors import InvalidArgumentError
from ..settings import check_name

#: the forms an LMPC builds
FORMS = ("condensed", "sparse")
#: the values of the LMPC's ``form`` argument: a form, or ``"auto"`` (:func:`choose_route`)
FORM_CHOICES = ("auto", *FORMS)

#: Per backend whose sparse step overtakes its condensed one: the size of the condensed QP (its
#: ``nN`` variables: ``n`` thrusters, horizon ``N``) from which it gets the sparse form under
#: ``form="auto"``; below it, the condensed form. Measured (docs/performance.md, "Choosing the
#: form"; 100 steps, 2 rounds, the closed loops of each horizon in turns): HPIPM's sparse step,
#: one compiled call (lmpc_cvx.step.fused), was faster than its condensed one at every horizon
#: measured, from N = 5 (20 variables) on paper-case1-disturbed (65 against 110 us) and on
#: supply-vessel-long (30 variables: 120 against 300 us); on paper-case1-disturbed the sparse
#: step of PIQP, OSQP and Clarabel was slower than their condensed one at N = 10 (40 variables)
#: and faster at N = 20 (80) and at every longer horizon measured (25 to 45 for PIQP, 50 and 100
#: for all three); on supply-vessel-long (n = 6) PIQP's and OSQP's sparse steps were faster at
#: N = 20 (120) and longer. HiGHS's sparse step was slower at every horizon (5 to 100): it stays
#: condensed, as do DAQP and ProxQP (dense only), the cvxpy backends and a backend of your own.
SPARSE_FROM: dict[str, int] = {"hpipm": 20, "piqp": 80, "osqp": 80, "clarabel": 80}
#: the backends whose sparse step overtakes their condensed one (the keys of :data:`SPARSE_FROM`)
SPARSE_BACKENDS = tuple(SPARSE_FROM)

#: With no backend named: the size of the condensed QP (``nN``) from which :data:`LONG` is
#: preferred to :data:`SHORT`. Measured with HPIPM's one-call step on its packed arguments
#: (``bench --horizons 5,8,10,12,15,20 --backends daqp,hpipm --forms condensed,sparse --no-nmpc
#: --rounds 3``; on supply-vessel-long ``--horizons 5,6,7,8,10,12``; docs/performance.md,
#: "Choosing the form"): DAQP's condensed step against HPIPM's sparse one, mean and median in
#: microseconds. On paper-case1-disturbed 30.6/27.1 against 32.5/21.9 at N = 10 (40 variables),
#: 39.3/35.0 against 35.7/24.3 at N = 12 (48), 56.1/50.9 against 41.0/28.0 at N = 15 (60) and
#: 100.0/90.0 against 49.4/34.4 at N = 20 (80); on supply-vessel-long (n = 6) 32.7/27.2 against
#: 35.1/22.5 at N = 7 (42), 46.0/34.9 against 45.0/25.3 at N = 8 (48) and 60.3/50.8 against
#: 47.7/29.1 at N = 10 (60). HPIPM's median is the lower from 32-36 variables on, its mean (which
#: carries the steps its interior point solves) from 48, and from 60 on both are lower on both
#: vehicles by 21 % or more, so the rule switches at 60. (It switched at 80 before the packed
#: arguments, at 120 while HPIPM's step went through the runner's loop, and at 160 before the
#: active-set guess.)
AUTO_SPARSE_FROM = 60
#: the backends preferred below :data:`AUTO_SPARSE_FROM` variables, fastest first (each in its form
#: of :func:`auto_form`): DAQP's condensed step was the fastest of every backend and form at N = 5
#: and 10 on paper-case1-disturbed, then ProxQP's
SHORT = ("daqp", "proxqp", "hpipm", "piqp", "osqp", "clarabel", "highs")
#: the backends preferred from :data:`AUTO_SPARSE_FROM` variables on, fastest first at N = 100 on
#: paper-case1-disturbed (HPIPM 1729 us, PIQP 3520, OSQP 7797, Clarabel 13501, all sparse;
#: ProxQP 18856 and DAQP 27005, condensed; HiGHS 259117); supply-vessel-long at N = 50 has the
#: same first three (HPIPM 1593 us, PIQP 1672, OSQP 10568)
LONG = ("hpipm", "piqp", "osqp", "clarabel", "proxqp", "daqp", "highs")

#: the backend an LMPC with user constraints or costs is given when none is named (as before
#: ``form="auto"``: the cvxpy route then asks for a cvxpy backend)
PROBLEM_ROUTE_BACKEND = "osqp"


def auto_form(horizon: int, thrusters: int, backend: str) -> str:
    """The form ``form="auto"`` gives a named backend (:data:`SPARSE_FROM`, :data:`SPARSE_BACKENDS`).

    Parameters
    ----------
    horizon : int
        The prediction horizon ``N``.
    thrusters : int
        The vehicle's number of thrusters ``n`` (the condensed QP has ``nN`` variables).
    backend : str
        A backend name (any; one not in :data:`SPARSE_BACKENDS` gets the condensed form).

    Returns
    -------
    str
        ``"condensed"`` or ``"sparse"``.
    """
    threshold = SPARSE_FROM.get(backend)
    return "sparse" if threshold is not None and horizon * thrusters >= threshold else "condensed"


def preference(horizon: int, thrusters: int) -> tuple[str, ...]:
    """The backends in the rule's order for the condensed QP's size ``nN``.

    Parameters
    ----------
    horizon : int
        The prediction horizon ``N``.
    thrusters : int
        The vehicle's number of thrusters ``n``.

    Returns
    -------
    tuple of str
        :data:`LONG` from :data:`AUTO_SPARSE_FROM` variables on, else :data:`SHORT`.
    """
    return LONG if horizon * thrusters >= AUTO_SPARSE_FROM else SHORT


def auto_backend(horizon: int, thrusters: int, installed: Sequence[str] | None = None) -> tuple[str, str]:
    """The ``(backend, form)`` of an LMPC given neither (:data:`SHORT`, :data:`LONG`, :func:`auto_form`).

    Parameters
    ----------
    horizon : int
        The prediction horizon ``N``.
    thrusters : int
        The vehicle's number of thrusters ``n``.
    installed : sequence of str, optional
        The installed backends (default: :func:`solvers.available_backends`).

    Returns
    -------
    tuple of str
        The first installed backend of :data:`SHORT` (``nN`` below :data:`AUTO_SPARSE_FROM`) or
        of :data:`LONG`, and its form.

    Raises
    ------
    BackendUnavailableError
        If none of them is installed.
    """
    if installed is None:
        import solvers

        installed = solvers.available_backends()
    names = set(installed)
    order = preference(horizon, thrusters)
    for backend in order:
        if backend in names:
            return backend, auto_form(horizon, thrusters, backend)
    from ..errors import BackendUnavailableError

    raise BackendUnavailableError(
        f"no QP backend of the LMPC's rule is installed ({', '.join(order)}):"
        ' pip install "lmpc-cvx[daqp]" (or name a backend)'
    )


def choose_route(horizon: int, thrusters: int, backend: Any, form: str | None, problem_route: bool) -> tuple[Any, str]:
    """The LMPC's backend and form from its arguments: ``form="auto"`` and ``backend=None`` resolved.

    Parameters
    ----------
    horizon : int
        The prediction horizon ``N``.
    thrusters : int
        The vehicle's number of thrusters ``n``.
    backend : str, Backend or None
        The ``backend`` argument (``None``: not named).
    form : str or None
        The ``form`` argument: one of :data:`FORM_CHOICES` (``None``: ``"auto"``).
    problem_route : bool
        Whether problem (12) is solved through cvxpy (user constraints or costs, ``cvxpygen``,
        ``cvxpy:<SOLVER>``): ``"auto"`` is the condensed form there (the thrusts the only
        variables, the states expressions of them: :mod:`lmpc_cvx.formulation.dpp_forms`), and
        :data:`PROBLEM_ROUTE_BACKEND` is taken when no backend is named.

    Returns
    -------
    tuple
        ``(backend, form)``: the backend as given (or chosen, by name) and ``"condensed"`` or
        ``"sparse"``. With a form given and no backend: the first installed backend of the
        rule's order that takes the form.

    Raises
    ------
    UnknownNameError
        For a ``form`` not in :data:`FORM_CHOICES`.
    """
    form = "auto" if form is None else form  # None: the default before "auto" existed
    check_name("form", form, FORM_CHOICES)
    if problem_route:
        return (PROBLEM_ROUTE_BACKEND if backend is None else backend), ("condensed" if form == "auto" else form)
    if backend is None:
        if form == "auto":
            return auto_backend(horizon, thrusters)
        import solvers

        order = preference(horizon, thrusters)
        names = set(solvers.available_backends())
        takes = [b for b in order if b in names and (form == "condensed" or not is_dense_only(b))]
        return (takes[0] if takes else auto_backend(horizon, thrusters)[0]), form
    if form == "auto":
        return backend, auto_form(horizon, thrusters, backend) if isinstance(backend, str) else "condensed"
    return backend, form


def is_dense_only(backend: Any) -> bool:
    """Whether a backend (a name or an object) solves dense QPs only (its class's ``dense_only``).

    Parameters
    ----------
    backend : str or Backend
        A registry name (a built-in's class is looked up without creating it) or a backend.

    Returns
    -------
    bool
        True for DAQP and ProxQP; False for an unknown name or an object without the attribute.
    """
    if isinstance(backend, str):
        from solvers import registry

        try:
            return bool(getattr(registry.backend_class(backend), "dense_only", False))
        except Exception:  # a user backend or an unknown name: not a known dense-only one
            return False
    return bool(getattr(backend, "dense_only", False))


def check_form(backend: Any, form: str) -> None:
    """Refuse the sparse form for a dense-only backend, naming the argument and the value.

    Parameters
    ----------
    backend : Backend
        The LMPC's backend.
    form : str
        The resolved form.

    Raises
    ------
    InvalidArgumentError
        For ``form="sparse"`` with a dense-only backend (DAQP, ProxQP).
    """
    if form == "sparse" and is_dense_only(backend):
        name = getattr(backend, "name", backend)
        raise InvalidArgumentError(
            f"form='sparse' does not fit backend {name!r}, which solves dense QPs only (it would scatter the"
            " sparse QP's states into a larger dense problem): use form='condensed' or 'auto', or a sparse"
            " backend (hpipm, piqp, osqp, clarabel, highs)"
        )
