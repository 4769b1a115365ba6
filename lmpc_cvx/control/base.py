"""The controller interface shared by backstepping, the LMPC and the nonlinear reference.

A controller maps the measured ``(t, x)`` to the thrust to apply and a
:class:`StepRecord` of the step, which the closed-loop simulation stores. The
receding-horizon controllers (LMPC and NMPC) attach a :class:`SolverInfo` with
the same fields for both.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field, fields
from typing import Any

from .._validation import FloatArray
from .checks import ConstraintCheck, read_checks

#: Status of a step whose thrust came from the controller's own law or optimizer.
STATUS_OK = "ok"
#: Status of a step whose optimizer result was rejected and replaced by the auxiliary law.
STATUS_FALLBACK = "fallback"


_new_object = object.__new__
_set_attribute = object.__setattr__


@dataclass(frozen=True)
class SolverInfo:
    """What the optimizer of one receding-horizon step did (LMPC and NMPC alike).

    Attributes
    ----------
    solver : str
        The QP backend (``"daqp"``, ``"cvxpy-osqp"``, ...) or the NLP method (``"ipopt"``, ``"sqpmethod"``).
    status : str or None
        The solver's status of the last accepted (or the failed) solve: the neutral
        :class:`solvers.Status` value for a QP backend, IPOPT's or CasADi's return status for
        the NLP; ``None`` when no solve ran (the prediction failed, the budget was spent).
    message : str or None
        The solver's message, or the error that made the step fall back.
    iterations : int
        Solver iterations, summed over the subproblems of the step.
    subproblems : int
        QPs solved by the LMPC (more than one with SQP iterations), 1 for the NMPC.
    objective : float or None
        Objective of the accepted solution (the QP's for the LMPC, (12a) for the NMPC).
    contraction_margin : float
        ``g (u_0 - h_aux) / sum_i |g_i| u_max,i`` at the applied thrust: ``<= 1e-9`` is (12e)
        certified (see :data:`~lmpc_cvx.control.certify.CONTRACTION_RTOL`).
    contraction_satisfied : bool
        Whether the applied thrust satisfies (12e) to that tolerance (or (12e) is switched off).
        ``False`` only with ``auxiliary="unsaturated"`` on a step where no admissible thrust exists.
    repaired : bool
        Whether a violation within solver tolerance was projected away before application.
    warm_started : bool
        Whether the solver started from the previous step's solution (shifted plan or multipliers).
    converged : bool or None
        The LMPC's SQP (``max_iterations > 1``): whether the last QP's step from its iterate was
        within ``sqp_tol`` (a KKT point of (12)); ``None`` without SQP iterations.
    step_size : float or None
        The SQP's last step size (1: the QP's answer; less: the line search shortened it).
    merit_decrease : float or None
        The decrease of the cost (12a) on the nonlinear model over the step's SQP iterations.
    constraints : tuple of ConstraintCheck or None
        The user's constraints (:mod:`lmpc_cvx.constraints`), each measured on the plan and on
        the applied thrust; ``None`` without user constraints (or when no QP was solved).
    """

    solver: str
    status: str | None = None
    message: str | None = None
    iterations: int = 0
    subproblems: int = 0
    objective: float | None = None
    contraction_margin: float = 0.0
    contraction_satisfied: bool = True
    repaired: bool = False
    warm_started: bool = False
    converged: bool | None = None
    step_size: float | None = None
    merit_decrease: float | None = None
    constraints: tuple[ConstraintCheck, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dictionary.

        Integers and booleans are Python ``int`` and ``bool``; ``objective`` and
        ``contraction_margin`` are written as :func:`lmpc_cvx.io.encode_float` writes a float
        (a JSON number, or ``"NaN"``, ``"Infinity"``, ``"-Infinity"``); ``objective`` may be ``None``.

        Returns
        -------
        dict
            One key per field.
        """
        from ..io import encode_float

        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["iterations"] = int(self.iterations)
        data["subproblems"] = int(self.subproblems)
        data["objective"] = None if self.objective is None else encode_float(self.objective)
        data["contraction_margin"] = encode_float(self.contraction_margin)
        for key in ("contraction_satisfied", "repaired", "warm_started"):
            data[key] = bool(data[key])
        for key in _SQP_FIELDS:  # written only by SQP steps
            value = data.pop(key)
            if value is not None:
                data[key] = bool(value) if key == "converged" else encode_float(value)
        checks = data.pop("constraints")
        if checks is not None:  # written only with user constraints
            data["constraints"] = [check.to_dict() for check in checks]
        return data

    @classmethod
    def of(
        cls,
        *,
        solver: str,
        status: str | None,
        message: str | None,
        iterations: int,
        subproblems: int,
        objective: float | None,
        contraction_margin: float,
        contraction_satisfied: bool,
        repaired: bool,
        warm_started: bool,
    ) -> SolverInfo:
        """The record with every field given (by keyword), as the constructor makes it, at less cost.

        The SQP's fields (``converged``, ``step_size``, ``merit_decrease``) stay ``None``: an
        SQP step sets them on its record afterwards.

        A control step makes one per step: this sets the fields in one go instead of the frozen
        ``__init__``'s ten ``object.__setattr__`` calls (about a third of the time).
        The result compares and hashes as ``SolverInfo(...)`` of the same values.

        Parameters
        ----------
        solver : str
        status, message : str or None
        iterations, subproblems : int
        objective : float or None
        contraction_margin : float
        contraction_satisfied, repaired, warm_started : bool
            The fields, as the class documents them.

        Returns
        -------
        SolverInfo
            The record.
        """
        return cls._in_order(
            solver,
            status,
            message,
            iterations,
            subproblems,
            objective,
            contraction_margin,
            contraction_satisfied,
            repaired,
            warm_started,
        )

    @classmethod
    def _in_order(
        cls,
        solver: str,
        status: str | None,
        message: str | None,
        iterations: int,
        subproblems: int,
        objective: float | None,
        contraction_margin: float,
        contraction_satisfied: bool,
        repaired: bool,
        warm_started: bool,
    ) -> SolverInfo:
        """:meth:`of` with the fields in the order of the class (for the per-step caller, whose call is checked)."""
        info = _new_object(cls)
        _set_attribute(
            info,
            "__dict__",
            {
                "solver": solver,
                "status": status,
                "message": message,
                "iterations": iterations,
                "subproblems": subproblems,
                "objective": objective,
                "contraction_margin": contraction_margin,
                "contraction_satisfied": contraction_satisfied,
                "repaired": repaired,
                "warm_started": warm_started,
            },
        )
        return info

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, null_is_nan: bool = False) -> SolverInfo:
        """Inverse of :meth:`to_dict`; every field is checked.

        Parameters
        ----------
        data : dict
            As written by :meth:`to_dict`; only ``solver`` is required.
        null_is_nan : bool
            Read ``null`` as NaN for ``contraction_margin`` (files of schema
            ``lmpc-cvx/simulation-result/1``).

        Returns
        -------
        SolverInfo
            The record.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            On an unknown or missing key or a value of the wrong type; ``where`` names the key.
        """
        from ..errors import ResultFileError
        from ..io import decode_float, decode_optional_float

        if not isinstance(data, dict):
            raise ResultFileError(f"expected an object, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ResultFileError(f"unknown SolverInfo fields {sorted(unknown)}")
        if "solver" not in data:
            raise ResultFileError("missing key", "solver")

        def text(key: str, optional: bool) -> Any:
            value = data.get(key)
            if isinstance(value, str) or (optional and value is None):
                return value
            raise ResultFileError(f"expected a string{' or null' if optional else ''}, got {value!r:.60}", key)

        def integer(key: str) -> int:
            value = data.get(key, 0)
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            raise ResultFileError(f"expected an integer, got {value!r:.60}", key)

        def flag(key: str, default: bool) -> bool:
            value = data.get(key, default)
            if isinstance(value, bool):
                return value
            raise ResultFileError(f"expected true or false, got {value!r:.60}", key)

        return cls(
            solver=text("solver", False),
            status=text("status", True),
            message=text("message", True),
            iterations=integer("iterations"),
            subproblems=integer("subproblems"),
            objective=decode_optional_float(data.get("objective"), "objective"),
            contraction_margin=decode_float(
                data.get("contraction_margin", 0.0), "contraction_margin", null_is_nan=null_is_nan
            ),
            contraction_satisfied=flag("contraction_satisfied", True),
            repaired=flag("repaired", False),
            warm_started=flag("warm_started", False),
            converged=None if data.get("converged") is None else flag("converged", False),
            step_size=decode_optional_float(data.get("step_size"), "step_size"),
            merit_decrease=decode_optional_float(data.get("merit_decrease"), "merit_decrease"),
            constraints=read_checks(data.get("constraints")),
        )


#: the fields of :class:`SolverInfo` that only an SQP step sets (and writes)
_SQP_FIELDS = ("converged", "step_size", "merit_decrease")


@dataclass
class StepRecord:
    """What happened at one control step.

    Attributes
    ----------
    t : float
        Time of the step [s].
    status : str
        ``"ok"`` or ``"fallback"`` (the optimizer's answer was replaced by the auxiliary law).
    fallback_reason : str or None
        Why the answer was replaced (a :class:`~lmpc_cvx.control.certify.FallbackReason`; ``None`` when
        it was not).
    time_s : float
        Wall time spent in the controller for this step [s].
    phases_s : dict of str to float
        The same time split into phases (e.g. ``warm_start``, ``build``, ``solve``) [s].
    solver : SolverInfo or None
        The optimizer's account of the step (LMPC and NMPC); ``None`` for closed-form laws.
    info : dict
        Further controller-specific numbers (backstepping: ``V2``, ``V2_dot``). JSON-serializable.
    """

    t: float
    status: str = STATUS_OK
    fallback_reason: str | None = None
    time_s: float = 0.0
    phases_s: dict[str, float] = field(default_factory=dict)
    solver: SolverInfo | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary.

        ``t``, ``time_s`` and the values of ``phases_s`` are written as
        :func:`lmpc_cvx.io.encode_float` writes a float (a JSON number, or ``"NaN"``,
        ``"Infinity"``, ``"-Infinity"``), ``solver`` by :meth:`SolverInfo.to_dict` and the
        free-form ``info`` by :func:`lmpc_cvx.io.encode_value` (non-finite floats as
        ``{"$float": "NaN"}``, so that strings stay strings).

        Returns
        -------
        dict
            The keys ``t``, ``status``, ``fallback_reason``, ``time_s``, ``phases_s``, ``solver``, ``info``.
        """
        from ..io import encode_float, encode_value

        return {
            "t": encode_float(self.t),
            "status": self.status,
            "fallback_reason": self.fallback_reason,
            "time_s": encode_float(self.time_s),
            "phases_s": {str(k): encode_float(v) for k, v in self.phases_s.items()},
            "solver": None if self.solver is None else self.solver.to_dict(),
            "info": encode_value(dict(self.info)),
        }

    @classmethod
    def of(
        cls,
        *,
        t: float,
        status: str,
        fallback_reason: str | None,
        time_s: float,
        phases_s: dict[str, float],
        solver: SolverInfo | None,
    ) -> StepRecord:
        """The record of a step with an empty ``info``, as the constructor makes it, at less cost.

        Parameters
        ----------
        t : float
        status : str
        fallback_reason : str or None
        time_s : float
        phases_s : dict of str to float
        solver : SolverInfo or None
            The fields, as the class documents them.

        Returns
        -------
        StepRecord
            The record (equal to ``StepRecord(...)`` of the same values).
        """
        return cls._in_order(t, status, fallback_reason, time_s, phases_s, solver)

    @classmethod
    def _in_order(
        cls,
        t: float,
        status: str,
        fallback_reason: str | None,
        time_s: float,
        phases_s: dict[str, float],
        solver: SolverInfo | None,
    ) -> StepRecord:
        """:meth:`of` with the fields in the order of the class (for the per-step caller, whose call is checked)."""
        record = _new_object(cls)
        record.__dict__ = {
            "t": t,
            "status": status,
            "fallback_reason": fallback_reason,
            "time_s": time_s,
            "phases_s": phases_s,
            "solver": solver,
            "info": {},
        }
        return record

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, null_is_nan: bool = False) -> StepRecord:
        """Inverse of :meth:`to_dict`; every field is checked.

        Parameters
        ----------
        data : dict
            As written by :meth:`to_dict`; only ``t`` is required.
        null_is_nan : bool
            Read ``null`` as NaN where a float is expected (files of schema
            ``lmpc-cvx/simulation-result/1``).

        Returns
        -------
        StepRecord
            The record.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            On an unknown or missing key or a value of the wrong type; ``where`` names the key.
        """
        from ..errors import ResultFileError
        from ..io import decode_float, decode_value

        if not isinstance(data, dict):
            raise ResultFileError(f"expected an object, got {type(data).__name__}")
        known = {"t", "status", "fallback_reason", "time_s", "phases_s", "solver", "info"}
        unknown = set(data) - known
        if unknown:
            raise ResultFileError(f"unknown StepRecord fields {sorted(unknown)}")
        if "t" not in data:
            raise ResultFileError("missing key", "t")
        status = data.get("status", STATUS_OK)
        if not isinstance(status, str):
            raise ResultFileError(f"expected a string, got {status!r:.60}", "status")
        reason = data.get("fallback_reason")
        if reason is not None and not isinstance(reason, str):
            raise ResultFileError(f"expected a string or null, got {reason!r:.60}", "fallback_reason")
        phases = data.get("phases_s", {})
        if not isinstance(phases, dict):
            raise ResultFileError(f"expected an object, got {phases!r:.60}", "phases_s")
        info = data.get("info", {})
        if not isinstance(info, dict):
            raise ResultFileError(f"expected an object, got {info!r:.60}", "info")
        solver = data.get("solver")
        try:
            solver_info = None if solver is None else SolverInfo.from_dict(solver, null_is_nan=null_is_nan)
        except ResultFileError as exc:
            raise exc.located("solver") from None
        return cls(
            t=decode_float(data["t"], "t", null_is_nan=null_is_nan),
            status=status,
            fallback_reason=reason,
            time_s=decode_float(data.get("time_s", 0.0), "time_s", null_is_nan=null_is_nan),
            phases_s={k: decode_float(v, f"phases_s.{k}", null_is_nan=null_is_nan) for k, v in phases.items()},
            solver=solver_info,
            info=decode_value(info, "info"),
        )


class Controller(abc.ABC):
    """A feedback law ``(t, x) -> thrust`` with a record of each step."""

    #: short name used in results and on the command line
    name: str = "controller"
    #: QP or NLP backend name, ``None`` where there is none
    backend: str | None = None

    @property
    def lookahead(self) -> float:
        """float: How far past ``t`` the controller evaluates the reference [s] (0 for a law)."""
        return 0.0

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget any state kept between steps (warm starts); called by ``simulate``."""

    @abc.abstractmethod
    def control(self, t: float, x: FloatArray) -> tuple[FloatArray, StepRecord]:
        """Return the thrust to apply at ``(t, x)`` and the step's record.

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (6,)
            Measured state ``[x, y, psi, surge, sway, r]``.

        Returns
        -------
        thrust : ndarray, shape (4,)
            Thrust to apply [N].
        record : StepRecord
            What happened at the step.
        """
