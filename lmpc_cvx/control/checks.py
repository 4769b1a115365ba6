"""The record of the user's constraints at one step: measured on the plan and on the applied thrust."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["ConstraintCheck", "read_checks"]


def read_checks(value: Any) -> tuple[ConstraintCheck, ...] | None:
    """The ``constraints`` of :meth:`~lmpc_cvx.control.base.SolverInfo.to_dict` read back.

    Parameters
    ----------
    value : list or None
        As written.

    Returns
    -------
    tuple of ConstraintCheck or None
        The checks.

    Raises
    ------
    lmpc_cvx.errors.ResultFileError
        For anything else.
    """
    from ..errors import ResultFileError

    if value is None:
        return None
    if not isinstance(value, list):
        raise ResultFileError(f"expected a list, got {value!r:.60}", "constraints")
    return tuple(ConstraintCheck.from_dict(item) for item in value)


@dataclass(frozen=True)
class ConstraintCheck:
    """One user constraint at one step: its largest violation on the plan and on the applied thrust.

    The plan is the QP's answer; the applied thrust is checked on the plan with its first
    thrust replaced by the applied one and the states predicted again by the step's
    linearized dynamics (the warm start's thrusts after it when the QP gave no plan).

    Attributes
    ----------
    name : str
        The constraint's name.
    plan : float
        ``max(0, row)`` over its rows at the plan (units of the constraint; NaN: no plan).
    applied : float
        The same with the applied first thrust.
    tolerance : float
        The violation up to which the constraint counts as held.
    """

    name: str
    plan: float
    applied: float
    tolerance: float

    @property
    def held_plan(self) -> bool:
        """bool: Whether the plan satisfies the constraint (to :attr:`tolerance`)."""
        return bool(self.plan <= self.tolerance)

    @property
    def held_applied(self) -> bool:
        """bool: Whether the applied thrust satisfies it (to :attr:`tolerance`)."""
        return bool(self.applied <= self.tolerance)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dictionary (floats as :func:`lmpc_cvx.io.encode_float` writes them).

        Returns
        -------
        dict
            ``name``, ``plan``, ``applied``, ``tolerance``.
        """
        from ..io import encode_float

        return {
            "name": self.name,
            "plan": encode_float(self.plan),
            "applied": encode_float(self.applied),
            "tolerance": encode_float(self.tolerance),
        }

    @classmethod
    def from_dict(cls, data: Any) -> ConstraintCheck:
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        data : dict
            As :meth:`to_dict` writes it.

        Returns
        -------
        ConstraintCheck
            The check.

        Raises
        ------
        lmpc_cvx.errors.ResultFileError
            On a missing or malformed key.
        """
        from ..errors import ResultFileError
        from ..io import decode_float

        if not isinstance(data, dict) or set(data) != {"name", "plan", "applied", "tolerance"}:
            raise ResultFileError(f"expected name, plan, applied and tolerance, got {data!r:.80}", "constraints")
        if not isinstance(data["name"], str):
            raise ResultFileError(f"expected a string, got {data['name']!r:.60}", "constraints.name")
        return cls(
            data["name"], *(decode_float(data[key], f"constraints.{key}") for key in ("plan", "applied", "tolerance"))
        )
