"""What a backend needs installed: its packages, whether they are there, their versions.

Listing backends must not import a solver, so :meth:`Installation.missing_requirement`
asks :func:`importlib.util.find_spec` (which does not import) and
:meth:`Installation.version` reads the distributions' metadata; only
:meth:`Installation.module` imports.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
from types import ModuleType
from typing import ClassVar

from .errors import BackendNotInstalledError

__all__ = ["Installation"]


class Installation:
    """The packages of a :class:`~solvers.BackendBase` (a base class of it).

    The class attributes ``package``, ``extra`` and ``extra_requirements`` of
    :class:`~solvers.BackendBase` name them.
    """

    # Set by BackendBase and the backends (documented there).
    name: str
    package: ClassVar[str]
    extra: ClassVar[str]
    extra_requirements: ClassVar[tuple[tuple[str, str], ...]]

    @classmethod
    def requirements(cls) -> tuple[tuple[str, str], ...]:
        """``(import name, pip extra)`` of every package the backend needs."""
        return ((cls.package, cls.extra), *cls.extra_requirements)

    @classmethod
    def missing_requirement(cls) -> tuple[str, str] | None:
        """The first ``(import name, extra)`` not installed, or ``None``.

        Uses :func:`importlib.util.find_spec`, which does not import.
        """
        for package, extra in cls.requirements():
            try:
                found = importlib.util.find_spec(package) is not None
            except (ImportError, ValueError):
                found = False
            if not found:
                return package, extra
        return None

    @classmethod
    def is_installed(cls) -> bool:
        """Whether every package the backend needs is installed."""
        return cls.missing_requirement() is None

    @classmethod
    def check_installed(cls) -> None:
        """Raise :class:`BackendNotInstalledError` if a package is missing."""
        missing = cls.missing_requirement()
        if missing is not None:
            raise BackendNotInstalledError(cls.name, *missing)

    @classmethod
    def version(cls) -> str | None:
        """Installed version(s) of the needed packages, ``None`` if missing.

        One package: its version (``"1.1.3"``). Several (cvxpy backends):
        ``"cvxpy 1.9.3, osqp 1.1.3"``.
        """
        versions = []
        for package, _ in cls.requirements():
            found = _distribution_version(package)
            if found is None:
                return None
            versions.append((package, found))
        if len(versions) == 1:
            return versions[0][1]
        return ", ".join(f"{p} {v}" for p, v in versions)

    @classmethod
    def module(cls, name: str | None = None) -> ModuleType:
        """Import and return the solver package (or the named module)."""
        try:
            return importlib.import_module(name or cls.package)
        except ImportError as exc:
            raise BackendNotInstalledError(cls.name, name or cls.package, cls.extra) from exc


def _distribution_version(package: str) -> str | None:
    """Version of the distribution that provides the import name ``package``."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        pass
    for dist in importlib.metadata.packages_distributions().get(package, []):
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None
