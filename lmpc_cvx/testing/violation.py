"""The failure of a constraint check at a step (an ``AssertionError`` that names it)."""

from __future__ import annotations

__all__ = ["ConstraintViolation"]


class ConstraintViolation(AssertionError):
    """A constraint failed at a step: the message names it; the step, its time and margin are attributes."""

    def __init__(self, constraint: str, step: int, t: float, margin: float, bound: float, failing: int) -> None:
        self.constraint, self.step, self.t, self.margin, self.bound = constraint, step, t, margin, bound
        super().__init__(
            f"{constraint} fails at step {step} (t = {t:g} s): margin {margin:.3g} > {bound:g}"
            f" ({failing} failing step{'s' if failing != 1 else ''} in all)"
        )
