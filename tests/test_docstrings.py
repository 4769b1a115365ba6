"""Every public function and method of lmpc_cvx documents exactly its parameters, with types.

In the style of python-control's ``docstrings_test.py``: the numpydoc ``Parameters`` section
of each public callable (module functions, classes' ``__init__`` documented on the class,
public methods) must list the signature's parameters, in order, each as ``name : type``.
``*args`` / ``**kwargs`` are documented under their own names (``**overrides``).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from collections.abc import Callable, Iterator

import pytest
from numpydoc import docscrape  # a test dependency (pyproject: test extra)

import lmpc_cvx

#: modules whose names start with "_" are private; their contents are not checked
MODULES = sorted(
    name
    for _, name, _ in pkgutil.walk_packages(lmpc_cvx.__path__, prefix="lmpc_cvx.")
    if not any(part.startswith("_") for part in name.split("."))
)


def _public(module: object) -> Iterator[tuple[str, Callable[..., object]]]:
    """Public functions and classes defined in ``module`` (not re-exported from elsewhere)."""
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:  # type: ignore[attr-defined]
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj


def _callables() -> Iterator[tuple[str, Callable[..., object], Callable[..., object]]]:
    """(qualified name, object whose docstring documents it, the callable whose signature counts)."""
    for module_name in MODULES:
        module = importlib.import_module(module_name)
        for name, obj in _public(module):
            qual = f"{module_name}.{name}"
            if inspect.isfunction(obj):
                yield qual, obj, obj
                continue
            if issubclass(obj, BaseException):
                continue
            init = obj.__dict__.get("__init__")
            if init is not None and inspect.isfunction(init):
                yield qual, obj, init
            elif _is_dataclass_with_own_fields(obj):
                yield qual, obj, obj
            for attr, member in vars(obj).items():
                if attr.startswith("_") or not inspect.isfunction(member):
                    continue
                yield f"{qual}.{attr}", member, member
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and isinstance(member, (classmethod, staticmethod)):
                    yield f"{qual}.{attr}", member.__func__, member.__func__


def _is_dataclass_with_own_fields(cls: type) -> bool:
    return dataclasses.is_dataclass(cls) and "__init__" in cls.__dict__ and bool(cls.__dict__.get("__doc__"))


def _signature_names(fn: Callable[..., object]) -> list[str]:
    names = []
    for p in inspect.signature(fn).parameters.values():
        if p.name in ("self", "cls"):
            continue
        prefix = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}.get(p.kind, "")
        names.append(prefix + p.name)
    return names


def _documented(doc: str, fields: bool = False) -> list[tuple[str, str]]:
    """The ``Parameters`` (for a dataclass without them: the ``Attributes``, its fields) as (name, type)."""
    parsed = docscrape.NumpyDocString(doc)
    out = []
    section = parsed["Parameters"] or (parsed["Attributes"] if fields else [])
    for param in section:
        for name in param.name.split(","):
            out.append((name.strip(), param.type))
    return out


CASES = sorted({qual: (doc_owner, fn) for qual, doc_owner, fn in _callables()}.items())


@pytest.mark.parametrize("qual, owner, fn", [(q, o, f) for q, (o, f) in CASES], ids=[q for q, _ in CASES])
def test_documented_parameters_match_the_signature(qual: str, owner: object, fn: Callable[..., object]) -> None:
    doc = inspect.getdoc(owner)
    assert doc, f"{qual} has no docstring"
    expected = _signature_names(fn)
    documented = _documented(doc, fields=inspect.isclass(owner) and dataclasses.is_dataclass(owner))
    names = [name for name, _ in documented]
    if not expected and not names:
        return
    assert names == expected, f"{qual}: documents {names}, signature has {expected}"
    untyped = [name for name, kind in documented if not kind and not name.startswith("*")]
    assert not untyped, f"{qual}: parameters without a numpydoc type: {untyped}"


def test_the_check_covers_the_public_api() -> None:
    """The walk finds the controllers and the settings, so a silent empty parametrization cannot pass."""
    quals = {q for q, _ in CASES}
    for name in ("lmpc_cvx.control.lmpc.LMPC", "lmpc_cvx.settings.HorizonSettings", "lmpc_cvx.sim.loop.simulate"):
        assert name in quals
    assert len(quals) > 50
