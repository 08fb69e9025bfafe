"""report.md's parts, each a piece of markdown made from the analysis: the headline, the header's lines
on what produced the runs, the results and the paper's Tables II and III, the fidelity, claims, omnibus,
counting-errors and word-confusion tables (countgrid.report.build puts them in order and writes the file).
Kept apart from the writing so that each table's wording can be read and tested on its own."""

from __future__ import annotations

from typing import TYPE_CHECKING

from countgrid.model.scoring import ERRORS, MEASURES
from countgrid.runs import provenance

# pandas and the report's other modules are imported by the functions that use them: `countgrid-report --help`
# imports this (through countgrid.report.build)
if TYPE_CHECKING:
    import pandas as pd

    from countgrid.report.analysis import Analysis

# Tables II and III's columns: the paper's order of the pre-trainings
PRETRAIN_ORDER = ["No", "1A", "1B", "Both"]


def mean_sd(mean, sd) -> str:
    """`mean (SD)` to one decimal, the mean alone without an SD, `-` without a mean."""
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
        ours, paper = f"{mean_sd(r['mean'], r.sd)} (n = {r.n})", mean_sd(r.paper_mean, r.paper_sd)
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
            row += [mean_sd(r[f"{m}_mean"], r[f"{m}_sd"]), mean_sd(paper, r[f"{m}_paper_sd"]),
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
                cells.append(f"{mean_sd(r[f'{m}_mean'], r[f'{m}_sd'])} / "
                             f"{mean_sd(r[f'{m}_paper'], r[f'{m}_paper_sd'])}")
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


def provenance_lines(a: Analysis) -> list[str]:
    """The report header's lines on what the runs saw (the camera), what produced them, and how it scores."""
    lines = [f"- {run.path.name}: {camera_line(run.info['camera'])}" for run in a.runs if run.info.get("camera")]
    windows = sorted({str(r.info["reading"]["keys"].get("scoring.gesture_window")) for r in a.runs})
    lines += [f"- {run.path.name}: {provenance.summary(run.info)}" for run in a.runs if provenance.summary(run.info)]
    return lines + [f"- versions: {provenance.versions_line(a.runs[0].info['versions'])}",
                    "- scores in percent over the test sets; mean (SD, ddof = 1) over non-diverged repetitions;",
                    f"  gestures scored over the window {', '.join(windows)} (scoring.gesture_window; "
                    "docs/model.md#scoring: n_plus_1, the first n+1 elements)", ""]
