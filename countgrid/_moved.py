"""The module paths docs/reference/api.md named before 0.5.0, kept for one release: 0.5.0 laid the package out
by stage (CHANGELOG.md), and each old path now reads from where its names went, with a DeprecationWarning.
Goes in 0.6.0 with the old paths. The lookups are by importlib, not import statements: an old path is no
part of the stack (tests/test_imports.py)."""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings


def moved(old: str, new: str, *also: str) -> None:
    """Module `old`, being imported, moved to `new`. Alone, `old` becomes `new` itself (every name, private
    ones too, and the same objects, so a monkeypatch through either path reaches both); where some of its
    names went to other modules (`also`), `old` reads each name from the first of them that has it."""
    warnings.warn(f"{old} moved to {new} in countgrid 0.5.0; the old path goes in 0.6.0", DeprecationWarning,
                  stacklevel=3)
    if not also:
        sys.modules[old] = importlib.import_module(new)
        return
    sys.modules[old].__getattr__ = lambda name: _first(old, (new, *also), name)[0]


def forward(package: str, modules: tuple[str, ...], name: str, names: frozenset[str] | None = None):
    """A name of the module that became package `package` (`from countgrid.model import Architecture`),
    for the package's __getattr__: read from the first of `modules` that has it, with a DeprecationWarning.
    `names`: the old module's names, where others live in those modules too."""
    # a submodule of the package (countgrid.report.build) is no moved name: the import system imports it
    # when this raises
    if importlib.util.find_spec(f"{package}.{name}") is not None or (names is not None and name not in names):
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    value, module = _first(package, modules, name)
    warnings.warn(f"{package}.{name} moved to {module}.{name} in countgrid 0.5.0; the old path goes in 0.6.0",
                  DeprecationWarning, stacklevel=3)
    setattr(sys.modules[package], name, value)  # warned once: a from-import asks twice
    return value


def _first(old: str, modules: tuple[str, ...], name: str) -> tuple[object, str]:
    """The name from the first of `modules` that has it, and that module's path."""
    for module in modules if not name.startswith("__") else ():
        if hasattr(target := importlib.import_module(module), name):
            return getattr(target, name), module
    raise AttributeError(f"module {old!r} has no attribute {name!r}")
