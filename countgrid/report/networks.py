"""`python -m countgrid.inspect <run dir> [--out DIR] [--repetitions N]`: a look inside the trained networks
(the paper's "analysis of the internal behaviour of the model") of a run that kept them (keep_weights=true,
networks.npz in the run directory).

For every cell, each repetition's hidden states on its own test sequences (the test sets it was scored
on: the same seeded stream) are
- projected on that network's own principal components (two networks' hidden units share no order, so
  one basis for all would mean nothing), drawn coloured by the step and by n;
- read out linearly: a least-squares map from the hidden state to the count so far (the number of words
  said up to and including step t, min(t + 1, n), on the trigger-on sequences), fitted on the first half
  of the test sets and scored on the other half, per step.
Writes inspect.md and figures/inspect/*.png in --out (default: the run directory). The hidden states
come from model.network.forward in torch, whatever engine trained the run (the same network; its last bits may
differ from the compiled core's).
"""

from __future__ import annotations

from argparse import RawDescriptionHelpFormatter
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from countgrid.errors import InputError, Parser, guarded
from countgrid.files import folder_problem

# torch, pandas and the run's analysis are imported by the functions that use them: --help and a missing
# folder end before any of them would be needed
if TYPE_CHECKING:
    import pandas as pd

    from countgrid.runs import grid
    from countgrid.runs.folder import Run

# The read-out's ridge, relative to the mean variance of a hidden unit: enough to keep the normal
# equations well posed when saturated sigmoid units are nearly constant, far too small to bias the fit.
RIDGE = 1e-3


class InspectError(InputError):
    """A run that cannot be inspected; the message says why and what to do."""


def load_networks(path: Path) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    """networks.npz -> (cell, repetition) -> that network's weights."""
    file = path / "networks.npz"
    if not file.exists():
        raise InspectError(f"{path} has no networks.npz: rerun it with keep_weights=true (the networks in the "
                           "store are written out without training them again)")
    networks: dict[tuple[str, int], dict[str, np.ndarray]] = {}
    try:
        with np.load(file) as arrays:
            for key in arrays.files:
                cell, rep, name = key.rsplit("/", 2)
                networks.setdefault((cell, int(rep)), {})[name] = arrays[key]
    except (OSError, ValueError) as error:
        raise InspectError(f"{file} is not a networks file countgrid wrote ({error})") from None
    return networks


def hidden_states(cell: grid.Cell, settings: grid.Settings, table, weights: list[dict], repetitions: list[int],
                  sets: int) -> np.ndarray:
    """Hidden states [P, sets, S, T, H] of the given repetitions on their own test sets (with substeps,
    each step's last, the one its outputs are scored at)."""
    import torch

    from countgrid.model.network import forward, make_batch, stack_population
    from countgrid.runs.training import scored_sub_epochs

    job = cell.job(settings, tuple(repetitions))
    batch = make_batch(scored_sub_epochs(job, sets), job.layout, table, torch.float64, repeat=sets)
    with torch.no_grad():
        states = forward(stack_population(weights, torch.float64), job.arch, batch, keep_hidden=True)["hidden"]
    k, layout = job.layout.substeps, job.layout
    return states[:, :, k - 1 :: k].numpy().reshape(len(repetitions), sets, layout.sequences, layout.steps, -1)


def principal_components(states: np.ndarray, k: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """One network's states [..., H] projected on its first k principal components [..., k], and the share
    of the variance each explains [k]."""
    flat = states.reshape(-1, states.shape[-1])
    centred = flat - flat.mean(axis=0)
    _, singular, vt = np.linalg.svd(centred, full_matrices=False)
    share = singular**2 / max((singular**2).sum(), np.finfo(float).tiny)
    return (centred @ vt[:k].T).reshape(*states.shape[:-1], k), share[:k]


def count_so_far(objects: np.ndarray, steps: int) -> np.ndarray:
    """[S, T]: the words a trigger-on sequence has said by the end of step t, min(t + 1, n)."""
    return np.minimum(np.arange(steps)[None, :] + 1, objects[:, None])


def readout_accuracy(states: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """One network's held-out accuracy per step [T] of a linear read-out of the count.

    states [sets, S, T, H] and counts [S, T] of the trigger-on sequences; the map (with a bias) is fitted by
    ridge least squares onto the one-hot count on the first half of the sets, scored (the largest output
    taken) on the second half."""
    sets, S, T, H = states.shape
    half = sets // 2
    classes = int(counts.max()) + 1
    x = np.concatenate([states, np.ones((sets, S, T, 1))], axis=-1)
    fit = x[:half].reshape(-1, H + 1)
    target = np.eye(classes)[np.broadcast_to(counts, (half, S, T)).reshape(-1)]
    gram = fit.T @ fit
    ridge = RIDGE * np.trace(gram[:H, :H]) / H * np.eye(H + 1)
    ridge[H, H] = 0.0  # the bias is not shrunk
    w = np.linalg.solve(gram + ridge, fit.T @ target)
    predicted = (x[half:] @ w).argmax(axis=-1)  # [sets - half, S, T]
    return (predicted == counts[None]).mean(axis=(0, 1))


def kept_repetitions(run: Run, networks: dict) -> dict[str, list[int]]:
    """Cell -> the repetitions whose networks were kept and did not diverge, each checked to be a network
    of that cell (before anything is written)."""
    finite = {(c, int(k)) for c, k, d in zip(run.frame.cell, run.frame.repetition, run.frame.diverged) if not d}
    kept = {}
    for cell in run.cells:
        reps = sorted(k for (c, k) in networks if c == cell.name and (c, k) in finite)
        for k in reps:
            shapes = {name: w.shape for name, w in networks[(cell.name, k)].items()}
            if shapes != cell.arch.shapes():
                raise InspectError(f"{run.path / 'networks.npz'}: {cell.name}/{k} is not a network of this cell "
                                   f"(parameters {shapes}, the cell's {cell.arch.shapes()})")
        if reps:
            kept[cell.name] = reps
    if not kept:
        raise InspectError(f"{run.path}: every kept network diverged (or none of the run's cells has one kept)")
    return kept


def inspect_cell(cell: grid.Cell, settings: grid.Settings, table, weights: list[dict], reps: list[int], sets: int,
                 figure: Path, drawn: int) -> tuple[dict, np.ndarray]:
    """One cell's trajectories drawn into `figure`; its row of inspect.csv and read-out accuracy [P, T]."""
    from countgrid.report import figures
    states = hidden_states(cell, settings, table, weights, reps, sets)
    layout = cell.job(settings, ()).layout  # a recitation stage's is its own
    on = layout.trigger == 1
    counts = count_so_far(layout.objects[on], layout.steps)
    accuracy = np.stack([readout_accuracy(s[:, on], counts) for s in states])
    projections = [principal_components(s) for s in states]
    share = np.array([p[1] for p in projections])
    figures.hidden_trajectories([p[0][0] for p in projections[:drawn]], layout.objects, layout.trigger,
                                reps[:drawn], figure, f"{cell.name}: {cell.description}".rstrip(": "))
    gestures = "gesture" in cell.arch.inputs or "gestures" in cell.arch.outputs or cell.arch.loop
    row = {"cell": cell.name, "gestures": "yes" if gestures else "no", "repetitions": len(reps),
           "pc1": 100 * share[:, 0].mean(), "pc2": 100 * share[:, 1].mean(), "readout": 100 * accuracy.mean(),
           "readout_sd": 100 * accuracy.mean(axis=1).std(ddof=1) if len(reps) > 1 else np.nan}
    return row, accuracy


def markdown(title: str, path: Path, sets: int, summary: pd.DataFrame, by_step: pd.DataFrame) -> str:
    lines = [f"# countgrid inspect: {title}", "",
             f"{path}: hidden states of each repetition on its {sets} test sets; principal components per network, "
             f"the count so far read out linearly (fitted on {sets // 2} sets, scored on {sets - sets // 2}, "
             "trigger-on sequences only). Diverged repetitions are left out.", "",
             "| cell | gestures | repetitions | PC1 % | PC2 % | read-out % (SD) |", "|---|---|---|---|---|---|"]
    lines += [f"| {r.cell} | {r.gestures} | {r.repetitions} | {r.pc1:.1f} | {r.pc2:.1f} | {r.readout:.1f} "
              f"({r.readout_sd:.1f}) |" for r in summary.itertuples()]
    lines += ["", "PC1 %, PC2 %: the share of a network's hidden-state variance each component explains, mean over "
              "repetitions. Read-out: held-out accuracy of the count so far, mean over steps and repetitions (SD over "
              "repetitions).", "", "## Read-out accuracy (%) by step", "",
              "| cell | " + " | ".join(by_step.columns) + " |", "|---" * (by_step.shape[1] + 1) + "|"]
    lines += [f"| {c} | " + " | ".join(f"{v:.0f}" for v in row) + " |" for c, row in by_step.iterrows()]
    lines += ["", "![read-out by step](figures/inspect/readout.png)", "",
              "## Hidden-state trajectories (first test set, principal components of each network)", ""]
    lines += [f"![{c}](figures/inspect/{c}_hidden.png)" for c in summary.cell] + [""]
    return "\n".join(lines)


def inspect_run(path: Path, out: Path, drawn: int = 3) -> Path:
    """inspect.md, inspect.csv and figures/inspect/ for one run; returns inspect.md's path."""
    import pandas as pd

    from countgrid.config import ConfigError, gesture_table
    from countgrid.files import write_atomic
    from countgrid.report import figures
    from countgrid.runs import grid
    from countgrid.runs.folder import Run

    run = Run(path)
    networks = load_networks(path)
    try:
        table = gesture_table(run.cfg)
    except ConfigError as error:
        raise InspectError(f"{path}: {error}") from None
    settings = grid.settings(run.cfg, table)
    sets = int(run.cfg.test_sets)
    if sets < 2:
        raise InspectError(f"{path} was scored on {sets} test set: the read-out needs two (one to fit, one to score)")
    kept = kept_repetitions(run, networks)
    folder = out / "figures" / "inspect"
    folder.mkdir(parents=True, exist_ok=True)
    rows, curves = [], {}
    for cell in (c for c in run.cells if c.name in kept):
        reps = kept[cell.name]
        row, curves[cell.name] = inspect_cell(cell, settings, table, [networks[(cell.name, k)] for k in reps],
                                              reps, sets, folder / f"{cell.name}_hidden.png", drawn)
        rows.append(row)
    figures.readout(curves, folder / "readout.png")
    summary = pd.DataFrame(rows)
    by_step = pd.DataFrame({c: 100 * a.mean(axis=0) for c, a in curves.items()}).T
    by_step.columns = [f"t{t}" for t in range(by_step.shape[1])]
    write_atomic(out / "inspect.csv", lambda tmp: summary.merge(by_step, left_on="cell", right_index=True)
                 .to_csv(tmp, index=False))
    text = markdown(run.info.get("title") or path.name, path, sets, summary, by_step)
    write_atomic(out / "inspect.md", lambda tmp: tmp.write_text(text))
    return out / "inspect.md"


@guarded
def main(argv=None) -> None:
    parser = Parser(prog="countgrid-inspect", description=__doc__, formatter_class=RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="a run directory of a run with keep_weights=true")
    parser.add_argument("--out", type=Path, default=None, help="where to write (default: the run directory)")
    parser.add_argument("--repetitions", type=int, default=3,
                        help="repetitions whose trajectories are drawn per cell (all are read out; default 3)")
    args = parser.parse_args(argv)
    if args.repetitions < 1:
        parser.error(f"--repetitions must be at least 1, got {args.repetitions}")
    if not args.run.is_dir():
        raise InspectError(f"{args.run}: no such folder; give the run directory of a run with keep_weights=true")
    if not (args.run / "results.csv").exists():
        raise InspectError(f"{args.run} is not a run directory (no results.csv)")
    out = args.out or args.run
    if (why := folder_problem(out)) is not None:
        raise InspectError(f"{'--out ' if args.out else ''}{out} cannot be written ({why}); choose another folder")
    print(f"wrote {inspect_run(args.run, out, args.repetitions)}")
