"""What a run writes against its codebook, docs/outputs.md: every column of results.csv and of the
statistics' tables documented, with its type, and every documented column written by some run; run.json's
provenance fields present and true of the machine and the checkout that made the run."""

import json
import re
import socket
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from countgrid.__main__ import main
from countgrid.config import default_workers

ROOT = Path(__file__).resolve().parents[1]
CODEBOOK = ROOT / "docs" / "outputs.md"
# Three short runs that between them write every documented column: Study 1 (no condition column, every
# cell a condition), Study 2 (stages, pre-training, condition), and a single phonetic cell with substeps
# (word confusions, the similar-word error, synchrony).
RUNS = {
    "study1": ["+study=1", "repetitions=2", "test_sets=1", "train.sub_epochs=40"],
    "study2": ["+study=2", "repetitions=2", "test_sets=1", "train.sub_epochs=40", "study.stages.recite.length=40"],
    "phonetic": ["condition=c8", "numbers.encoding=phonetic", "train.substeps=2", "repetitions=2", "test_sets=1",
                 "train.sub_epochs=30"],
}
TABLE_FILES = ["results.csv", "fidelity.csv", "claims.csv", "omnibus.csv", "posthoc.csv", "counting_errors.csv",
               "word_confusions.csv"]
TYPES = {"string", "integer", "float", "boolean", "(the key's)"}
PLACEHOLDERS = {"<k>": r"\d+"}  # any other <name> stands for an identifier part
PLACEHOLDERS.update({f"<{n}>": "[a-z0-9_]+" for n in ("kind", "key", "gesture_pad", "cell", "measure")})


def codebook() -> dict[str, list[dict]]:
    """docs/outputs.md's tables by the section (file) they document: per row its names (every backticked
    name of the first cell, a `<...>` part matching any identifier part) and the row's other cells."""
    sections, current = {}, None
    for line in CODEBOOK.read_text().splitlines():
        if line.startswith("## "):
            current = sections.setdefault(line[3:].strip(), [])
        elif current is not None and line.startswith("| `"):
            first, *rest = [c.strip() for c in line.strip("|").split(" | ")]
            names = re.findall(r"`([^`]+)`", first)
            patterns = [re.compile("".join(PLACEHOLDERS.get(part, re.escape(part))
                                           for part in re.split(r"(<[a-z]+>)", n)) + "$") for n in names]
            current.append({"names": names, "patterns": patterns, "cells": rest})
    return sections


def entry(rows: list[dict], column: str) -> dict | None:
    """The codebook row of a column: one naming it exactly, else the first pattern that matches it."""
    exact = [r for r in rows if column in r["names"]]
    return exact[0] if exact else next((r for r in rows if any(p.match(column) for p in r["patterns"])), None)


def check_type(kind: str, raw: pd.Series, where: str) -> None:
    """The CSV text of a column holds what its documented type says."""
    values = raw[raw != ""]
    if kind == "integer":
        bad = values[~values.str.fullmatch(r"-?\d+")]
    elif kind == "float":
        bad = values[pd.to_numeric(values, errors="coerce").isna()]
    elif kind == "boolean":
        bad = values[~values.isin(["True", "False"])]
    else:
        bad = values.iloc[:0]
    assert bad.empty, f"{where} is documented as {kind} but holds {list(bad.unique()[:3])}"


def assert_documented(frame: pd.DataFrame, name: str, raw: pd.DataFrame | None = None) -> dict:
    """Every column of a table is documented in its section, as an identifier, of a documented type that
    its values have; returns the codebook row each column matched."""
    rows = codebook()[name]
    matched = {}
    for column in frame.columns:
        assert re.fullmatch(r"[a-z][a-z0-9_]*", column), f"{name}: {column!r} is not an identifier"
        row = entry(rows, column)
        assert row is not None, f"{name}: column {column!r} is not in docs/outputs.md"
        kind = row["cells"][0]
        assert kind in TYPES, f"{name}: {column}'s type {kind!r} is none of {TYPES}"
        if raw is not None:
            check_type(kind, raw[column], f"{name}: {column}")
        matched[column] = row
    return matched


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("outputs")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)
        for name, args in RUNS.items():
            patch.setattr(sys, "argv", ["countgrid", *args, "store=null", f"hydra.run.dir={root / name}"])
            main()
    return {name: root / name for name in RUNS}


def test_every_column_of_every_table_is_in_the_codebook_and_every_documented_one_is_written(runs):
    book = codebook()
    for name in TABLE_FILES:
        used = set()
        for run, folder in runs.items():
            if not (folder / name).exists():
                assert name == "word_confusions.csv" and run != "phonetic", f"{run} wrote no {name}"
                continue
            frame = pd.read_csv(folder / name)
            raw = pd.read_csv(folder / name, dtype=str, keep_default_na=False)
            matched = assert_documented(frame, name, raw)
            used |= {tuple(row["names"]) for row in matched.values()}
            for row in book[name]:
                if row["cells"][1] == "always":
                    for n in row["names"]:
                        assert any(p.match(c) for p in row["patterns"] for c in frame.columns), \
                            f"{run}: {name} lacks {n}, documented as always present"
        unused = [row["names"] for row in book[name] if tuple(row["names"]) not in used]
        assert not unused, f"{name}: documented but written by none of the runs: {unused}"


def test_results_csv_keeps_one_column_per_fact_and_writes_counts_as_integers(runs):
    one = pd.read_csv(runs["study1"] / "results.csv")
    two = pd.read_csv(runs["study2"] / "results.csv")
    assert "condition" not in one.columns  # Study 1's cells are their conditions
    assert set(two[two.pretrain.notna()].groupby("cell").condition.first()) == {"c3", "c4"}
    assert set(two[two.stage.isin(["1A", "1B"])].condition) == {"recite", "point"}
    text = (runs["study1"] / "results.csv").read_text()
    header = text.splitlines()[0].split(",")
    assert "gestures_scale" in header and not any("." in c for c in header)
    responses = pd.read_csv(runs["study1"] / "results.csv", dtype=str, keep_default_na=False).responses
    assert (responses[one.cell != "c2"].str.fullmatch(r"\d+")).all() and (responses[one.cell == "c2"] == "").all()
    assert (one.responses.dropna() == 10).all()  # 10 scored responses per test set (n = 1..10), 1 test set


def test_the_claims_say_what_the_paper_states_where_it_gives_no_p(runs):
    claims = pd.read_csv(runs["study1"] / "claims.csv").set_index("id")
    assert claims.loc["c7_gt_c1", "paper_result"] == "p < 0.001" and np.isnan(claims.loc["c7_gt_c1", "paper_p"])
    exact = claims[claims.paper_p.notna()]
    assert (exact.paper_result == "p = " + exact.paper_p.astype(str)).all()
    report = (runs["study1"] / "report.md").read_text()
    for _, c in claims.iterrows():
        assert f"| {c.claim} | paper: {c.paper_result} |" in report


def test_run_json_records_what_produced_the_run(runs):
    folder = runs["study1"]
    info = json.loads((folder / "run.json").read_text())
    book = codebook()["run.json"]
    documented = {n for row in book for n in row["names"]}
    assert set(info) == documented, f"run.json fields {set(info) ^ documented} differ from docs/outputs.md"
    # the job's overrides as Hydra records them (it quotes the study's name, a string)
    assert info["overrides"] == ["+study='1'", "repetitions=2", "test_sets=1", "train.sub_epochs=40", "store=null"]
    assert all(o in info["command"] for o in info["overrides"][1:])
    source = info["countgrid"]
    assert Path(source["path"]) == ROOT / "countgrid"
    git = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if git.returncode == 0:
        assert source["git_commit"] == git.stdout.strip()
        status = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True).stdout
        assert source["git_dirty"] == bool(status.strip())
    engine = info["engine"]
    assert engine["name"] == "compiled" and engine["dtype"] == "float32"
    core = engine["core"]
    assert "-march=native" in core["flags"] and core["compiler_version"]
    assert core["lanes"] == (16 if "AVX-512F" in core["isa"].split() else 8)
    assert info["machine"]["host"] == socket.gethostname() and info["machine"]["cpu"]
    assert info["n_jobs"] == default_workers()  # not set on the command line: the cores this process may use
    started, finished = (datetime.fromisoformat(info[k]) for k in ("started", "finished"))
    assert started <= finished and started.utcoffset().total_seconds() == 0
    import numpy as np_module
    import pandas as pd_module

    versions = info["versions"]
    assert versions["numpy"] == np_module.__version__ and versions["pandas"] == pd_module.__version__
    assert versions["python"] == ".".join(map(str, sys.version_info[:3]))
    assert {"torch", "pingouin", "hydra-core", "scipy", "matplotlib"} <= set(versions)
    header = (folder / "report.md").read_text()
    assert f"countgrid {source['version']}" in header and f"{core['lanes']} float32 lanes" in header
    assert info["machine"]["cpu"] in header and "numpy " + np_module.__version__ in header


def test_a_single_condition_of_table_i_is_compared_with_its_published_values(tmp_path, app):
    app("condition=c3", "repetitions=2", "test_sets=1", "train.sub_epochs=30", "store=null",
        f"hydra.run.dir={tmp_path / 'c3'}")
    fidelity = pd.read_csv(tmp_path / "c3" / "fidelity.csv")
    assert list(zip(fidelity.measure, fidelity.paper_mean, fidelity.paper_sd)) == [("counting", 86.8, 6.8),
                                                                                   ("gestures", 34.2, 2.9)]
    assert (tmp_path / "c3" / "report.md").read_text().splitlines()[2].startswith(
        f"**{int((fidelity.verdict == 'indistinguishable').sum())} of 2 published values indistinguishable")
    # c2 at the default rate is not Table I's c2 (trained at 0.02): no published value to compare with
    app("condition=c2", "repetitions=2", "test_sets=1", "train.sub_epochs=30", "store=null",
        f"hydra.run.dir={tmp_path / 'c2'}")
    assert pd.read_csv(tmp_path / "c2" / "fidelity.csv").empty


@pytest.mark.parametrize("cut", ["last line", "rows"])
def test_a_report_over_a_results_csv_cut_short_names_it_exits_2_and_writes_nothing(runs, tmp_path, cut):
    import shutil

    from conftest import run_countgrid

    run = tmp_path / "copied"
    shutil.copytree(runs["study1"] / ".hydra", run / ".hydra")
    for name in ("run.json", "losses.npz"):
        shutil.copyfile(runs["study1"] / name, run / name)
    text = (runs["study1"] / "results.csv").read_text()
    lines = text.splitlines(keepends=True)
    # a copy interrupted part-way through a row, or after the rows of the first cells
    (run / "results.csv").write_text(text[:-25] if cut == "last line" else "".join(lines[:-3]))
    refused = run_countgrid(str(run), cwd=tmp_path, module="countgrid.report", check=False)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    line = refused.stderr.strip()
    assert line.startswith(f"error: {run / 'results.csv'}")
    rows = pd.read_csv(runs["study1"] / "results.csv")
    if cut == "last line":
        assert "last line" in line
    else:
        last = rows.iloc[-3:]
        assert f"lacks 3 of the {len(rows)} rows its run.json says the run made" in line
        assert all(f"{cell} repetitions" in line for cell in last.cell.unique())
    assert sorted(p.name for p in run.iterdir()) == [".hydra", "losses.npz", "results.csv", "run.json"]
