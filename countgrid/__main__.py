"""`python -m countgrid [+study=1] [overrides]`: train a grid of cells and report it."""

from __future__ import annotations

import dataclasses
import logging
import sqlite3
import time
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from countgrid.command.cli import command
from countgrid.config import (
    CONF_DIR,
    ConfigError,
    camera_maps,
    gesture_table,
    gesture_table_name,
    prepare_engine,
    reading_settings,
    require_study,
    validate,
    vocabulary,
)
from countgrid.model.words import table_path
from countgrid.runs import provenance

log = logging.getLogger("countgrid")


def run(cfg: DictConfig, out_dir: Path, choices: dict, overrides: list[str] = ()) -> None:
    require_study(cfg, choices)
    validate(cfg)
    table = gesture_table(cfg)
    # torch, scipy and matplotlib come with these: after the config and its files are known to be good
    from omegaconf import OmegaConf

    from countgrid.report import build as report
    from countgrid.runs import folder, grid, parallel, runner
    from countgrid.store import StoreError, open_store

    prepare_engine(cfg)
    cells = grid.cells(cfg, choices)
    started, started_at = time.perf_counter(), provenance.now()
    # the networks' store records say which reading trained them (countgrid-store ls)
    reading = reading_settings(cfg, choices)["name"]
    settings = dataclasses.replace(grid.settings(cfg, table), origin=(("reading", reading),))
    try:
        store = open_store(cfg.store, cfg.store_on_damage) if cfg.store else None
    except (StoreError, OSError, sqlite3.Error) as error:
        raise ConfigError("store", cfg.store, f"cannot be opened: {error}") from None
    try:
        # written before anything trains: a prune beside this run keeps what it is making (docs/store.md)
        references = {"store": str(cfg.store) if cfg.store else None, **grid.run_keys(settings, cells)}
        folder.write_store_keys(out_dir, references)
        with parallel.connect(OmegaConf.to_container(cfg.parallel), settings.n_jobs) as backend:
            results, tally = runner.run_study(settings, cells, table, store, backend)
    finally:
        if store is not None:
            store.close()
    study = cfg.get("study")
    info = {
        "title": study.title if study is not None else None,
        "seed": cfg.seed, "repetitions": cfg.repetitions, "test_sets": cfg.test_sets, "n_jobs": cfg.n_jobs,
        "gesture_pad": cfg.gesture_pad.name,
        "gesture_table": gesture_table_name(cfg),
        "gesture_checksum": table.checksum,
        "reading": reading_settings(cfg, choices),
        "number_words": number_words(cfg),
        "camera": camera_maps(cfg)[1],
        **provenance.collect(cfg.train, started_at, overrides),
        # how the run came by its networks, and per cell where they came from
        "networks": {**tally.as_dict(), "cells": runner.origins(results)},
        "wall_seconds": time.perf_counter() - started,
    }
    # the results whole first: a report that cannot be built leaves the run's results behind
    folder.write_run(out_dir, results, info, networks=bool(cfg.keep_weights))
    report.build([out_dir], out_dir)
    log.info("results: %s", out_dir / "results.csv")
    log.info("report:  %s", out_dir / "report.md")


def number_words(cfg: DictConfig) -> dict | None:
    """What run.json records of phonetic words: the table's file (for a report made elsewhere) and the vectors."""
    words = vocabulary(cfg)
    if words is None:
        return None
    return {"table": str(table_path(str(cfg.numbers.words), CONF_DIR).resolve()), "name": words.name,
            "checksum": words.checksum, "words": list(words.words), "units": list(words.units),
            "code": [list(c) for c in words.code]}


@command("config")
def main(cfg: DictConfig) -> None:
    """The `countgrid` command (and `python -m countgrid`)."""
    hc = HydraConfig.get()
    run(cfg, Path(hc.runtime.output_dir), dict(hc.runtime.choices), list(hc.overrides.task))


if __name__ == "__main__":
    main()
