"""The layout's rules that a reader can check by machine: no function over 60 lines, no class over 100, no
module over 400 (docs/contributing.md#the-stack)."""

import ast

from conftest import ROOT

LONGEST = 60


def test_no_function_is_over_60_lines():
    long = [f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for path in sorted((ROOT / "countgrid").rglob("*.py"))
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= LONGEST]
    assert not long, "functions over 60 lines: " + "; ".join(long)


def test_no_class_is_over_100_lines_and_no_module_over_400():
    paths = sorted((ROOT / "countgrid").rglob("*.py"))
    classes = [f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
               for path in paths for node in ast.walk(ast.parse(path.read_text()))
               if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > 100]
    modules = [f"{path.relative_to(ROOT)} ({n} lines)" for path in paths
               if (n := len(path.read_text().splitlines())) > 400]
    assert not classes and not modules, "over the limits: " + "; ".join(classes + modules)


# A short run's stored networks (key and content hash of each) and its results.csv, as 0.4.0 stored them,
# before the package was laid out by stage (0.5.0): moving a module must not change a key, a weight or a number.
BEFORE_THE_MOVE = "9902634cd628e750883f4c88adc779f722f7eda40fd22fa5e9bbfc0b4afc5ce4"


def test_a_short_run_stores_the_networks_and_numbers_it_stored_before_the_package_was_laid_out(app, tmp_path):
    import hashlib

    import pandas as pd

    from countgrid.store import open_store
    from countgrid.store.records import content_hash

    app("condition=c4", "debug=smoke", "repetitions=2", "test_sets=2", "train.sub_epochs=60", "n_jobs=1",
        f"store={tmp_path / 'store.sqlite'}", f"hydra.run.dir={tmp_path / 'run'}")
    with open_store(tmp_path / "store.sqlite", readonly=True) as store:
        keys = sorted(key for key, *_ in store.network_entries())
        stored = [(key, content_hash(network)) for key, network in sorted(store.networks(keys).items())]
    results = pd.read_csv(tmp_path / "run" / "results.csv")
    numbers = results.select_dtypes("number").round(12).to_csv(index=False)
    assert len(stored) == 2
    assert hashlib.sha256(repr((stored, numbers)).encode()).hexdigest() == BEFORE_THE_MOVE
