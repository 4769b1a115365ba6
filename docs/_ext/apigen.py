"""Write the reStructuredText sources of the API reference from the packages themselves.

Every public name is documented exactly once, under the name users import it by:

* a function, class or exception listed in the ``__all__`` of a package (``lmpc_cvx``,
  ``lmpc_cvx.vehicles``, ``lmpc_cvx.theory``, ``lmpc_cvx.campaign``, ``solvers``) is documented
  under the top-most such package (``lmpc_cvx.LMPC``, not ``lmpc_cvx.control.lmpc.LMPC``), unless that
  name is also a module's (the function ``lmpc_cvx.vehicles`` and the subpackage of that name);
* every other public function, class and exception under the module that defines it;
* module-level data with a ``#:`` comment under the module that defines it.

Each package and each public module (no part of its name starting with ``_``) gets a page:
its docstring, a summary table of what it documents (one stub page per object, made by
autosummary) and links to what it defines but is documented elsewhere. The pages are
written to ``docs/api/generated/`` (not kept in version control) before Sphinx reads the
sources, so a new module or function appears in the reference without editing the docs.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

#: the packages whose ``__all__`` defines the public names, top-most first
PACKAGES = ("lmpc_cvx", "lmpc_cvx.vehicles", "lmpc_cvx.theory", "lmpc_cvx.campaign", "solvers")
#: the distributions' root packages: every public module under them gets a page
ROOTS = ("lmpc_cvx", "solvers")

#: the groups of the ``lmpc_cvx`` page, in order (names not listed go to "Other")
GROUPS: dict[str, list[tuple[str, list[str]]]] = {
    "lmpc_cvx": [
        (
            "Vehicles and models",
            [
                "FalconModel",
                "FalconParameters",
                "VehicleModel",
                "VehicleParameters",
                "ThrustBox",
                "thruster_matrix",
                "vehicle",
                "vehicles",
            ],
        ),
        ("Reference", ["Trajectory", "AugmentedReference", "augmented_reference", "rotation", "wrap_angle"]),
        (
            "Controllers",
            ["Controller", "Backstepping", "LMPC", "HorizonSettings", "Plan", "StepRecord", "SolverInfo"],
        ),
        ("Closed loop", ["simulate", "SimulationResult", "InertialForce"]),
        (
            "Scenarios and factories",
            ["Scenario", "scenario", "scenario_names", "run_scenario", "make_controller", "controller_names"],
        ),
        (
            "Errors",
            [
                "LmpcError",
                "InvalidArgumentError",
                "AssumptionViolationError",
                "TrajectorySpanError",
                "UnknownNameError",
                "UnknownOptionError",
                "SimulationError",
                "OutputFileError",
                "ResultFileError",
            ],
        ),
    ],
    "solvers": [
        ("Problems and solutions", ["QP", "QPSolution", "QPStructure", "Status", "solve_qp"]),
        (
            "Errors",
            [
                "SolverError",
                "InvalidArgumentError",
                "InvalidOptionError",
                "InvalidQPError",
                "NativeSolverError",
                "UnknownBackendError",
                "BackendNotInstalledError",
                "BackendExistsError",
            ],
        ),
        (
            "Backends and the registry",
            [
                "Backend",
                "BackendBase",
                "get_backend",
                "available_backends",
                "all_backends",
                "backend_versions",
                "register",
                "unregister",
            ],
        ),
    ],
}


@dataclass
class Entry:
    """One public object: where it is defined and the name it is documented under."""

    module: str
    name: str
    kind: str  # "function", "class", "exception" or "data"
    documented_as: str = ""

    @property
    def canonical(self) -> str:
        return f"{self.module}.{self.name}"


@dataclass
class ModuleInfo:
    name: str
    module: ModuleType
    is_package: bool
    entries: list[Entry] = field(default_factory=list)


def _public_modules() -> list[str]:
    names: list[str] = []
    for root in ROOTS:
        package = importlib.import_module(root)
        names.append(root)
        for info in pkgutil.walk_packages(package.__path__, prefix=root + "."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                names.append(info.name)
    return sorted(set(names))


def _kind(obj: object) -> str | None:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj):
        return "function"
    return None


def _data_with_comments(modname: str) -> list[str]:
    """Module-level names assigned with a ``#:`` doc comment (on the lines above or after the value).

    The comments autodoc shows for data (Sphinx's ``ModuleAnalyzer`` reads them the same way);
    parsed here with :mod:`ast` so that the test suite can check the reference without Sphinx.
    """
    module = importlib.import_module(modname)
    try:
        source = inspect.getsource(module)
    except (OSError, TypeError):  # a module without source: no data to document
        return []
    lines = source.splitlines()
    names = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
            name = node.target.id
        else:
            continue
        above = lines[node.lineno - 2].strip() if node.lineno >= 2 else ""
        inline = "#:" in lines[node.lineno - 1]
        if (above.startswith("#:") or inline) and not name.startswith("_"):
            if not _is_type_alias(getattr(module, name, None)):
                names.append(name)
    return names


def _is_type_alias(value: object) -> bool:
    """A type alias (``Prepared = tuple[...]``) documents a type, not data a user reads."""
    import types

    return isinstance(value, (type, types.GenericAlias, types.UnionType)) or type(value).__module__ == "typing"


def collect() -> dict[str, ModuleInfo]:
    """Every public module with its public objects and the names they are documented under."""
    modules: dict[str, ModuleInfo] = {}
    for modname in _public_modules():
        module = importlib.import_module(modname)
        info = ModuleInfo(modname, module, hasattr(module, "__path__"))
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != modname:
                continue
            kind = _kind(obj)
            if kind is not None:
                info.entries.append(Entry(modname, name, kind))
        documented = {e.name for e in info.entries}
        for name in _data_with_comments(modname):
            if name not in documented and name in vars(module):
                info.entries.append(Entry(modname, name, "data"))
        modules[modname] = info
    # the documented name: the top-most package re-exporting it, unless that name is a module's
    for info in modules.values():
        for entry in info.entries:
            entry.documented_as = entry.canonical
            if entry.kind == "data":
                continue
            obj = getattr(info.module, entry.name)
            for package in PACKAGES:
                exported = getattr(importlib.import_module(package), "__all__", ())
                alias = f"{package}.{entry.name}"
                same = getattr(modules[package].module, entry.name, None) is obj
                if entry.name in exported and alias not in modules and same:
                    entry.documented_as = alias
                    break
    return modules


def _exported(modules: dict[str, ModuleInfo], package: str) -> list[tuple[str, Entry | None]]:
    """``(name, entry)`` for each name of a package's ``__all__`` (entry None: not an object of ours)."""
    by_object: dict[int, Entry] = {}
    data: dict[tuple[str, str], Entry] = {}
    for info in modules.values():
        for entry in info.entries:
            if entry.kind == "data":
                data[(entry.module, entry.name)] = entry
            else:
                by_object[id(getattr(info.module, entry.name))] = entry
    module = modules[package].module
    out: list[tuple[str, Entry | None]] = []
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        entry = by_object.get(id(obj)) if _kind(obj) else None
        if entry is None:  # data: found by the module whose comment documents it
            entry = next((e for (m, n), e in data.items() if n == name and getattr(modules[m].module, n) is obj), None)
        out.append((name, entry))
    return out


def _groups_by_module(modules: dict[str, ModuleInfo], exported: list[tuple[str, Entry | None]]) -> list:
    """The exported names grouped by the module that defines them, titled by its docstring's first line."""
    order: dict[str, list[str]] = {}
    for name, entry in exported:
        if entry is not None and entry.kind != "data":
            order.setdefault(entry.module, []).append(name)
    groups = []
    for module, names in order.items():
        doc = (modules[module].module.__doc__ or module).strip().splitlines()[0].rstrip(".")
        title = f"{doc} (``{module.rsplit('.', 1)[-1]}``)" if module in modules and "." in module else doc
        groups.append((title, names))
    return groups


def _underline(title: str, char: str = "=") -> str:
    return f"{title}\n{char * len(title)}\n"


def _table(names: list[str], current: str, *, toctree: bool) -> str:
    """An autosummary table; names under the page's module are written relative to it, as autosummary wants."""
    if not names:
        return ""
    lines = [".. autosummary::"]
    if toctree:
        lines.append("   :toctree: .")
    lines.append("   :nosignatures:")
    lines.append("")
    for name in names:
        relative = name[len(current) + 1 :] if name.startswith(current + ".") else name
        lines.append(f"   {'~' if '.' in relative else ''}{relative}")
    return "\n".join(lines) + "\n\n"


def _rubric(title: str) -> str:
    return f".. rubric:: {title}\n\n"


def _module_page(modules: dict[str, ModuleInfo], info: ModuleInfo) -> str:
    name = info.name
    out = [_underline(f"``{name}``"), f"\n.. automodule:: {name}\n\n"]
    mine = [e for e in info.entries if e.kind != "data" and e.documented_as.rsplit(".", 1)[0] == name]
    elsewhere = [e for e in info.entries if e.kind != "data" and e not in mine]
    if info.is_package:
        exported = _exported(modules, name)
        here = {e.documented_as for _, e in exported if e is not None and e.kind != "data"}
        groups = GROUPS.get(name) or _groups_by_module(modules, exported)
        grouped = {n for _, names in groups for n in names}
        by_name = {n: e for n, e in exported}
        for title, names in groups:
            listed = [by_name[n].documented_as for n in names if by_name.get(n) is not None]
            mine_here = [n for n in listed if n.startswith(name + ".") and n.count(".") == name.count(".") + 1]
            other = [n for n in listed if n not in mine_here]
            out.append(_underline(title, "-") + "\n")
            out.append(_table(mine_here, name, toctree=True))
            if other:
                out.append(_rubric("Also exported here") + _table(other, name, toctree=False))
        rest = [e for n, e in exported if e is not None and e.kind != "data" and n not in grouped]
        rest_mine = [e.documented_as for e in rest if e.documented_as == f"{name}.{e.name}"]
        rest_other = [e.documented_as for e in rest if e.documented_as != f"{name}.{e.name}"]
        own = [e.documented_as for e in mine if e.documented_as not in here]  # defined here, not in __all__
        if rest_mine or own:
            out.append(_underline("Other names" if groups else "Names", "-") + "\n")
            out.append(_table(rest_mine + own, name, toctree=True))
        if rest_other:
            out.append(_rubric("Also exported here") + _table(rest_other, name, toctree=False))
        data = [e for _, e in exported if e is not None and e.kind == "data"]
        version = (
            getattr(info.module, "__version__", None) if "__version__" in getattr(info.module, "__all__", ()) else None
        )
        if data or version:
            out.append(_underline("Data", "-") + "\n")
            out.append(_table([e.canonical for e in data], name, toctree=False))
        if version:
            out.append(f".. py:data:: __version__\n   :value: {version!r}\n\n   The version of the package.\n\n")
        for entry in info.entries:
            if entry.kind == "data":
                out.append(f".. autodata:: {entry.canonical}\n\n")
        subs = sorted(m for m in modules if m.startswith(name + ".") and m.count(".") == name.count(".") + 1)
        if subs:
            out.append(_underline("Modules", "-") + "\n")
            out.append("".join(f"* :mod:`{m}`\n" for m in subs) + "\n")
        return "".join(out)
    for kind, title in (("class", "Classes"), ("function", "Functions"), ("exception", "Exceptions")):
        names = [e.documented_as for e in mine if e.kind == kind]
        if names:
            out.append(_rubric(title) + _table(names, name, toctree=True))
    if elsewhere:
        out.append(_rubric("Defined here, documented under the package that exports them"))
        out.append(_table([e.documented_as for e in elsewhere], name, toctree=False))
    data = [e for e in info.entries if e.kind == "data"]
    if data:
        out.append(_rubric("Data"))
        out += [f".. autodata:: {e.canonical}\n\n" for e in data]
    return "".join(out)


def write(out_dir: Path) -> dict[str, ModuleInfo]:
    """Write one page per public module into ``out_dir`` and the list of modules; return them."""
    modules = collect()
    out_dir.mkdir(parents=True, exist_ok=True)
    for info in modules.values():
        _write_if_changed(out_dir / f"{info.name}.rst", _module_page(modules, info))
    lines = [_underline("All modules"), "Every public module that is not a package, with what it documents.\n\n"]
    for root in ROOTS:
        lines.append(_underline(f"``{root}``", "-") + "\n")
        lines.append(".. toctree::\n   :maxdepth: 1\n\n")
        lines += [f"   {m}\n" for m in modules if (m == root or m.startswith(root + ".")) and m not in PACKAGES]
        lines.append("\n")
    _write_if_changed(out_dir / "modules.rst", "".join(lines))
    marker = out_dir / ".modules"  # the module pages of the last run: remove those of vanished modules
    previous = set(marker.read_text().split()) if marker.exists() else set()
    for stale in previous - set(modules):
        (out_dir / f"{stale}.rst").unlink(missing_ok=True)
    _write_if_changed(marker, "\n".join(modules) + "\n")
    return modules


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def documented_names(modules: dict[str, ModuleInfo]) -> set[str]:
    """Every name the reference documents (for the completeness check of the test suite)."""
    return {e.documented_as for info in modules.values() for e in info.entries}
