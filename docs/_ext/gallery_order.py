"""The order of the examples in the gallery: from the first run to extending the library."""

from __future__ import annotations

import os

#: the examples, in the order of the gallery; an example not listed comes after them, by name
ORDER = (
    "quickstart.py",
    "paper_case1.py",
    "paper_case2.py",
    "waypoints.py",
    "custom_vehicle.py",
    "custom_constraints.py",
    "compare_solvers.py",
    "nmpc_reference.py",
    "theory_tools.py",
    "campaign.py",
    "custom_backend.py",
)


class ExampleOrder:
    """A ``within_subsection_order`` key of sphinx-gallery: the position in :data:`ORDER`.

    Parameters
    ----------
    src_dir : str
        The gallery's source directory (unused: the order is by file name).
    """

    def __init__(self, src_dir: str) -> None:
        self.src_dir = src_dir

    def __call__(self, filename: str) -> tuple[int, str]:
        name = os.path.basename(filename)
        return (ORDER.index(name) if name in ORDER else len(ORDER), name)

    def __repr__(self) -> str:
        return f"<{type(self).__name__}>"
