"""The module paths docs/reference/api.md named before 0.5.0, kept for one release: 0.5.0 laid the package out
by stage (CHANGELOG.md), and each old path is now the module it moved to, with a DeprecationWarning. Goes in
0.6.0 with the old paths."""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings


def moved(old: str, new: str) -> None:
    """Make module `old`, being imported, the module `new` itself: every name, private ones too, and the same
    objects, so a monkeypatch through either path reaches both."""
    warnings.warn(f"{old} moved to {new} in countgrid 0.5.0; the old path goes in 0.6.0", DeprecationWarning,
                  stacklevel=3)
    sys.modules[old] = importlib.import_module(new)


def forward(package: str, modules: tuple[str, ...], name: str):
    """A name a module had before it became a package of the same path (`from countgrid.model import
    Architecture`), read through the package's __getattr__ from the first of `modules` it moved to, with a
    DeprecationWarning."""
    # a submodule of the package (countgrid.report.build) is not a moved name: the import system imports it
    # when this raises
    submodule = importlib.util.find_spec(f"{package}.{name}") is not None
    for module in modules if not (name.startswith("__") or submodule) else ():
        if hasattr(target := importlib.import_module(module), name):
            warnings.warn(f"{package}.{name} moved to {module}.{name} in countgrid 0.5.0; the old path goes in "
                          "0.6.0", DeprecationWarning, stacklevel=3)
            value = getattr(target, name)
            setattr(sys.modules[package], name, value)  # warned once: a from-import asks twice
            return value
    raise AttributeError(f"module {package!r} has no attribute {name!r}")
