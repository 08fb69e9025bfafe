"""The report of saved runs: report.md, its tables and figures, built from their run folders.

`python -m countgrid.report <run dir> [<run dir> ...] [--out DIR]` rebuilds report.md, fidelity.csv,
the statistics' tables (claims.csv, omnibus.csv, posthoc.csv, counting_errors.csv, word_confusions.csv;
docs/outputs.md describes every column) and figures/ from saved runs without training. A multirun
directory (Hydra's numbered job folders) counts as all its runs, so both paddings of Study 2 give
Tables II and III whole. Runs whose settings differ in anything but the padding and the study (a sweep
of `gestures.scale`, of `reading`) get one report each, in a folder named by the setting, and
sensitivity.md beside them (countgrid.report.sensitivity).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from countgrid.files import write_atomic
from countgrid.model.scoring import ERRORS
from countgrid.report.markdown import (
    claims_heading,
    claims_markdown,
    errors_markdown,
    fidelity_markdown,
    headline,
    mean_sd,
    omnibus_lines,
    pretraining_tables,
    provenance_lines,
    reading_line,
    table_markdown,
    words_markdown,
)
from countgrid.runs.folder import find_runs, recorded_words, tidy

# pandas, scipy, pingouin, matplotlib and the analysis are imported by the functions that use them: `countgrid-report
# --help` and a missing run folder end before any of them would be needed
if TYPE_CHECKING:
    from countgrid.report import figures
    from countgrid.report.analysis import Analysis

# The run's tables, each a file of its own (docs/outputs.md is their codebook); their columns get
# identifier names there (countgrid.runs.folder.tidy).
TABLES = {"claims": "claims.csv", "omnibus": "omnibus.csv", "posthoc": "posthoc.csv",
          "errors": "counting_errors.csv", "words": "word_confusions.csv"}


# ----------------------------------------------------------------------------- the report

def cell_names(a: Analysis) -> figures.Cells:
    """Each cell's colour and legend text for every figure of the report: its blocks (`c3: V -> N, G`); in
    Study 2 the paper's name, whether it has the loop, its condition and its pre-training; a stage its own."""
    from countgrid.report import figures
    from countgrid.runs.grid import STAGE_2

    s = a.summary
    labels = list(a.labelled(s.cell, s.gesture_pad))
    names = []
    for label, r in zip(labels, s.itertuples()):
        if r.stage and r.stage != STAGE_2:
            names.append(f"{label}: Stage {r.stage} pre-training ({r.description})")
        elif r.stage == STAGE_2:
            names.append(f"{label}: {'L (gesture loop)' if r.loop else 'NL (no loop)'}, pre-training {r.pretrain}; "
                         f"{r.condition}: {r.description}")
        else:
            names.append(label if r.description == r.cell else f"{label}: {r.description}")
    return figures.Cells.of(labels, names)


def draw(a: Analysis, fig_dir: Path, title: str) -> bool:
    """The report's figures; True where it has the forest plot (a published value testable)."""
    import pandas as pd

    from countgrid.report import figures, forest, statistics
    from countgrid.report.analysis import loss_groups

    fig_dir.mkdir(exist_ok=True)
    s = a.summary
    cells = cell_names(a)
    figures.bars(s.set_index(a.labelled(s.cell, s.gesture_pad)), fig_dir / "results.png", title, cells,
                 statistics.PAPER_REPETITIONS)
    figures.by_objects(a.frame, a.labelled(a.frame.cell.astype(str), a.frame.gesture_pad), fig_dir / "by_objects.png",
                       cells)
    staged = "pretrain" in a.frame
    figures.loss_curves(loss_groups(a), fig_dir / "loss_curves.png",
                        "the loss by part, mean over each cell's repetitions" +
                        (" (Stage 2; cf. the paper's Fig. 4)" if staged else ""), cells,
                        mark=(10000, "the paper's Fig. 4 shows the\nfirst 10000 sub-epochs") if staged else None)
    figures.robot_picture(fig_dir / "robot_pointing.png")
    if camera := next((run for run in a.runs if run.info.get("camera")), None):
        scene_picture(camera.cfg, fig_dir / "scene.png")
    if a.confusions:
        words = next(w for w in map(recorded_words, a.runs) if w is not None)
        labels = a.labelled(pd.Series([c for _, c in a.confusions]), pd.Series([p for p, _ in a.confusions]))
        figures.confusions(dict(zip(labels, a.confusions.values())), words.words, fig_dir / "confusions.png")
    if not a.synchrony.empty:
        figures.synchrony(a.synchrony.set_index(a.labelled(a.synchrony.cell, a.synchrony.gesture_pad)),
                          fig_dir / "synchrony.png", cells)
    return forest.draw({f"reading {a.runs[0].info['reading']['name']}": [a.fidelity]}, fig_dir / "forest.png",
                       f"{title}: each published value, ours against the paper's")


def scene_picture(cfg, path: Path) -> None:
    """What the robot's eye sees of a scene (visual=camera): drawn from the run's saved config, so that a
    report built again, or elsewhere (--out), has it too."""
    from countgrid.config import robot_description
    from countgrid.report import figures
    from countgrid.robot.camera import EXAMPLE, picture

    figures.camera_scene(*picture(robot_description(), cfg.visual, list(EXAMPLE)), list(EXAMPLE), path)


def write_tables(a: Analysis, out_dir: Path) -> None:
    """fidelity.csv and a file per kind of statistics table, with identifier column names (tidy): the
    counting errors' kind columns are percentages of the incorrect responses, so named <kind>_pct."""
    tables = {"fidelity.csv": a.fidelity, **{TABLES[kind]: t for kind, t in a.tables().items()}}
    tables["counting_errors.csv"] = tables["counting_errors.csv"].rename(columns={k: f"{k}_pct" for k in ERRORS})
    for name, table in tables.items():
        write_atomic(out_dir / name, lambda tmp, t=tidy(table): t.to_csv(tmp, index=False))


def write_report(a: Analysis, out_dir: Path) -> None:
    """report.md, fidelity.csv, the statistics' tables (TABLES) and figures/ for one analysis."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_tables(a, out_dir)
    title = a.runs[0].info.get("title") or f"cell {a.runs[0].cells[0].name}"
    forest = draw(a, out_dir / "figures", title)

    lines = [f"# countgrid report: {title}", "", headline(a.fidelity, a.claims), ""]
    for run in a.runs:
        i = run.info
        lines.append(f"- {run.path.name}: seed {i['seed']}, {i['repetitions']} repetitions x {i['test_sets']} test "
                     f"sets, gesture_pad {i['gesture_pad']}, {reading_line(i)}, gesture table {i['gesture_table']} "
                     f"(sha256 {i['gesture_checksum']})"
                     + (f", {i['wall_seconds']:.0f} s wall" if i.get("wall_seconds") else ""))
    for run in a.runs:
        if n := run.info.get("networks"):
            cells = "; ".join(f"{cell}: {where}" for cell, where in n["cells"].items())
            lines.append(f"- {run.path.name}: networks {n['trained']} trained, {n['reused']} from the store "
                         f"({n['rescored']} scored again), {n['shared']} shared between cells; {cells}")
    lines += provenance_lines(a)
    for pad in a.pads:
        lines += [f"## Results, gesture_pad {pad}", "", table_markdown(a.summary[a.summary.gesture_pad == pad]), ""]
    tables = pretraining_tables(a.summary)
    if tables:
        lines += ["## Pre-training (the paper's Tables II and III)", "", tables, ""]
    lines += ["## Fidelity: each published value", "", fidelity_markdown(a.fidelity), ""]
    lines += ["![ours minus the paper's per published value](figures/forest.png)", ""] if forest else []
    lines += [f"## {claims_heading(a.claims)} (one-way ANOVA on the repetition scores)", "", claims_markdown(a.claims),
              ""]
    if a.omnibus:
        lines += ["## Omnibus ANOVA over the cells, with post-hoc pairs", "",
                  "Welch's ANOVA and Games-Howell's pairs where Levene's test finds unequal variances; the classic "
                  "ANOVA and Tukey's pairs otherwise.", "",
                  "| pad | measure | cells | ANOVA | F | p | np2 | post-hoc | pairs with p < 0.05 |",
                  "|---|---|---|---|---|---|---|---|---|", *omnibus_lines(a), "", "All pairs are in posthoc.csv.", ""]
    if not a.synchrony.empty:
        lines += ["## Synchrony of gestures and words (train.substeps > 1)", "",
                  "The lag, in substeps, from the gesture output reaching a pointing step's target to that step's "
                  "number word being said (positive: the word comes after the gesture), per repetition the mean "
                  "over the steps where both happen; mean (SD) over the repetitions.", "",
                  "| pad | cell | lag (substeps) | repetitions |", "|---|---|---|---|"]
        lines += [f"| {r.gesture_pad} | {r.cell} | {mean_sd(r.mean, r.sd)} | {r.n} |" for r in a.synchrony.itertuples()]
        lines += ["", "![synchrony](figures/synchrony.png)", ""]
    if any(run.info.get("camera") for run in a.runs):  # drawn by draw() from that run's config
        lines += ["## What the robot's eye sees", "", "A scene of the camera input (visual=camera): the image, "
                  "its object mask and the map made from it beside the ideal map.", "",
                  "![a scene through the iCub's eye](figures/scene.png)", ""]
    if not a.words.empty:
        lines += ["## Phonetic number words: which words are confused", "", words_markdown(a.words), "",
                  "![word confusions](figures/confusions.png)", ""]
    lines += ["## Counting errors", "", errors_markdown(a.errors), "",
              "## Figures", "", "![results beside the paper](figures/results.png)", "",
              "![accuracy by number of objects](figures/by_objects.png)", "",
              "![loss curves](figures/loss_curves.png)", "", "![the robot pointing](figures/robot_pointing.png)", ""]
    write_atomic(out_dir / "report.md", lambda tmp: tmp.write_text("\n".join(lines)))


def build(paths: list[Path], out_dir: Path) -> list[Path]:
    """The report of the given runs in out_dir; where their settings differ (a sweep), one report per
    setting in out_dir/<setting>/ and sensitivity.md, .csv and figures/sensitivity.png in out_dir.
    Returns the report files written."""
    from countgrid.report import figures, forest, sensitivity
    from countgrid.report.analysis import analyse

    runs = find_runs(paths)
    swept, groups = sensitivity.groups(runs)
    if not swept:
        write_report(analyse(runs), out_dir)
        return [out_dir / "report.md"]
    analyses = {}
    for label, members in groups.items():
        analyses[label] = analyse(members)
        write_report(analyses[label], out_dir / sensitivity.folder(label))
    table = sensitivity.table(analyses, swept, groups)
    long = sensitivity.long_frame(analyses, swept, groups)
    write_atomic(out_dir / "sensitivity.csv", lambda tmp: tidy(table).to_csv(tmp, index=False))
    (out_dir / "figures").mkdir(exist_ok=True)
    figures.sensitivity(long, out_dir / "figures" / "sensitivity.png", swept[0] if len(swept) == 1 else "setting")
    drawn = forest.draw({label: [a.fidelity] for label, a in analyses.items()}, out_dir / "figures" / "forest.png",
                        "each published value, ours against the paper's, per setting")
    text = sensitivity.markdown(table, long, swept, drawn)
    write_atomic(out_dir / "sensitivity.md", lambda tmp: tmp.write_text(text))
    return [out_dir / sensitivity.folder(label) / "report.md" for label in groups] + [out_dir / "sensitivity.md"]
