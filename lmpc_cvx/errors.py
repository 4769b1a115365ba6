"""The exception hierarchy of :mod:`lmpc_cvx`.

Every error the library raises on purpose derives from :class:`LmpcError`, so a
caller can catch them all with one ``except`` clause. Input errors also derive
from :class:`ValueError` so that generic code that expects one keeps working.
"""

from __future__ import annotations


class LmpcError(Exception):
    """Root of every error raised on purpose by :mod:`lmpc_cvx`."""


class InvalidArgumentError(LmpcError, ValueError):
    """An argument has the wrong shape, type or value.

    The message names the argument and the offending value.
    """


class AssumptionViolationError(InvalidArgumentError):
    """A reference trajectory violates Assumption 1 of the paper (speed > 0)."""


class UnknownNameError(InvalidArgumentError):
    """An unknown scenario, controller or integrator name; the message lists the known ones."""


class UnknownBackendError(UnknownNameError):
    """An unknown QP backend name; the message lists the known backends."""


class BackendUnavailableError(LmpcError, ImportError):
    """A known QP backend whose package is not installed; the message names the pip extra."""


class SimulationError(LmpcError, RuntimeError):
    """A closed-loop simulation could not continue (e.g. a non-finite plant state).

    The partial result computed up to the failure is attached as ``result``.
    """

    def __init__(self, message: str, result: object | None = None) -> None:
        super().__init__(message)
        self.result = result
