"""How a run's repetitions are split into populations and handed to the workers: the plan (each cell's
repetitions in populations of at most train.max_population, enough of them to keep every worker busy), a
population's rough cost, the makespan it gives and the populations balanced by it.

Apart from the runner (countgrid.runs.runner), because it trains nothing and reads no store: it is the
arithmetic of a plan, which the benchmark (countgrid.bench.scaling) and the tests work out for a study
without running it. A repetition trains the same in any population, so no plan changes a number.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from countgrid.runs.grid import Cell, Settings
from countgrid.runs.training import Job


def split(repetitions: int, max_population: int) -> list[tuple[int, ...]]:
    """Repetitions 0..R-1 in consecutive populations of at most max_population, as even as possible."""
    parts = -(-repetitions // max_population)
    return [tuple(int(k) for k in chunk) for chunk in np.array_split(np.arange(repetitions), parts)]


def populations(repetitions: int, max_population: int, n_jobs: int, cells: int) -> list[tuple[int, ...]]:
    """How one cell's repetitions are split: populations of at most max_population, and enough of them
    that a grid of `cells` cells keeps all n_jobs workers busy."""
    parts = max(-(-repetitions // max_population), -(-n_jobs // cells))
    return split(repetitions, -(-repetitions // min(parts, repetitions)))


@dataclass
class Population:
    """A population to train: a cell and the job (a cell built on pre-trained stages gets its initial
    weights where it trains: Starts)."""

    cell: Cell
    job: Job

    def subset(self, indices: list[int]) -> Population:
        job = dataclasses.replace(self.job, repetitions=tuple(self.job.repetitions[i] for i in indices))
        return Population(self.cell, job)


def plan(settings: Settings, cells: list[Cell]) -> list[Population]:
    """The populations of a grid of cells."""
    return [Population(cell, cell.job(settings, reps)) for cell in cells
            for reps in populations(settings.repetitions, settings.max_population, settings.n_jobs, len(cells))]


def cost(unit: Population) -> float:
    """Rough work of a population: repetitions x sub-epochs x network steps x the recurrent, input and output
    products (a recitation stage's sub-epoch has 2 sequences, not 22)."""
    a, layout = unit.job.arch, unit.job.layout
    outputs = sum(a.output_size(b) for b in a.outputs)
    steps = layout.sequences * layout.steps * layout.substeps
    return len(unit.job.repetitions) * unit.job.sub_epochs * steps * a.hidden * (a.hidden + a.input_size + outputs)


def makespan(units: list[Population], n_jobs: int) -> float:
    """When the last worker finishes, by `cost`, with the populations handed out largest first (as the runner does)."""
    loads = [0.0] * n_jobs
    for unit in sorted(units, key=cost, reverse=True):
        loads[loads.index(min(loads))] += cost(unit)
    return max(loads)


def balanced(units: list[Population], n_jobs: int) -> list[Population]:
    """The populations, halved while that shortens the makespan by more than 1 %: beside a long population a
    short one (Study 2's Stage 1B and 1A) or an odd one out (five cells on two workers) would leave a worker
    idle to the end. A repetition trains the same in any population, so this changes no number."""
    while True:
        now, best = makespan(units, n_jobs), None
        for i, unit in enumerate(units):
            n = len(unit.job.repetitions)
            if n < 2:
                continue
            halves = [unit.subset(list(range((n + 1) // 2))), unit.subset(list(range((n + 1) // 2, n)))]
            trial = units[:i] + halves + units[i + 1:]
            if (span := makespan(trial, n_jobs)) < 0.99 * now and (best is None or span < best[0]):
                best = (span, trial)
        if best is None:
            return units
        units = best[1]
