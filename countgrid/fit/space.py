"""The space a fit searches: the paper's open choices (conf/fit/*.yaml), each a config key with its
candidate values, the spec reading's among them. Checked against the runs before anything trains, and
the points of it a study tries: every combination of a small space, a seeded TPE's over a large one, or
(a screen) each candidate alone against the spec reading; the shipped readings (conf/reading/) as points
of it too. Apart from the trials' evaluations: what a point is does not depend on how it is judged."""

from __future__ import annotations

import math
from dataclasses import dataclass

from omegaconf import DictConfig, OmegaConf

from countgrid.config import ConfigError
from countgrid.fit import trial

KINDS = ("scoring", "training")


@dataclass(frozen=True)
class Dimension:
    """One open choice: a config key, the studies it can change, its spec value and its candidates."""

    key: str
    kind: str
    studies: tuple[str, ...]
    spec: object
    values: tuple
    arguments: tuple[tuple[str, str], ...]  # (section, argument) per value


def dimensions(space: DictConfig) -> list[Dimension]:
    """The space's dimensions, as written (conf/fit/*.yaml), checked for shape."""
    out = []
    for i, node in enumerate(space.dimensions or []):
        where = f"fit.dimensions[{i}]"
        d = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
        if not isinstance(d, dict) or not {"key", "spec", "candidates"} <= set(d):
            raise ConfigError(where, d, "a dimension has key, kind, studies, spec and candidates")
        cands = d["candidates"]
        if not isinstance(cands, list) or not all(isinstance(c, dict) and "value" in c for c in cands):
            raise ConfigError(f"{where}.candidates", cands, "a list of {value, section, argument}")
        values = tuple(c["value"] for c in cands)
        if d["spec"] not in values:
            raise ConfigError(f"{where}.spec", d["spec"], f"the spec reading's value must be a candidate: {values}")
        if d.get("kind", "training") not in KINDS:
            raise ConfigError(f"{where}.kind", d.get("kind"), f"allowed values: {', '.join(KINDS)}")
        if (d.get("kind") == "scoring") != str(d["key"]).startswith(trial.SCORING):
            raise ConfigError(f"{where}.kind", d.get("kind"), f"a scoring dimension is a key of {trial.SCORING}* "
                              "(the scoring rules, which only score stored networks again), and only it")
        out.append(Dimension(str(d["key"]), d.get("kind", "training"), tuple(str(s) for s in d.get("studies", [1, 2])),
                             d["spec"], values, tuple((str(c.get("section", "")), str(c.get("argument", "")))
                                                      for c in cands)))
    if len({d.key for d in out}) != len(out):
        raise ConfigError("fit.dimensions", [d.key for d in out], "each key once")
    return out


def restricted(dims: list[Dimension], only) -> list[Dimension]:
    """fit.only: the dimensions of the space to search (null: all)."""
    if not only:
        return dims
    known = {d.key: d for d in dims}
    for key in only:
        if key not in known:
            raise ConfigError("fit.only", key, f"dimensions of this space: {', '.join(known)}")
    return [known[k] for k in only]


def moved(choices: dict, dims: list[Dimension]) -> list[str]:
    """The dimensions a trial moves off the spec reading."""
    return [d.key for d in dims if d.key in choices and choices[d.key] != d.spec]


def grid_size(dims: list[Dimension]) -> int:
    return math.prod(len(d.values) for d in dims)


def screen_points(dims: list[Dimension]) -> list[dict]:
    """The spec reading, then each candidate alone against it."""
    spec = {d.key: d.spec for d in dims}
    return [spec] + [{**spec, d.key: v} for d in dims for v in d.values if v != d.spec]


def seeds_of(cfg: DictConfig, base: list[str]) -> list[int] | None:
    """fit.seeds: the run seeds every trial is trained and judged at (null: the run's own seed alone)."""
    seeds = cfg.fit.get("seeds")
    if seeds is None:
        return None
    if isinstance(seeds, (int, str)) or not len(seeds) or any(isinstance(x, bool) or not isinstance(x, int)
                                                               for x in seeds) or len(set(seeds)) != len(seeds):
        raise ConfigError("fit.seeds", seeds if isinstance(seeds, (int, str)) else list(seeds),
                          "a list of distinct whole-number seeds, e.g. [0,1,2], or null for the run's seed")
    if given := [o for o in base if o.lstrip("+~").split("=")[0] == "seed"]:
        raise ConfigError("seed", given[0], "fit.seeds names the seeds every trial runs at: leave seed= out")
    return [int(x) for x in seeds]


def reading_points(dims: list[Dimension]) -> dict[str, dict]:
    """The shipped readings (conf/reading/) as choices: every dimension at its spec value but for the keys
    the reading sets."""
    from countgrid.config.readings import READINGS_DIR, _flat_keys

    spec = {d.key: d.spec for d in dims}
    out = {}
    for path in sorted(READINGS_DIR.glob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path))
        out[path.stem] = {**spec, **{k: OmegaConf.select(OmegaConf.create(node), k) for k in _flat_keys(node)}}
    return out


def spec_reading(dims: list[Dimension], runs: list, base: list[str]) -> dict:
    """Every dimension a key of the runs it changes, its spec value the spec reading's, every candidate
    one the run accepts: refused here, before anything trains. Returns each key's default."""
    defaults = {}
    for d in dims:
        changed = [r for r in runs if r.study in d.studies]
        if not changed:
            raise ConfigError(f"fit: {d.key}", list(d.studies), "it changes none of the runs the split needs")
        cfg, _ = trial.compose_run(changed[0], base)
        missing = object()
        default = OmegaConf.select(cfg, d.key, default=missing)
        if default is missing:
            raise ConfigError("fit.dimensions", d.key, "not a key of the run's config (python -m countgrid "
                              "--help lists them)")
        if default != d.spec:
            raise ConfigError(f"fit: {d.key}.spec", d.spec, f"the spec reading's value is {default!r}")
        defaults[d.key] = default
        for value in d.values:
            if value != d.spec:
                trial.check_candidate(changed[0], base, d.key, value)
    cfg, _ = trial.compose_run(runs[-1], base)
    from countgrid.config import reading_keys

    return {**{k: OmegaConf.select(cfg, k, default=None) for k in reading_keys()}, **defaults}


def proposals(dims: list[Dimension], points: list[dict] | None, f: DictConfig) -> tuple[bool, int, list[dict]]:
    """How a study proposes its trials: the points given (a screen), or every combination of a small space
    (the grid sampler), or fit.trials trials of a seeded TPE. Returns whether by the grid, the study's number
    of trials and the points to enqueue: the spec reading first where a sampler would not be sure to propose
    it (the grid has every point)."""
    grid = points is None and grid_size(dims) <= int(f.grid_limit)
    total = len(points) if points is not None else grid_size(dims) if grid else int(f.trials)
    wanted = points if points is not None else [] if grid else [{d.key: d.spec for d in dims}]
    return grid, total, wanted


def sampler(dims: list[Dimension], grid: bool, seed: int, done: int):
    """The grid sampler over every combination, or a TPE seeded by fit.seed and the `done` trials before it
    (a resumed study draws new points)."""
    import optuna

    return (optuna.samplers.GridSampler({d.key: list(d.values) for d in dims}, seed=seed) if grid
            else optuna.samplers.TPESampler(seed=seed + done))


def beating(trials: list, dims: list[Dimension], scores) -> list:
    """A screen's candidates that beat the spec reading at every seed: each complete trial that moves one
    dimension and whose objective (`scores(trial)`: its fitted distance plus the penalty, at each of
    fit.seeds) is below the spec reading's at each seed. A candidate ahead only on the mean over the seeds
    (one lucky seed) is not taken: the spec reading's own distance moves that much from seed to seed
    (docs/fit.md). With one seed this is the objective's own comparison."""
    spec = next((t for t in trials if not moved(t.params, dims)), None)
    if spec is None:
        return []
    floor = scores(spec)
    return [t for t in trials if len(moved(t.params, dims)) == 1
            and all(ours < theirs for ours, theirs in zip(scores(t), floor, strict=True))]


def helping(better: list, dims: list[Dimension]) -> list[Dimension]:
    """After a screen: the dimensions with the candidates that beat the spec reading (`better`, from
    `beating`), each with its spec value."""
    kept = []
    for d in dims:
        values = [t.params[d.key] for t in better if moved(t.params, dims) == [d.key]]
        if values:
            values = (d.spec,) + tuple(v for v in d.values if v in values)
            kept.append(Dimension(d.key, d.kind, d.studies, d.spec, values,
                                  tuple(a for v, a in zip(d.values, d.arguments) if v in values)))
    return kept
