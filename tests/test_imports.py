"""The package is a stack (docs/contributing.md#the-stack): each package imports only those below it and
the leaves, a command only what it runs, and no module imports itself through a circle."""

import ast
import sys

import pytest
from conftest import ROOT

PACKAGE = ROOT / "countgrid"
# Bottom to top, as docs/contributing.md draws them. A package may import its own modules and any package
# below it; the leaves (countgrid.errors, files, choices, paths) are below every package.
STACK = ["model", "engines", "robot", "config", "store", "runs", "command", "report", "tune", "fit", "bench"]
LEAVES = {"errors", "files", "choices", "paths"}
# What users type: each may import anything, and nothing imports it.
COMMANDS = {"countgrid.__main__", "countgrid.inspect", "countgrid.reference", "countgrid.robot.tables",
            *(f"countgrid.{p}.__main__" for p in [*STACK, "store"])}


def module_name(path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported(name: str, path, known: set) -> set:
    """Every countgrid module `name` imports, wherever the import statement is (inside a function, under
    TYPE_CHECKING: a circle of types is a circle), each resolved to the module (`from countgrid.runs import
    grid` is countgrid.runs.grid)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target.startswith("countgrid.") and target != name:
                found.add(target)
    return found


def graph() -> dict:
    known = set(modules())
    return {name: imported(name, path, known) for name, path in modules().items()}


def floor(name: str) -> float:
    parts = name.split(".")
    if name in COMMANDS:
        return float("inf")
    if name == "countgrid" or (len(parts) == 2 and parts[1] in LEAVES):
        return -1
    if parts[1] in STACK:
        return STACK.index(parts[1])
    raise AssertionError(f"{name} is in no floor of the stack: put it in a package of STACK or among the LEAVES")


def test_every_module_is_in_a_floor_of_the_stack():
    stray = []
    for name in modules():
        try:
            floor(name)
        except AssertionError as error:
            stray.append(str(error))
    assert not stray, "\n".join(stray)


def test_no_import_runs_up_the_stack_and_nothing_imports_a_command():
    def allowed(a: str, b: str) -> bool:
        # below, or the same package, or two leaves (their circles are the next test's)
        return b not in COMMANDS and (floor(b) < floor(a) or a.split(".")[:2] == b.split(".")[:2]
                                      or floor(a) == floor(b) == -1)

    up = [f"{a} (floor {floor(a)}) imports {b} (floor {floor(b)})"
          for a, targets in graph().items() for b in sorted(targets) if not allowed(a, b)]
    assert not up, "\n".join(up)


def test_no_module_imports_itself_through_a_circle():
    edges = graph()
    circles, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                circles.append(" -> ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert not circles, "\n".join(circles)


def test_the_check_finds_a_circle_and_an_import_up_the_stack(tmp_path, monkeypatch):
    # a control: two modules of a fake package, the lower importing the higher and back
    fake = tmp_path / "countgrid"
    for folder in ("model", "runs"):
        (fake / folder).mkdir(parents=True)
        (fake / folder / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "model" / "network.py").write_text("from countgrid.runs import grid\n")
    (fake / "runs" / "grid.py").write_text("def f():\n    from countgrid.model.network import X\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    with pytest.raises(AssertionError, match="countgrid.model.network .floor 0. imports countgrid.runs.grid"):
        test_no_import_runs_up_the_stack_and_nothing_imports_a_command()
    circle = "countgrid.model.network -> countgrid.runs.grid -> countgrid.model.network"
    with pytest.raises(AssertionError, match=circle):
        test_no_module_imports_itself_through_a_circle()


def test_importing_countgrid_registers_nothing_with_hydra_or_omegaconf():
    import subprocess

    code = ("import countgrid.config, countgrid.command.cli, countgrid.runs.runner\n"
            "from hydra.core.config_store import ConfigStore\nfrom omegaconf import OmegaConf\n"
            "assert not any(k.startswith('countgrid') for k in ConfigStore.instance().repo), 'a schema'\n"
            "assert not OmegaConf.has_resolver('countgrid_cpus') and not OmegaConf.has_resolver('countgrid_help')\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)
