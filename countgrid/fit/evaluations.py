"""A trial's evaluations: the published values its runs made, at each of its seeds."""

from __future__ import annotations


def per_seed(values) -> list[dict]:
    """A trial's values at each of its seeds: a list of {name: [mean, sd, n]} under fit.seeds, else one."""
    return values if isinstance(values, list) else [values]


def value_names(values) -> set[str]:
    """The published values a trial's values cover (at every seed alike)."""
    return set(per_seed(values)[0])
