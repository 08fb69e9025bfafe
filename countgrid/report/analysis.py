"""What the report states, computed from saved runs (as countgrid.runs.folder reads them) before anything
is written: each cell's summary beside the paper, the published values with Welch's test and the
equivalence test, the claims, the omnibus ANOVAs, the counting errors, the loss curves by group
(countgrid.report writes them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.stats

from countgrid.model.scoring import ERRORS, MEASURES, SWAPPED, confusion_column
from countgrid.model.words import NUMBER_WORDS
from countgrid.report import statistics
from countgrid.runs.folder import Run, read_losses, recorded_words, repetition_key
from countgrid.runs.grid import STAGE_2


def summary(runs: list[Run]) -> pd.DataFrame:
    """Per (gesture_pad, cell): mean and SD (ddof = 1) over non-diverged repetitions, the paper's values."""
    rows = []
    for run in runs:
        f = run.frame
        for cell in run.cells:
            mine = f[f.cell.astype(str) == cell.name]
            ok = mine[~mine.diverged.astype(bool)]
            row = {"gesture_pad": cell.gesture_pad, "cell": cell.name, "condition": cell.condition,
                   "description": cell.description or cell.condition, "loop": cell.arch.loop,
                   "pretrain": cell.labels.get("pretrain", ""), "stage": cell.labels.get("stage", ""),
                   "repetitions": len(mine), "diverged": int(mine.diverged.astype(bool).sum())}
            for m in MEASURES:
                row[f"{m}_n"] = int(ok[m].notna().sum())
                row[f"{m}_mean"] = ok[m].mean() if ok[m].notna().any() else np.nan
                row[f"{m}_sd"] = ok[m].std(ddof=1) if ok[m].notna().sum() > 1 else np.nan
                paper = cell.paper.get(m)
                row[f"{m}_paper"] = paper[0] if paper else np.nan
                row[f"{m}_paper_sd"] = paper[1] if paper else np.nan
            rows.append(row)
    return pd.DataFrame(rows)


def published(s: pd.DataFrame) -> pd.DataFrame:
    """The published values a summary covers, one row each: ours (mean, SD, n) beside the paper's."""
    rows = []
    for _, r in s.iterrows():
        for m in MEASURES:
            if pd.isna(r[f"{m}_paper"]):
                continue
            rows.append({"value": f"{r.gesture_pad} {r.cell} {m}", "gesture_pad": r.gesture_pad, "cell": r.cell,
                         "measure": m, "mean": r[f"{m}_mean"], "sd": r[f"{m}_sd"], "n": r[f"{m}_n"],
                         "paper_mean": r[f"{m}_paper"], "paper_sd": r[f"{m}_paper_sd"]})
    return pd.DataFrame(rows, columns=["value", "gesture_pad", "cell", "measure", "mean", "sd", "n", "paper_mean",
                                       "paper_sd"])


def errors_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per (gesture_pad, cell): the share of incorrect counting responses of each kind, in percent."""
    kinds = [k for k in ERRORS if f"errors_{k}" in frame.columns]  # swapped_similar_word: phonetic runs only
    cols = [f"errors_{k}" for k in kinds]
    if not cols or "responses" not in frame.columns:  # no cell has the number output
        return pd.DataFrame(columns=["gesture_pad", "cell", "incorrect_%"] + [k for k in ERRORS if k != SWAPPED])
    ok = frame[~frame.diverged.astype(bool) & frame[cols[0]].notna()]
    sums = ok.groupby(["gesture_pad", "cell"], sort=False)[cols + ["responses"]].sum(min_count=1)
    wrong = sums[cols].sum(axis=1)
    shares = sums[cols].div(wrong.where(wrong > 0), axis=0) * 100
    shares.columns = kinds
    shares.insert(0, "incorrect_%", 100 * wrong / sums["responses"])
    return shares.reset_index()


def synchrony_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per (gesture_pad, cell) with `train.substeps` > 1 and both outputs: the lag from gesture to word, in
    substeps, mean and SD (ddof = 1) over the repetitions that have one."""
    if "synchrony" not in frame.columns:
        return pd.DataFrame()
    ok = frame[~frame.diverged.astype(bool) & frame.synchrony.notna()]
    table = ok.groupby(["gesture_pad", "cell"], sort=False).synchrony.agg(["mean", "std", "count"])
    return table.rename(columns={"std": "sd", "count": "n"}).reset_index()


def confusion_matrix(rows: pd.DataFrame) -> np.ndarray:
    """[10, 11] the repetitions' word confusions summed: row d-1 the word due, column the word said (0: silence)."""
    return np.array([[rows[confusion_column(d, w)].sum() for w in range(NUMBER_WORDS + 1)]
                     for d in range(1, NUMBER_WORDS + 1)], dtype=int)


def _spearman(counts: np.ndarray, distance: np.ndarray) -> tuple[float, float]:
    if np.ptp(counts) == 0:
        return np.nan, np.nan  # no confusions, or all pairs alike: no ranking to correlate
    rho, p = scipy.stats.spearmanr(counts, distance)
    return float(rho), float(p)


def word_confusions(runs: list[Run]) -> tuple[pd.DataFrame, dict[tuple[str, str], np.ndarray]]:
    """Per (gesture_pad, cell) of a phonetic run: its confusion matrix, and how the wrong words relate to the
    words due: the share going to a similar word (Vocabulary.similar) against the share of similar pairs
    (what uniform confusions would give), the mean phonetic distance of the confusions against all pairs',
    and Spearman's rho over the 90 ordered pairs of the confusion counts with the phonetic distance and with
    the distance in the count, |due - said|."""
    rows, matrices = [], {}
    for run in runs:
        words = recorded_words(run)
        if words is None or confusion_column(1, 0) not in run.frame.columns:
            continue
        distance, similar = words.distances()[1:, 1:], words.similar()[1:, 1:]
        pairs = ~np.eye(NUMBER_WORDS, dtype=bool)
        numeric = np.abs(np.subtract.outer(np.arange(NUMBER_WORDS), np.arange(NUMBER_WORDS)))
        ok = run.frame[~run.frame.diverged.astype(bool) & run.frame[confusion_column(1, 0)].notna()]
        for cell, part in ok.groupby(ok.cell.astype(str), sort=False):
            pad = str(part.gesture_pad.iloc[0])
            m = confusion_matrix(part)
            matrices[(pad, cell)] = m
            wrong = m[:, 1:][pairs]
            total = wrong.sum()
            top = sorted(((m[d, w + 1], d + 1, w + 1) for d in range(NUMBER_WORDS) for w in range(NUMBER_WORDS)
                          if d != w and m[d, w + 1] > 0), reverse=True)[:3]
            rho_p, p_p = _spearman(wrong, distance[pairs])
            rho_n, p_n = _spearman(wrong, numeric[pairs])
            rows.append({
                "gesture_pad": pad, "cell": cell, "words": words.name, "due": int(m.sum()),
                "silent_%": 100 * m[:, 0].sum() / max(m.sum(), 1), "wrong_word_%": 100 * total / max(m.sum(), 1),
                "wrong_words": int(total),
                "similar_%": 100 * wrong[similar[pairs]].sum() / total if total else np.nan,
                "similar_chance_%": 100 * similar[pairs].mean(),
                "distance": float((wrong * distance[pairs]).sum() / total) if total else np.nan,
                "distance_chance": float(distance[pairs].mean()),
                "rho_phonetic": rho_p, "p_phonetic": p_p, "rho_count": rho_n, "p_count": p_n,
                "top": ", ".join(f"{words.words[d - 1]}->{words.words[w - 1]} ({c})" for c, d, w in top),
            })
    return pd.DataFrame(rows), matrices


@dataclass
class Analysis:
    """Everything a report states about some runs, computed before anything is written."""

    runs: list[Run]
    frame: pd.DataFrame  # all their results.csv rows
    summary: pd.DataFrame  # per (gesture_pad, cell): ours and the paper's
    claims: pd.DataFrame  # the paper's claims tested
    fidelity: pd.DataFrame  # every published value covered, with Welch's test and the equivalence test
    omnibus: list[tuple[str, dict, pd.DataFrame]]  # per padding and stage: (padding, ANOVA, post-hoc pairs)
    errors: pd.DataFrame  # the counting errors' kinds per cell
    synchrony: pd.DataFrame  # the gesture-to-word lag per cell (runs with train.substeps > 1)
    words: pd.DataFrame  # phonetic runs: how the wrong words relate to the words due, per cell
    confusions: dict  # phonetic runs: (gesture_pad, cell) -> [10, 11] confusion matrix

    def tables(self) -> dict[str, pd.DataFrame]:
        """The run's statistics as tables, one per kind (countgrid.report.build.TABLES names their files): the
        claims; per padding and stage, the omnibus tests and their post-hoc pairs; the counting errors'
        kinds and, in phonetic runs, the word confusions per cell."""
        omnibus = pd.DataFrame([{"gesture_pad": pad, **summ} for pad, summ, _ in self.omnibus],
                               columns=["gesture_pad", "stage", "measure", "groups", "anova", "F", "p", "np2",
                                        "posthoc"])
        pairs = [p.assign(gesture_pad=pad, stage=summ["stage"]) for pad, summ, p in self.omnibus]
        columns = ["gesture_pad", "stage", "measure", "method", "A", "B", "mean_A", "mean_B", "diff", "p"]
        posthoc = pd.concat(pairs, ignore_index=True)[columns] if pairs else pd.DataFrame(columns=columns)
        out = {"claims": self.claims, "omnibus": omnibus, "posthoc": posthoc, "errors": self.errors}
        if not self.words.empty:
            out["words"] = self.words
        return out

    @property
    def pads(self) -> list[str]:
        return list(dict.fromkeys(self.summary.gesture_pad))

    def labelled(self, cells: pd.Series, pads: pd.Series) -> pd.Series:
        """Cell names, prefixed by the padding's initial where the runs cover both."""
        return cells if len(self.pads) == 1 else pads.str[0].str.upper() + ":" + cells


def analyse(runs: list[Run]) -> Analysis:
    frame = pd.concat([r.frame for r in runs], ignore_index=True)
    frame["gesture_pad"] = frame["gesture_pad"].astype(str)
    s = summary(runs)
    claims_list = {c["id"]: c for run in runs for c in run.claims}
    claims = statistics.test_claims(frame, list(claims_list.values()))
    words, confusions = word_confusions(runs)
    return Analysis(runs, frame, s, claims, statistics.fidelity(published(s)), omnibus(frame), errors_table(frame),
                    synchrony_table(frame), words, confusions)


def omnibus(frame: pd.DataFrame) -> list[tuple[str, dict, pd.DataFrame]]:
    """Per padding and stage, the omnibus ANOVA over the cells of each measure: (padding, its summary,
    the post-hoc pairs)."""
    out = []
    stage = frame.get("stage", pd.Series("", index=frame.index)).astype(str)
    for (pad, level), part in frame.assign(_stage=stage).groupby(["gesture_pad", "_stage"], sort=False):
        for m in MEASURES:
            result = statistics.omnibus(part, m)
            if result is not None:
                summ, pairs = result
                out.append((pad, {"stage": "" if level == "nan" else level, **summ}, pairs))
    return out


def loss_groups(a: Analysis) -> dict[str, list[np.ndarray]]:
    """Each cell's loss curves by its label (a.labelled), the pre-training stages' own left out: the paper's
    Fig. 4 shows Stage 2 only."""
    curves: dict[str, list[np.ndarray]] = {}
    for run in a.runs:
        frame = run.frame
        if "stage" in frame:
            frame = frame[frame.stage.astype(str).isin([STAGE_2, "nan"])]
        labels = a.labelled(frame.cell.astype(str), frame.gesture_pad.astype(str))
        with read_losses(run.path) as losses:
            for label, cell, k in zip(labels, frame.cell, frame.repetition):
                curves.setdefault(label, []).append(losses[repetition_key(cell, k)])
    return curves
