"""What a run leaves: results.csv, losses.npz, run.json, and the report built from them.

`python -m countgrid.report <run dir> [<run dir> ...] [--out DIR]` rebuilds report.md, fidelity.csv,
the statistics' tables (claims.csv, omnibus.csv, posthoc.csv, counting_errors.csv, word_confusions.csv;
docs/outputs.md describes every column) and figures/ from saved runs without training. A multirun
directory (Hydra's numbered job folders) counts as all its runs, so both paddings of Study 2 give
Tables II and III whole. Runs whose settings differ in anything but the padding and the study (a sweep
of `gestures.scale`, of `reading`) get one report each, in a folder named by the setting, and
sensitivity.md beside them (countgrid.report.sensitivity).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from countgrid.files import save_arrays, write_atomic
from countgrid.model.scoring import ERRORS, MEASURES, confusion_column
from countgrid.model.words import NUMBER_WORDS
from countgrid.runs import provenance

# pandas, scipy, pingouin and matplotlib are imported by the functions that use them: `countgrid-report
# --help` and a missing run folder end before any of them would be needed
if TYPE_CHECKING:
    import pandas as pd

    from countgrid.report import figures
    from countgrid.report.analysis import Analysis

FIRST = ["study", "cell", "condition", "repetition", "seed", "counting", "gestures", "diverged", "final_loss"]
DETAILS = ["stage", "pretrain", "gesture_pad", "loop", "hidden", "lr", "tau", "substeps", "sub_epochs", "synchrony",
           "diverged_at", "final_loss_numbers", "final_loss_gestures", "reading"]
PRETRAIN_ORDER = ["No", "1A", "1B", "Both"]
# results.csv's columns that count something: written as integers (blank where there is no count)
COUNTS = ["repetition", "seed", "hidden", "substeps", "sub_epochs", "diverged_at", "responses"]
COUNT_PREFIXES = ("errors_", "said_")
# The run's tables, each a file of its own (docs/outputs.md is their codebook), and the names their
# columns get there: the frames keep the names of the libraries that made them (pingouin's A, B, F).
TABLES = {"claims": "claims.csv", "omnibus": "omnibus.csv", "posthoc": "posthoc.csv",
          "errors": "counting_errors.csv", "words": "word_confusions.csv"}
RENAMED = {"F": "f", "A": "cell_a", "B": "cell_b", "mean_A": "mean_a", "mean_B": "mean_b", "anova": "test"}


def column_name(name: str) -> str:
    """A column name that is an identifier in pandas, R and SQL alike: `gestures.scale` -> gestures_scale,
    `incorrect_%` -> incorrect_pct, `stay c3 counting` -> stay_c3_counting."""
    name = RENAMED.get(name, name).replace("%", "pct")
    return "_".join(part for part in "".join(c if c.isalnum() else "_" for c in name).split("_") if part)


def tidy(frame: pd.DataFrame) -> pd.DataFrame:
    """A table as a file has it: identifier column names."""
    return frame.rename(columns=column_name)


def results_frame(rows: list[dict]) -> pd.DataFrame:
    """One row per (cell, repetition), in a fixed column order whatever produced the rows; identifier
    column names, counts as integers, and `condition` only where some cell is not a condition of its own
    name (Study 2's L_1A is condition c4; Study 1's c4 is condition c4, said once, as `cell`)."""
    import pandas as pd

    frame = tidy(pd.DataFrame(rows))
    if "condition" in frame and (frame.condition.astype(str) == frame.cell.astype(str)).all():
        frame = frame.drop(columns="condition")
    for c in frame.columns:
        if c in COUNTS or c.startswith(COUNT_PREFIXES):
            frame[c] = frame[c].astype("Int64")
    by_n = [f"{m}_n{n}" for m in MEASURES for n in range(1, 100) if f"{m}_n{n}" in frame.columns]
    errors = [c for c in ["responses"] + [f"errors_{k}" for k in ERRORS] if c in frame.columns]
    said = [c for d in range(1, NUMBER_WORDS + 1) for w in range(NUMBER_WORDS + 1)
            if (c := confusion_column(d, w)) in frame.columns]
    known = [c for c in FIRST + DETAILS if c in frame.columns] + errors + by_n + said
    return frame[known + sorted(c for c in frame.columns if c not in known)]


def write_run(out_dir: Path, results, info: dict, networks: bool = False) -> None:
    """results.csv, losses.npz (per sub-epoch: numbers part, gestures part) and run.json, then the report;
    with `networks`, networks.npz too: every repetition's trained weights, as `cell/repetition/parameter`."""
    out_dir.mkdir(parents=True, exist_ok=True)
    reading = info["reading"]
    frame = results_frame([{**r.row, "reading": reading["name"], **reading["keys"]} for r in results])
    save_arrays(out_dir / "losses.npz", {f"{r.row['cell']}/{r.row['repetition']}": r.losses for r in results})
    if networks:
        save_arrays(out_dir / "networks.npz", {f"{r.row['cell']}/{r.row['repetition']}/{name}": w
                                               for r in results for name, w in r.weights.items()})
    write_atomic(out_dir / "run.json", lambda tmp: tmp.write_text(json.dumps(info, indent=1)))
    write_atomic(out_dir / "results.csv", lambda tmp: frame.to_csv(tmp, index=False))
    build([out_dir], out_dir)


# ----------------------------------------------------------------------------- tables

def _ms(mean, sd) -> str:
    import pandas as pd

    if mean is None or pd.isna(mean):
        return "-"
    return f"{mean:.1f} ({sd:.1f})" if not pd.isna(sd) else f"{mean:.1f}"


def headline(fidelity: pd.DataFrame, claims: pd.DataFrame) -> str:
    """The report's first line: how many published values this run reproduces (indistinguishable, and
    equivalent within the margin), how far from them it is (the distance, and the spread distance of the
    SDs), and how many claims."""
    from countgrid.report import agreement
    line = f"**{agreement.line(fidelity)}**; "
    if claims.empty:
        return line + "no claims declared"
    reproduced, untestable = (int((claims.verdict == v).sum()) for v in ("reproduced", "not testable"))
    return line + (f"**{reproduced} of {len(claims)} claims reproduced**"
                   + (f" ({untestable} not testable)" if untestable else ""))


def fidelity_markdown(f: pd.DataFrame) -> str:
    import pandas as pd

    from countgrid.report import agreement, statistics
    if f.empty:
        return "This run covers none of the paper's published values."
    margin = f"±{agreement.EQUIVALENCE_MARGIN:g}"
    lines = [f"Each published value against ours: Welch's t-test from the two summaries (ours over the non-diverged "
             f"repetitions, the paper's n = {statistics.PAPER_REPETITIONS}); indistinguishable at p > "
             f"{statistics.FIDELITY_ALPHA}. Equivalent: the two one-sided tests (TOST) put the difference within "
             f"{margin} percentage points at p < {agreement.EQUIVALENCE_ALPHA}. The distance sums t² over the "
             "testable values; the spread z compares the two SDs (the log of their ratio in its standard errors), "
             f"and the spread distance sums z² (docs/agreement.md); the floored z, each SD floored at "
             f"{agreement.SD_FLOOR:g} points (one test response), is bounded at the ceiling.", "",
             f"| pad | cell | measure | ours | paper | diff | t | t² | p | verdict | TOST p ({margin}) | equivalent "
             "| spread z | floored z |", "|" + "---|" * 14]
    for _, r in f.iterrows():
        stats = ["-", "-", "-"] if pd.isna(r.p) else [f"{r.t:.2f}", f"{r.t2:.2f}", f"{r.p:.2g}"]
        tost = ["-", "-"] if pd.isna(r.tost_p) else [f"{r.tost_p:.2g}", "yes" if r.equivalent else "no"]
        ours, paper = f"{_ms(r['mean'], r.sd)} (n = {r.n})", _ms(r.paper_mean, r.paper_sd)
        lines.append(f"| {r.gesture_pad} | {r.cell} | {r.measure} | {ours} | {paper} | {r['diff']:+.1f} | "
                     + " | ".join(stats) + f" | {r.verdict} | " + " | ".join(tost)
                     + "".join(f" | {'-' if pd.isna(z) else f'{z:+.2f}'}" for z in (r.spread_z, r.spread_z_floored))
                     + " |")
    return "\n".join(lines + ["", agreement.line(f) + "."])


def table_markdown(s: pd.DataFrame) -> str:
    import pandas as pd

    head = ["cell", "condition", "loop"]
    for m in MEASURES:
        head += [f"{m} (ours)", f"{m} (paper)", "diff"]
    head += ["diverged"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in s.iterrows():
        row = [r.cell, r.description, "yes" if r.loop else "no"]
        for m in MEASURES:
            paper = r[f"{m}_paper"]
            row += [_ms(r[f"{m}_mean"], r[f"{m}_sd"]), _ms(paper, r[f"{m}_paper_sd"]),
                    f"{r[f'{m}_mean'] - paper:+.1f}" if not pd.isna(paper) and not pd.isna(r[f"{m}_mean"]) else "-"]
        row.append(f"{r.diverged} / {r.repetitions}")
        lines.append("| " + " | ".join(map(str, row)) + " |")
    return "\n".join(lines)


def pretraining_tables(s: pd.DataFrame) -> str:
    """Tables II and III: rows padding x loop, columns pre-training, 'ours (paper)'."""
    from countgrid.runs.grid import STAGE_2

    stage2 = s[s.stage.astype(str) == STAGE_2]
    if stage2.empty:
        return ""
    out = []
    for m, name in (("counting", "Table II: counting"), ("gestures", "Table III: gestures")):
        cols = [c for c in PRETRAIN_ORDER if c in set(stage2.pretrain)]
        lines = [f"### {name}, mean (SD): ours / paper", "",
                 "| pad | loop | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
        for (pad, loop), rows in stage2.groupby(["gesture_pad", "loop"], sort=False):
            cells = []
            for c in cols:
                r = rows[rows.pretrain == c]
                if r.empty:
                    cells.append("-")
                    continue
                r = r.iloc[0]
                cells.append(f"{_ms(r[f'{m}_mean'], r[f'{m}_sd'])} / {_ms(r[f'{m}_paper'], r[f'{m}_paper_sd'])}")
            lines.append(f"| {pad} | {'L' if loop else 'NL'} | " + " | ".join(cells) + " |")
        out.append("\n".join(lines))
    return "\n\n".join(out)


def claims_markdown(claims: pd.DataFrame) -> str:
    import pandas as pd

    if claims.empty:
        return "No claims are declared for this study."
    from countgrid.report.statistics import expected_result

    counts = claims.verdict.value_counts()
    lines = [", ".join(f"{counts.get(v, 0)} {v}" for v in ("reproduced", "not reproduced", "not testable")), "",
             "| claim | claimed | ours: mean a / mean b | F | p | np2 | verdict |", "|---|---|---|---|---|---|---|"]
    for _, c in claims.iterrows():
        # the paper's claims as the paper states them; a study's own as its author's
        paper = f"paper: {c.paper_result}" if c.source == "paper" else f"your claim: {expected_result(c)}"
        means = f"{c.mean_a:.1f} / {c.mean_b:.1f}" if not pd.isna(c.mean_a) and not pd.isna(c.mean_b) else "-"
        stats = ["-", "-", "-"] if pd.isna(c.p) else [f"{c.F:.2f}" if not pd.isna(c.F) else "-", f"{c.p:.2g}",
                                                      f"{c.np2:.2f}" if not pd.isna(c.np2) else "-"]
        lines.append(f"| {c.claim} | {paper} | {means} | " + " | ".join(stats) + f" | {c.verdict} |")
    return "\n".join(lines)


def claims_heading(claims: pd.DataFrame) -> str:
    """Whose claims the section tests: the paper's, yours, or both."""
    sources = set(claims.source) if "source" in claims and len(claims) else {"paper"}
    return {frozenset({"paper"}): "The paper's claims", frozenset({"user"}): "Your claims"}.get(
        frozenset(sources), "Claims: the paper's and yours")


def errors_markdown(e: pd.DataFrame) -> str:
    import pandas as pd

    if e.empty:
        return "No counting output in this run."
    kinds = [k for k in ERRORS if k in e.columns]
    head = ["pad", "cell", "incorrect responses"] + [k.replace("_", " ") for k in kinds]
    lines = ["Share of the incorrect responses (percent) of each kind; 'incorrect responses' is the share of all "
             "scored responses.", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in e.iterrows():
        vals = [f"{r[k]:.0f}" if not pd.isna(r[k]) else "-" for k in kinds]
        lines.append(f"| {r.gesture_pad} | {r.cell} | {r['incorrect_%']:.1f} | " + " | ".join(vals) + " |")
    return "\n".join(lines)


def words_markdown(w: pd.DataFrame) -> str:
    """The phonetic runs' confusions: to silence, to another word, and whether the other word is a similar one."""
    lines = ["At the steps where a word is due (every scored response, all repetitions): the share said as silence "
             "and as another word; of the other words, the share that is similar to the word due (nearer than the "
             "median distance between two number words) against the share of similar pairs (what confusions "
             "spread evenly would give); the mean phonetic distance (Euclidean, in feature units) of the "
             "confusions against all pairs'; Spearman's rho over the 90 ordered pairs of the confusion counts "
             "with the phonetic distance (negative: near words confused more) and with the distance in the count "
             "|due - said|; the most frequent confusions.", "",
             "| pad | cell | words | silent % | other word % (n) | similar % (chance) | distance (chance) | "
             "rho phonetic (p) | rho count (p) | most frequent |", "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in w.iterrows():
        lines.append(f"| {r.gesture_pad} | {r.cell} | {r.words} | {r['silent_%']:.2f} | {r['wrong_word_%']:.2f} "
                     f"({r.wrong_words}) | "
                     f"{_num(r['similar_%'], 0)} ({r['similar_chance_%']:.0f}) | {_num(r.distance, 2)} "
                     f"({r.distance_chance:.2f}) | "
                     f"{_num(r.rho_phonetic, 2)} ({_num(r.p_phonetic, 2, 'g')}) | "
                     f"{_num(r.rho_count, 2)} ({_num(r.p_count, 2, 'g')}) | {r.top or '-'} |")
    return "\n".join(lines)


def _num(value, digits: int, kind: str = "f") -> str:
    import pandas as pd

    return "-" if pd.isna(value) else f"{value:.{digits}{kind}}"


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
    from countgrid.report.analysis import loss_groups, recorded_words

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
    if a.confusions:
        words = next(w for w in map(recorded_words, a.runs) if w is not None)
        labels = a.labelled(pd.Series([c for _, c in a.confusions]), pd.Series([p for p, _ in a.confusions]))
        figures.confusions(dict(zip(labels, a.confusions.values())), words.words, fig_dir / "confusions.png")
    if not a.synchrony.empty:
        figures.synchrony(a.synchrony.set_index(a.labelled(a.synchrony.cell, a.synchrony.gesture_pad)),
                          fig_dir / "synchrony.png", cells)
    return forest.draw({f"reading {a.runs[0].info['reading']['name']}": [a.fidelity]}, fig_dir / "forest.png",
                       f"{title}: each published value, ours against the paper's")


def camera_line(camera: dict) -> str:
    angles = camera["angles_deg"]
    pixels = camera["object_pixels"]
    return (f"visual input from the iCub's {camera['eye']} eye (neck {angles['neck_pitch']:.1f}, "
            f"{angles['neck_roll']:.1f}, {angles['neck_yaw']:.1f} deg; eyes tilt {angles['eyes_tilt']:.1f}, pan "
            f"{angles['eye_pan']:.1f} deg), an object {min(pixels):.0f}-{max(pixels):.0f} px by location, "
            f"{camera['renders']} renders; the composed maps against real renders of {camera['checked_scenes']} "
            f"random scenes: largest difference {camera['largest_error']:.2g}")


def reading_line(info: dict) -> str:
    reading = info["reading"]
    keys = ", ".join(f"{k}={v}" for k, v in reading["keys"].items())
    return f"reading {reading['name']} ({keys})"


def omnibus_lines(a: Analysis) -> list[str]:
    lines = []
    for pad, summ, pairs in a.omnibus:
        significant = pairs[pairs.p < 0.05]
        lines.append(f"| {pad} | {summ['measure']} | {summ['groups']} | {summ['anova']} | {summ['F']:.2f} | "
                     f"{summ['p']:.2g} | {summ['np2']:.2f} | {summ['posthoc']} | {len(significant)} of {len(pairs)} |")
    return lines


def write_tables(a: Analysis, out_dir: Path) -> None:
    """fidelity.csv and a file per kind of statistics table, with identifier column names (tidy): the
    counting errors' kind columns are percentages of the incorrect responses, so named <kind>_pct."""
    tables = {"fidelity.csv": a.fidelity, **{TABLES[kind]: t for kind, t in a.tables().items()}}
    tables["counting_errors.csv"] = tables["counting_errors.csv"].rename(columns={k: f"{k}_pct" for k in ERRORS})
    for name, table in tables.items():
        write_atomic(out_dir / name, lambda tmp, t=tidy(table): t.to_csv(tmp, index=False))


def provenance_lines(a: Analysis) -> list[str]:
    """The report header's lines on what the runs saw (the camera), what produced them, and how it scores."""
    lines = [f"- {run.path.name}: {camera_line(run.info['camera'])}" for run in a.runs if run.info.get("camera")]
    windows = sorted({str(r.info["reading"]["keys"].get("scoring.gesture_window")) for r in a.runs})
    lines += [f"- {run.path.name}: {provenance.summary(run.info)}" for run in a.runs if provenance.summary(run.info)]
    return lines + [f"- versions: {provenance.versions_line(a.runs[0].info['versions'])}",
                    "- scores in percent over the test sets; mean (SD, ddof = 1) over non-diverged repetitions;",
                    f"  gestures scored over the window {', '.join(windows)} (scoring.gesture_window; "
                    "docs/model.md#scoring: n_plus_1, the first n+1 elements)", ""]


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
        lines += [f"| {r.gesture_pad} | {r.cell} | {_ms(r.mean, r.sd)} | {r.n} |" for r in a.synchrony.itertuples()]
        lines += ["", "![synchrony](figures/synchrony.png)", ""]
    if any((run.path / "figures" / "scene.png").exists() for run in a.runs):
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
    from countgrid.report.analysis import analyse, find_runs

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
