"""A backend's options and native settings, checked when the backend is created.

The generic options (``eps_abs``, ``eps_rel``, ``max_iter``, ``time_limit``,
``verbose``) are checked against their ranges, and the native ``settings``
against the names the solver accepts (:meth:`Options.option_names`) and the
ranges of the native names that the generic options map to
(``option_checks``). Then a backend applies its native settings to the
solver's own settings object (one assignment per key, so that a rejected
value names its key: :func:`assign`) and sets up, and for some solvers
solves, a one-variable QP with them (:data:`TINY`), so that the checks of the
native library run at construction instead of failing every later solve.
What the native library prints while doing so is captured
(:func:`solvers._quiet.captured_c_output`) and quoted in the error
(:func:`native_text`, :func:`rejected`).
"""

from __future__ import annotations

import difflib
import enum
import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from .errors import InvalidOptionError

__all__ = ["TINY", "Options", "assign", "is_integer", "is_real", "native_text", "rejected"]


class Options:
    """The options and native settings of a :class:`~solvers.BackendBase` (a base class of it).

    The constructor of :class:`~solvers.BackendBase` documents the
    options; its class attributes give their defaults (``default_eps_abs``,
    ``default_eps_rel``, ``default_max_iter``), whether the solver has a time
    limit (``supports_time_limit``) and the range checks of native names
    (``option_checks``).
    """

    # Set by BackendBase and the backends (documented there).
    name: str
    default_eps_abs: ClassVar[float]
    default_eps_rel: ClassVar[float]
    default_max_iter: ClassVar[int]
    supports_time_limit: ClassVar[bool]
    option_checks: ClassVar[Mapping[str, str]]

    def _set_options(
        self,
        eps_abs: float | None,
        eps_rel: float | None,
        max_iter: int | None,
        time_limit: float | None,
        verbose: bool,
        settings: Mapping[str, Any] | None,
    ) -> None:
        """Check the constructor's options and set them (see :class:`~solvers.BackendBase`)."""
        self.eps_abs = _tolerance("eps_abs", self.default_eps_abs if eps_abs is None else eps_abs, self.name)
        self.eps_rel = _tolerance("eps_rel", self.default_eps_rel if eps_rel is None else eps_rel, self.name)
        if max_iter is None:
            max_iter = self.default_max_iter
        if not _is_count(max_iter):
            raise InvalidOptionError(
                f"max_iter must be a positive integer, got {max_iter!r}", option="max_iter", backend=self.name
            )
        self.max_iter = int(max_iter)
        if not _valid_seconds(time_limit):
            raise InvalidOptionError(
                f"time_limit must be a positive number of seconds or None, got {time_limit!r}",
                option="time_limit",
                backend=self.name,
            )
        limit = None if time_limit is None or math.isinf(time_limit) else float(time_limit)
        if limit is not None and not self.supports_time_limit:
            warnings.warn(
                f"backend {self.name!r} has no time limit; time_limit={time_limit} is ignored",
                UserWarning,
                stacklevel=3,  # the caller of BackendBase.__init__
            )
        self.time_limit: float | None = limit
        if not (isinstance(verbose, (bool, np.bool_)) or (is_integer(verbose) and verbose in (0, 1))):
            raise InvalidOptionError(f"verbose must be a bool, got {verbose!r}", option="verbose", backend=self.name)
        self.verbose = bool(verbose)
        self.settings: dict[str, Any] = self._settings_arg(settings)
        self._check_settings()

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """Names accepted as keys of ``settings``, sorted.

        Read from the native solver where it exposes them (its settings
        object, its defaults or its option list), so this imports the solver
        package.

        Returns
        -------
        tuple of str
            The valid names; empty for a backend that takes no native settings.
        """
        return tuple(sorted(cls._native_option_names()))

    @classmethod
    def _native_option_names(cls) -> frozenset[str]:
        """The valid native setting names (override; the default accepts none)."""
        return frozenset()

    @classmethod
    def _is_native_option(cls, name: str) -> bool:
        """Whether ``name`` is a valid native setting (override when the list is incomplete)."""
        return name in cls._native_option_names()

    def _check_native_settings(self) -> None:  # optional hook
        """Apply the native settings to a tiny native problem; raise :class:`InvalidOptionError` if rejected.

        Backends implement it with :meth:`_probe_settings` on the settings
        they would pass to the solver (derived options and ``settings``).
        """

    def _probe(self, values: Mapping[str, Any], owner: type[Options] | None = None) -> None:
        """Run ``owner._probe_settings(values)`` (default: this class's), remembering accepted values.

        The probes are deterministic, so values of plain scalar types that a
        probe accepted once are not probed again in this process.
        """
        owner = type(self) if owner is None else owner
        key = _probe_key(owner, values)
        if key is not None and key in _PROBED:
            return
        owner._probe_settings(values, self.name)
        if key is not None:
            if len(_PROBED) >= _PROBED_MAX:
                _PROBED.clear()
            _PROBED[key] = None

    @classmethod  # optional hook
    def _probe_settings(cls, values: Mapping[str, Any], backend: str) -> None:
        """Apply native ``values`` to a solver for a one-variable QP; raise :class:`InvalidOptionError`.

        A class method, so that a backend that reaches the same solver
        another way (the cvxpy backends) can reuse it; ``backend`` names the
        backend in the message.
        """

    @classmethod
    def _no_time_limit(cls) -> float:
        """The native ``time_limit`` value that means no limit."""
        return math.inf

    def _invalid(self, message: str, option: str | None = None) -> InvalidOptionError:
        """An :class:`InvalidOptionError` of this backend."""
        return InvalidOptionError(message, option=option, backend=self.name)

    def _settings_arg(self, settings: Any) -> dict[str, Any]:
        if settings is None:
            return {}
        if not isinstance(settings, Mapping):
            raise self._invalid(
                f"settings must be a mapping of native setting names to values, got {type(settings).__name__}"
            )
        for key in settings:
            if not isinstance(key, str):
                raise self._invalid(f"settings keys must be strings, got {key!r}")
        return dict(settings)

    def _check_settings(self) -> None:
        for key, value in self.settings.items():
            if not self._is_native_option(key):
                valid = self.option_names()
                close = difflib.get_close_matches(key, valid, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                listed = ", ".join(valid) if valid else f"none (backend {self.name!r} takes no native settings)"
                raise InvalidOptionError(
                    f"unknown setting {key!r} for backend {self.name!r}{hint}; valid settings: {listed}",
                    option=key,
                    backend=self.name,
                    valid=valid,
                )
            kind = self.option_checks.get(key)
            if kind is not None:
                test, requirement = _OPTION_CHECKS[kind]
                if not test(value):
                    raise self._invalid(
                        f"setting {key!r} of backend {self.name!r} must be {requirement}, got {value!r}", key
                    )
            elif isinstance(value, (float, np.floating)) and math.isnan(value):
                raise self._invalid(f"setting {key!r} of backend {self.name!r} must not be NaN", key)
        self._check_native_settings()


# ---------------------------------------------------------------- checks
_REALS = (int, float, np.integer, np.floating)
_INTEGERS = (int, np.integer)
_BOOLS = (bool, np.bool_)


def is_real(value: Any) -> bool:
    """A real number that is not a bool (Python and NumPy scalars)."""
    return isinstance(value, _REALS) and not isinstance(value, _BOOLS)


def is_integer(value: Any) -> bool:
    """An integer that is not a bool (Python and NumPy integers)."""
    return isinstance(value, _INTEGERS) and not isinstance(value, _BOOLS)


def _is_count(value: Any) -> bool:
    return is_integer(value) and value >= 1


#: Checks that ``option_checks`` can name: kind -> (test, requirement).
_OPTION_CHECKS: Mapping[str, tuple[Callable[[Any], bool], str]] = MappingProxyType(
    {
        "tolerance": (lambda v: is_real(v) and math.isfinite(v) and v >= 0, "a finite number >= 0"),
        "iterations": (_is_count, "a positive integer"),
        "seconds": (lambda v: is_real(v) and v > 0, "a positive number of seconds"),
        "seconds_or_zero": (lambda v: is_real(v) and v >= 0, "a number of seconds >= 0"),
    }
)


def _tolerance(name: str, value: Any, backend: str) -> float:
    if not is_real(value):
        raise InvalidOptionError(f"{name} must be a number, got {value!r}", option=name, backend=backend)
    if not (math.isfinite(value) and value >= 0):
        raise InvalidOptionError(f"{name} must be finite and >= 0, got {value!r}", option=name, backend=backend)
    return float(value)


def _valid_seconds(value: Any) -> bool:
    """Whether ``value`` is a valid time limit: ``None`` or a positive number (``inf`` included)."""
    return value is None or (is_real(value) and value > 0)


#: Settings accepted by a probe: (backend class, sorted (key, type, value) items) -> None.
_PROBED: dict[tuple[Any, ...], None] = {}
_PROBED_MAX = 512
_PLAIN = (bool, int, float, str, type(None))


def _probe_key(owner: type, values: Mapping[str, Any]) -> tuple[Any, ...] | None:
    """A hashable key for ``values`` if all are plain scalars (or enumerations), else ``None``."""
    items = []
    for key, value in values.items():
        if not (type(value) in _PLAIN or isinstance(value, enum.Enum) or hasattr(type(value), "__members__")):
            return None
        items.append((key, type(value), value))
    items.sort(key=lambda item: item[0])
    try:
        hash(tuple(items))
    except TypeError:
        return None
    return (owner, tuple(items))


# ------------------------------------------------- the native probe
class _Tiny:
    """The probe QP ``min 0.5 x^2  s.t.  -1 <= x <= 1`` in the forms the solvers take.

    The arrays are shared by every probe and read-only; the native solvers
    copy their inputs.
    """

    def __init__(self) -> None:
        self.P = _read_only(np.eye(1))
        self.q = _read_only(np.zeros(1))
        self.A = _read_only(np.eye(1))
        self.l = _read_only(-np.ones(1))
        self.u = _read_only(np.ones(1))
        self.P_csc = sp.csc_matrix(self.P)
        self.A_csc = sp.csc_matrix(self.A)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


#: The one-variable probe QP.
TINY = _Tiny()


def rejected(backend: str, detail: str, option: str | None = None) -> InvalidOptionError:
    """The error for settings that the native solver of ``backend`` rejects."""
    where = f"setting {option!r}" if option else "settings"
    return InvalidOptionError(f"invalid {where} for backend {backend!r}: {detail}", option=option, backend=backend)


def assign(target: Any, values: Mapping[str, Any], backend: str, skip: Iterable[str] = ()) -> None:
    """``setattr(target, key, value)`` for every item, naming the key of a rejected value.

    Parameters
    ----------
    target : object
        A native settings object (attributes typed by the native library).
    values : mapping
        Setting name -> value.
    backend : str
        Backend name, for the message.
    skip : iterable of str
        Keys not to assign (handled elsewhere).

    Raises
    ------
    InvalidOptionError
        If an assignment fails (wrong type, value out of the native range,
        unknown name).
    """
    skipped = set(skip)
    for key, value in values.items():
        if key in skipped:
            continue
        default = getattr(target, key, None)
        try:
            setattr(target, key, value)
        except Exception as exc:
            raise rejected(backend, f"{value!r} is not accepted ({_reason(exc, default)})", key) from None


def _reason(exc: Exception, default: Any) -> str:
    if isinstance(exc, TypeError):
        return f"wrong type: the native setting is of type {type(default).__name__}, default {default!r}"
    text = str(exc).strip().splitlines()
    first = text[0] if text else type(exc).__name__
    return f"{type(exc).__name__}: {first}; default {default!r}"


def native_text(captured: list[str]) -> str:
    """The non-empty lines a native library printed, joined with ``"; "``."""
    lines = [line.strip() for chunk in captured for line in chunk.splitlines()]
    return "; ".join(line for line in lines if line)
