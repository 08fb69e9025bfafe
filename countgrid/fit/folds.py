"""Which published values a search fits on and which it is judged on (`python -m countgrid.fit`).

The paper prints its values in three tables: Table I (Study 1, both measures), Table II (Study 2's
counting) and Table III (Study 2's gestures), each of Study 2's under both paddings; Stage 1B's gesture
score, given in the text, is Study 2's gestures and so Table III's. A split names tables or single
values (`base L_1A counting`, as a report's fidelity table names them) on each side. A value the paper
prints twice (Study 2 stay's No cells and Stage 1B are Table I's conditions 4, 3 and 2, the same mean and
SD) counts once, on the fit side where either copy is there, so no held-out value is a fitted one in
disguise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from countgrid.config import ConfigError

if TYPE_CHECKING:
    import pandas as pd

TABLES = ("I", "II", "III")


def table_of(study: str, measure: str) -> str:
    """The paper's table a published value is printed in."""
    if study == "1":
        return "I"
    return "II" if measure == "counting" else "III"


@dataclass(frozen=True)
class Fold:
    """One split of the published values: the names the objective sees, and those that judge it."""

    label: str
    fit: tuple[str, ...]
    held_out: tuple[str, ...]


def _members(items: list[str], catalogue: pd.DataFrame, side: str) -> list[str]:
    names = []
    for item in items:
        item = str(item)
        if item in TABLES:
            names += list(catalogue.value[catalogue.table == item])
        elif item in set(catalogue.value):
            names.append(item)
        else:
            raise ConfigError(f"fit.{side}", item, f"a table ({', '.join(TABLES)}) or a published value of the "
                              f"runs the split needs, e.g. {catalogue.value.iloc[0]!r}")
    return list(dict.fromkeys(names))


def twins(catalogue: pd.DataFrame) -> dict[str, list[str]]:
    """Values printed twice: each name -> every name with the same padding, measure, mean and SD."""
    groups = catalogue.groupby(["gesture_pad", "measure", "paper_mean", "paper_sd"], sort=False).value
    return {name: list(members) for _, members in groups for name in members}


def fold(label: str, fit: list[str], held_out: list[str], catalogue: pd.DataFrame) -> Fold:
    """A split by tables or values; a held-out value whose twin is fitted is left out of the held-out side,
    and of twins on one side only the first counts."""
    fitted, held = _members(fit, catalogue, "fit_on"), _members(held_out, catalogue, "held_out")
    same = twins(catalogue)
    both = set(fitted) & set(held)
    if both:
        raise ConfigError("fit.held_out", sorted(both)[0], "a value is fitted or held out, not both")

    def once(names: list[str], exclude: set[str]) -> list[str]:
        kept: list[str] = []
        for name in names:
            if not set(same[name]) & (exclude | set(kept)):
                kept.append(name)
        return kept

    fitted = once(fitted, set())
    held = once(held, set(fitted))
    if not fitted:
        raise ConfigError("fit.fit_on", list(fit), "the search needs published values to fit on")
    if not held:
        raise ConfigError("fit.held_out", list(held_out), "no published value is left to judge the search on "
                          "(values printed twice count on the fit side)")
    return Fold(label, tuple(fitted), tuple(held))


def folds(split: str, fit: list[str], held_out: list[str], catalogue: pd.DataFrame) -> list[Fold]:
    """`fixed`: the one split given; `leave_one_table_out`: each table held out in turn, fitted on the others."""
    if split == "fixed":
        return [fold("fit " + "+".join(map(str, fit)), fit, held_out, catalogue)]
    if split == "leave_one_table_out":
        return [fold(f"held out {t}", [u for u in TABLES if u != t], [t], catalogue) for t in TABLES]
    raise ConfigError("fit.split", split, "allowed values: fixed, leave_one_table_out")

