"""What `python -m countgrid.fit` leaves: fit.csv (a row per trial and fold, and per reading), fit.md (per
fold the ranking, the chosen trial and the candidates that beat the spec reading judged on the held-out values
beside the readings, each candidate's effect on its own, the catalogue's arguments), fit.png (held-out against
fitted distance per trial) and fit_forest.png (every published value for each fold's chosen trial, those
candidates and the readings: countgrid.report.forest)."""

from __future__ import annotations

import json
import re
from pathlib import Path

SHOWN = 15  # trials in each fold's ranking table


# the figures fit.csv gives at each seed too (`fit_distance_seed_0`, ...), beside their means: what moves
# with the seed (a value's count of testable ones and the counts of values do not)
PER_SEED = ("indistinguishable", "equivalent", "distance", "spread", "spread_floored")


def _judged(prefix: str, summary: dict) -> dict:
    return {f"{prefix}_{k}": v for k, v in summary.items()}


def _seeded(prefix: str, summaries: list[dict], seeds: list[int]) -> dict:
    return {f"{prefix}_{k}_seed_{seed}": s[k] for k in PER_SEED for seed, s in zip(seeds, summaries)}


def _off(search, t) -> dict:
    """A trial's choices off the spec reading."""
    return {d.key: t.params[d.key] for d in search.dims if t.params.get(d.key, d.spec) != d.spec}


def _moved(off: dict) -> str:
    return "; ".join(f"{k}={v}" for k, v in off.items()) or "(spec reading)"


def _values(search, t):
    """A trial's values over every run of the split where they were made (fit.judge=chosen), else its own."""
    return search.evaluations.known_values({**search.spec, **t.params}) or t.user_attrs["evaluation"]["values"]


def _row(search, fold, values: dict, off: dict) -> dict:
    """A trial's or a reading's columns of one fold, judged against the published values as they are now:
    each figure's mean over the seeds, then its value at each seed (from the values stored per seed, so a
    trial stored before these columns has them too); the held-out columns empty for a trial whose held-out
    values were not made (fit.judge=chosen). A value that its runs do not make (per_loop's Stage 1B) is
    judged as not testable."""
    from countgrid.fit.evaluations import value_names
    from countgrid.report.agreement import mean_summary

    evaluations = search.evaluations
    fitted = evaluations.judge(values, fold.fit, each=True)
    held_out = evaluations.judge(values, fold.held_out, each=True) if set(fold.held_out) & value_names(values) else \
        [dict.fromkeys(fitted[0], float("nan"))] * len(fitted)
    return {"moved": _moved(off), "k": len(off),
            **{d.key: off.get(d.key, d.spec) for d in search.dims},
            "objective": evaluations.score(values, fold, len(off)),
            **_judged("fit", mean_summary(fitted)), **_judged("held_out", mean_summary(held_out)),
            **_seeded("fit", fitted, evaluations.seed_labels), **_seeded("held_out", held_out, evaluations.seed_labels)}


def rows(search, studies, readings) -> list[dict]:
    """One row per complete trial of every fold's studies, then one per reading and fold."""
    import optuna

    out = []
    for fold, mode, study in studies:
        better = {t.number for t in search.beating(fold, study)} if mode == "screen" else set()
        for t in study.get_trials(deepcopy=False):
            if t.state != optuna.trial.TrialState.COMPLETE:
                continue
            out.append({"fold": fold.label, "mode": mode, "trial": t.number, "reading": "",
                        "beats_spec": t.number in better if mode == "screen" else None,
                        **_row(search, fold, _values(search, t), _off(search, t)),
                        **{f"networks_{k}": v for k, v in t.user_attrs["evaluation"]["networks"].items()}})
    for name, (choices, values) in readings.items():
        off = {k: v for k, v in choices.items() if v != search.spec.get(k)}
        for fold in search.folds:
            out.append({"fold": fold.label, "mode": "reading", "trial": None, "reading": name, "beats_spec": None,
                        **_row(search, fold, values, off)})
    return out


def _n(count) -> str:
    """A count, or under fit.seeds its mean over the seeds, which need not be whole."""
    return f"{count:.0f}" if float(count).is_integer() else f"{count:.1f}"


def _count(r, side: str) -> str:
    if r[f"{side}_values"] != r[f"{side}_values"]:
        return "not judged (fit.judge=chosen)"
    return (f"{_n(r[f'{side}_indistinguishable'])} / {_n(r[f'{side}_equivalent'])} of {_n(r[f'{side}_values'])}; "
            f"{r[f'{side}_distance']:.1f}")


def _change(r, spec, side: str, figure: str = "distance") -> str:
    d, d0 = r[f"{side}_{figure}"], spec[f"{side}_{figure}"]
    return "not judged" if r[f"{side}_values"] != r[f"{side}_values"] else f"{d:.1f} ({d - d0:+.1f})"


def _indistinguishable(r, side: str) -> str:
    if r[f"{side}_values"] != r[f"{side}_values"]:
        return "not judged"
    return f"{_n(r[f'{side}_indistinguishable'])} of {_n(r[f'{side}_values'])}"


def _line(r, label: str) -> str:
    return f"| {label} | {r.moved} | {r.objective:.1f} | {_count(r, 'fit')} | {_count(r, 'held_out')} |"


HEADER = ["| trial | choices off the spec reading | objective | fitted: indist. / equiv. of n; distance | "
          "held out: indist. / equiv. of n; distance |", "|---|---|---|---|---|"]


def fold_markdown(frame, fold, search) -> list[str]:
    """One fold's sections: the ranking, the chosen trial beside the readings, each candidate alone."""
    trials = frame[(frame.fold == fold.label) & (frame["mode"] != "reading")].sort_values("objective", kind="stable")
    readings = frame[(frame.fold == fold.label) & (frame["mode"] == "reading")]
    if trials.empty:
        return [f"## {fold.label}", "", "No trial finished."]
    best = trials.iloc[0]
    lines = [f"## {fold.label}", "",
             f"Fitted on {len(fold.fit)} published values, judged on {len(fold.held_out)} held-out values the "
             f"search never saw ({', '.join(fold.held_out)}).", "",
             "### The chosen trial, judged on the held-out values", "",
             "Beside it, each screened candidate that beats the spec reading at every seed (fit.judge=chosen "
             "judges them too).", ""] + HEADER
    lines.append(_line(best, f"chosen ({best['mode']} {int(best.trial)})"))
    better = trials[(trials.beats_spec == True) & (trials.index != best.name)]  # noqa: E712 (None beside bools)
    lines += [_line(r, f"beats the spec reading at every seed ({r['mode']} {int(r.trial)})")
              for _, r in better.iterrows()]
    lines += [_line(r, f"reading: {r.reading}") for _, r in readings.iterrows()]
    lines += ["", f"### Ranking (the best {min(SHOWN, len(trials))} of {len(trials)} trials by objective)", ""]
    lines += HEADER + [_line(r, f"{r['mode']} {int(r.trial)}") for _, r in trials.head(SHOWN).iterrows()]
    spec = trials[trials.k == 0]
    lines += ["", "### Each candidate on its own (against the spec reading)", ""]
    if spec.empty:
        return lines + ["The spec reading was not among this fold's trials."]
    s = spec.iloc[0]
    lines += ["| candidate | fitted distance (change) | held-out distance (change) | fitted indist. | "
              "held-out indist. | fitted spread distance (change) | held-out spread distance (change) |",
              "|---|---|---|---|---|---|---|"]
    alone = trials[trials.k == 1].drop_duplicates("moved")
    for _, r in alone.iterrows():
        lines.append(f"| {r.moved} | {_change(r, s, 'fit')} | {_change(r, s, 'held_out')} | "
                     f"{_indistinguishable(r, 'fit')} | {_indistinguishable(r, 'held_out')} | "
                     f"{_change(r, s, 'fit', 'spread')} | {_change(r, s, 'held_out', 'spread')} |")
    if alone.empty:
        lines.append("| (no trial moved a single dimension) | | | | | | |")
    return lines


def catalogue_markdown(search) -> list[str]:
    lines = ["## The space", "", "| key | kind | value | paper | argument |", "|---|---|---|---|---|"]
    for d in search.dims:
        for value, (section, argument) in zip(d.values, d.arguments):
            spec = " (spec)" if value == d.spec else ""
            lines.append(f"| `{d.key}` | {d.kind} | `{value}`{spec} | {section} | {argument.replace('|', '/')} |")
    return lines


def markdown(frame, search, forest: bool = True) -> str:
    from countgrid.report import agreement
    f, at = search.cfg.fit, search.evaluations.seeds
    seeds = (f" Every trial trained and judged at seeds {', '.join(map(str, at))}: each figure is "
             "its mean over them." if at else "")
    spreads = (" plus their spread distance (the sum of squared log SD ratio z),"
               if f.distance == "means_and_spreads" else "")
    lines = [f"# Which reading explains the paper: space `{f.name}`, split `{f.split}`, mode `{f.mode}`", "",
             f"Objective: the distance over the fitted values (the sum of squared Welch t){spreads} plus "
             f"{f.penalty} per dimension moved off the spec reading.{seeds} indist.: Welch p > 0.05; equiv.: "
             f"equivalent within ±{agreement.EQUIVALENCE_MARGIN} points (two one-sided tests). The held-out values "
             "never enter the objective.", "", f"Command: `{search.command}`", "",
             "![held-out against fitted distance](fit.png)", ""]
    if forest:
        lines += ["![ours minus the paper's per published value: the chosen trials, the candidates that beat the spec "
                  "reading and the readings](fit_forest.png)",
                  ""]
    for fold in search.folds:
        lines += fold_markdown(frame, fold, search) + [""]
    return "\n".join(lines + catalogue_markdown(search) + [""])


def figure(frame, search, path: Path) -> None:
    """Held-out against fitted distance, one panel per fold: every trial, the readings and the chosen trial."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folds = list(dict.fromkeys(frame.fold))
    fig, axes = plt.subplots(1, len(folds), figsize=(5 * len(folds), 4), squeeze=False)
    for ax, label in zip(axes[0], folds):
        part = frame[frame.fold == label]
        trials, readings = part[part["mode"] != "reading"], part[part["mode"] == "reading"]
        ax.scatter(trials.fit_distance, trials.held_out_distance, s=14, color="0.5", label="trials")
        if not trials.empty:
            best = trials.sort_values("objective", kind="stable").iloc[0]
            ax.scatter([best.fit_distance], [best.held_out_distance], s=90, facecolors="none", edgecolors="C3",
                       label="chosen")
        for (_, r), marker in zip(readings.iterrows(), "*D^sv"):
            ax.scatter([r.fit_distance], [r.held_out_distance], marker=marker, s=80, label=f"reading: {r.reading}")
        ax.set(title=label, xlabel="fitted values' distance (sum of squared Welch t)",
               ylabel="held-out values' distance")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def forest_fidelities(search, studies, readings) -> dict[str, list]:
    """What fit_forest.png draws: each fold's chosen trial (the least objective of its studies; a trial
    chosen by several folds once), each screened candidate that beats the spec reading at every seed (with
    the folds it does so in) and the shipped readings, each with its fidelity tables over the split's
    published values at each seed."""
    import optuna

    from countgrid.fit.evaluations import fidelities

    names = list(dict.fromkeys(n for fold in search.folds for n in fold.fit + fold.held_out))
    chosen: dict[str, tuple[list[str], object]] = {}
    for fold, _, study in studies:
        for t in study.get_trials(deepcopy=False):
            if t.state == optuna.trial.TrialState.COMPLETE:
                best = chosen.get(fold.label)
                chosen[fold.label] = t if best is None or t.value < best.value else best
    marks: dict[str, tuple[list[str], object]] = {}
    for label, t in chosen.items():
        marks.setdefault(_moved(_off(search, t)), ([], _values(search, t)))[0].append(label)
    out = {f"chosen ({', '.join(folds)}): {m}": fidelities(search.catalogue, v, names)
           for m, (folds, v) in marks.items()}
    # each screened candidate that beats the spec reading at every seed, with its folds, unless a fold chose it
    better: dict[str, tuple[list[str], object]] = {}
    for fold, mode, study in studies:
        for t in search.beating(fold, study) if mode == "screen" else []:
            if (moved := _moved(_off(search, t))) not in marks:
                better.setdefault(moved, ([], _values(search, t)))[0].append(fold.label)
    out |= {f"beats the spec reading at every seed ({', '.join(folds)}): {m}": fidelities(search.catalogue, v, names)
            for m, (folds, v) in better.items()}
    return out | {f"reading: {name}": fidelities(search.catalogue, values, names)
                  for name, (_, values) in readings.items()}


def _integral(frame):
    """The counts as integers in fit.csv, empty where a trial was not judged or a row is a reading's
    (pandas' nullable Int64: a column with a gap would otherwise be written as 29.0); a mean over fit.seeds
    that is not whole stays as it is."""
    counts = [c for c in frame.columns if c == "trial" or c.startswith("networks_")
              or re.sub(r"_seed_\d+$", "", c).endswith(("_values", "_testable", "_indistinguishable", "_equivalent"))]
    whole = [c for c in counts if (frame[c].dropna() % 1 == 0).all()]
    return frame.astype(dict.fromkeys(whole, "Int64"))


def write(out: Path, search, studies, readings) -> None:
    import pandas as pd

    from countgrid.report import forest
    from countgrid.report.build import tidy, write_atomic
    from countgrid.runs import provenance

    frame, seeds = pd.DataFrame(rows(search, studies, readings)), search.evaluations.seeds
    search.command = "python -m countgrid.fit " + " ".join(provenance.TYPED)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "fit.csv", lambda tmp: tidy(_integral(frame)).to_csv(tmp, index=False))
    figure(frame, search, out / "fit.png")
    drawn = forest.draw(forest_fidelities(search, studies, readings), out / "fit_forest.png",
                        "each published value against the paper's"
                        + (f" (mean over seeds {', '.join(map(str, seeds))})" if seeds else ""))
    write_atomic(out / "fit.md", lambda tmp: tmp.write_text(markdown(frame, search, drawn)))
    best = {label: part.sort_values("objective", kind="stable").iloc[0].moved
            for label, part in frame[frame["mode"] != "reading"].groupby("fold", sort=False)}
    write_atomic(out / "fit.json", lambda tmp: tmp.write_text(json.dumps({"chosen": best}, indent=1)))
    print(f"wrote {out / 'fit.md'}")
