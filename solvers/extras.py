"""The native details of an answer: the scalar fields of a solver's info object (:func:`scalar_fields`).

A backend's ``_solve`` puts them in ``RawResult.extras``, which become
:attr:`QPSolution.extras <solvers.qp.QPSolution.extras>`.
"""

from __future__ import annotations

import enum
import operator
from collections.abc import Callable, Iterable, Mapping
from types import SimpleNamespace
from typing import Any

import numpy as np

__all__ = ["scalar_fields"]


def scalar_fields(obj: Any, names: Iterable[str] | None = None) -> dict[str, Any]:
    """The scalar public fields of a native info object (or mapping).

    Parameters
    ----------
    obj : object or mapping
        E.g. a solver's info object; a mapping is read by key.
    names : iterable of str, optional
        The fields to read; default: every public attribute (or key) whose
        value is a scalar.

    Returns
    -------
    dict
        Field -> bool, int, float or str. Enumerations become their name;
        arrays, methods and other objects are left out.

    Notes
    -----
    Called on every solve, so it is kept cheap: the public fields of an
    object's type are listed (with :func:`dir`) once and then read with one
    :func:`operator.attrgetter`, and values of the plain scalar types are
    taken as they are.
    """
    if type(obj) is dict and names is None:  # the usual case, in one pass
        items: Iterable[tuple[str, Any]] = obj.items()
    else:
        items = zip(*_keys_and_values(obj, names), strict=True)
    out: dict[str, Any] = {}
    for key, value in items:
        if type(value) in _PLAIN_SCALARS:
            out[key] = value
        else:
            scalar = _scalar(value)
            if scalar is not None:
                out[key] = scalar
    return out


def _keys_and_values(obj: Any, names: Iterable[str] | None) -> tuple[list[str], list[Any]]:
    """The fields of ``obj`` that :func:`scalar_fields` reads, and their values."""
    if type(obj) is dict or isinstance(obj, Mapping):
        if names is None:
            keys = list(obj)
            values = [obj[k] for k in keys]
        else:
            keys = [k for k in names if k in obj]
            values = [obj[k] for k in keys]
    elif type(obj) is SimpleNamespace and names is None:
        fields = vars(obj)
        keys = _namespace_keys(tuple(fields))
        values = [fields[k] for k in keys]
    else:
        keys, values = _read_fields(obj, names)
    return keys, values


#: Values taken as they are by :func:`scalar_fields`.
_PLAIN_SCALARS = frozenset({bool, int, float, str})
#: (type, names or None) -> (field names, their attrgetter), for :func:`_read_fields`.
_READERS: dict[tuple[type, tuple[str, ...] | None], tuple[list[str], Callable[[Any], Any]]] = {}
#: Keys of a SimpleNamespace (in insertion order) -> its public keys, sorted as dir() sorts them.
_NAMESPACE_KEYS: dict[tuple[str, ...], list[str]] = {}
_NAMESPACE_KEYS_MAX = 512


def _namespace_keys(fields: tuple[str, ...]) -> list[str]:
    keys = _NAMESPACE_KEYS.get(fields)
    if keys is None:
        keys = sorted(k for k in fields if not k.startswith("_"))
        if len(_NAMESPACE_KEYS) < _NAMESPACE_KEYS_MAX:
            _NAMESPACE_KEYS[fields] = keys
    return keys


def _read_fields(obj: Any, names: Iterable[str] | None) -> tuple[list[str], list[Any]]:
    """Field names and values of ``obj``: ``names``, or its scalar public attributes (listed once per type)."""
    wanted = None if names is None else (names if type(names) is tuple else tuple(names))
    entry = _READERS.get((type(obj), wanted))
    if entry is None:
        if wanted is None:
            keys = [k for k in dir(obj) if not k.startswith("_") and _scalar(getattr(obj, k, None)) is not None]
        else:
            keys = list(wanted)
        entry = (keys, operator.attrgetter(*keys) if keys else lambda _: ())
        _READERS[(type(obj), wanted)] = entry
    keys, getter = entry
    try:
        got = getter(obj)
    except AttributeError:  # e.g. a field that this instance lacks
        return keys, [getattr(obj, k, None) for k in keys]
    return keys, [got] if len(keys) == 1 else list(got)


def _scalar(value: Any) -> bool | int | float | str | None:
    if type(value) in _PLAIN_SCALARS:
        return value
    if type(value) is np.ndarray:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, enum.Enum):
        return value.name
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    if hasattr(type(value), "__members__"):  # pybind11 / nanobind enumerations
        label = getattr(value, "name", None)
        if isinstance(label, str):
            return label
    return None
