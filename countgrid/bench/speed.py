"""`python -m countgrid.bench`: countgrid's trainer against the plain reference trainer, over the whole
training schedule a study runs, on the same machine in one command.

Both trainers run the same workload (15 repetitions of a cell, in the populations a study run makes, on
2 workers with one torch thread each): the baseline is the plain per-network trainer
(training.train_reference: one network, a Python loop over time, autograd, torch's Adam), countgrid the
population trainer. Each is timed in three windows of a full-length training (20000 sub-epochs): at its
start, its middle and its end, because a trained network is not a fresh one: late in training small
gradients and Adam's moments fall towards the denormal range, where x86 arithmetic is many times
slower unless denormals are flushed, so a window at the start alone can misjudge a whole run. Each
window is run a few times (--rounds) for each trainer and the fastest kept, as timeit does: on a shared
virtual machine single windows read up to 40 % slow when the neighbours are busy.

The middle and end windows go on from states reached by actually training: countgrid's trainer takes
each population from its Glorot draw to the window's start on the cell's own seeded streams, and the
state (weights and Adam's moments; training.State) is stored once in the build cache
(compiled.cache_dir()/bench/, keyed by the workload, the schedule and the compiled core's build) and
reused by later runs. Both trainers continue from the same state, the reference trainer network by
network, on the sub-epochs that follow. The whole schedule's cost is the trapezoidal rule over the
three windows' per-sub-epoch costs, (start + 2 middle + end) / 4; `speedup:` is condition 8's ratio of
those. The baseline runs shorter windows (its cost per sub-epoch within a window is flat). Besides
conditions 8 and 4 of Study 1, a leaky cell of the continuous-time study (condition 8 with tau 2, every
step 3 network steps: +study=continuous) is timed the same way.

`--visual` measures something else: the camera's visual maps (visual=camera) against the ideal map, the
data of a population's sub-epochs and its training, each timed with both in the same command. `--startup`
times how long the commands take to start (countgrid.bench.startup). `--dask` times `+study=1` on parallel=dask
against parallel=local, `--repetitions` repetitions of `--schedule` sub-epochs on `--n-jobs` workers, and
prints the planner's makespans on 1 to 128 workers (countgrid.bench.scaling).
"""

from __future__ import annotations

import dataclasses
import pickle
import time
from argparse import RawDescriptionHelpFormatter
from pathlib import Path
from typing import TYPE_CHECKING

from countgrid.errors import InputError, Parser, guarded
from countgrid.runs import keys

# torch and the trainers are imported by the functions that use them: --help, --startup and a bad option
# end before any of them would be needed
if TYPE_CHECKING:
    from countgrid.model.data import GestureTable, Layout
    from countgrid.model.network import Architecture
    from countgrid.runs.training import Job, State

PHASES = ("start", "middle", "end")

@dataclasses.dataclass(frozen=True)
class Cell:
    """A benchmarked cell: its blocks, its units' time constant and the network steps a step of a sequence."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    loop: bool
    tau: float = 1.0
    substeps: int = 1

    def arch(self, hidden: int) -> Architecture:
        from countgrid.model.network import Architecture

        return Architecture(self.inputs, self.outputs, self.loop, hidden, tau=self.tau)

    def layout(self, layout: Layout) -> Layout:
        return dataclasses.replace(layout, substeps=self.substeps)


C8 = (("trigger", "visual", "gesture"), ("numbers", "gestures"), False)
CONDITIONS = {
    "c8 (V, G -> N, G)": Cell(*C8),
    "c4 (V + loop -> N, G)": Cell(("trigger", "visual"), ("numbers", "gestures"), True),
    "c8 leaky (tau 2, 3 substeps)": Cell(*C8, tau=2.0, substeps=3),
}


def flops_per_sub_epoch(arch: Architecture, sequences: int, steps: int) -> float:
    """Multiply-adds x 2 of one training step of one network: forward, then twice that backward (steps:
    network steps, substeps counted; a leaky unit's few element-wise operations are not)."""
    rows = arch.input_rows()
    H, ST = arch.hidden, sequences * steps
    outputs = sum(arch.output_size(b) for b in arch.outputs)
    constant = sum(rows[b].stop - rows[b].start for b in ("trigger", "visual") if b in rows) * sequences * H
    varying = sum(rows[b].stop - rows[b].start for b in ("gesture", "loop") if b in rows) * ST * H
    forward = 2 * (ST * H * H + ST * H * outputs + constant + varying)
    return 3 * forward


def matmul_rate(seconds: float = 1.0) -> float:
    """FLOP/s of one thread on a large square product (the machine's practical limit per core)."""
    import torch

    torch.set_num_threads(1)
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    a @ b
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return n * 2 * 1024**3 / (time.perf_counter() - t0)


def positions(schedule: int, window: int) -> dict[str, int]:
    """Where each window starts: at the start, around the middle and at the end of the schedule."""
    return {"start": 0, "middle": max(0, schedule // 2 - window // 2), "end": max(0, schedule - window)}


def _states(job: Job, table: GestureTable, stops: list[int]) -> list[dict]:
    """Train the population from its Glorot draw, keeping its state at each stop."""
    import torch

    from countgrid.runs.training import train_population

    torch.set_num_threads(1)
    out, state = [], None
    for stop in stops:
        state = train_population(dataclasses.replace(job, sub_epochs=stop), table, resume=state).state
        out.append(dataclasses.asdict(state))
    return out


def states_file(jobs: list[Job], table: GestureTable, stops: list[int], folder: Path) -> Path:
    """Where states() keeps the states of these populations: keyed by the workload, the gesture table, the
    stops and the compiled core's build."""
    from countgrid.engines.compiled import library

    # the populations' networks (countgrid.runs.keys), where they stop and the core's build name the states
    networks = [[keys.network_key(job, k) for k in job.repetitions] for job in jobs]
    key = keys.digest([networks, table.checksum, stops, Path(library()._name).name])
    return folder / f"states-{key[:16]}.pt"


def states(jobs: list[Job], table: GestureTable, stops: list[int], n_jobs: int,
           folder: Path) -> list[dict[int, State | None]]:
    """Each population's state at each stop (None at 0: the Glorot draw), made once and kept in `folder`."""
    import torch
    from joblib import Parallel, delayed

    from countgrid.runs.training import State

    path = states_file(jobs, table, stops, folder)
    late = [s for s in stops if s > 0]
    if path.exists():
        try:
            made = torch.load(path, weights_only=True)
        except (OSError, RuntimeError, EOFError, ValueError, pickle.UnpicklingError) as error:
            raise InputError(f"{path} is not a states file countgrid-bench wrote ({type(error).__name__}); "
                             "delete it to train the states again") from None
    else:
        print(f"  (training the states at sub-epochs {late} once; cached in {path})", flush=True)
        made = Parallel(n_jobs=n_jobs)(delayed(_states)(job, table, late) for job in jobs)
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save(made, path.with_suffix(".tmp"))
        path.with_suffix(".tmp").replace(path)
    return [{0: None, **{s: State(**d) for s, d in zip(late, per_job)}} for per_job in made]


def _countgrid_window(job: Job, table: GestureTable, state: State | None) -> None:
    """countgrid's trainer takes the job's population from `state` to job.sub_epochs."""
    import torch

    from countgrid.runs.training import train_population

    torch.set_num_threads(1)
    train_population(job, table, resume=state)


def _reference_window(job: Job, table: GestureTable, state: State | None, count: int) -> None:
    """The plain trainer trains each of the job's networks `count` sub-epochs on from `state`."""
    import torch

    from countgrid.model.data import SubEpochStream
    from countgrid.runs.training import initial_weights, train_reference

    torch.set_num_threads(1)
    start = 0 if state is None else state.done
    for i, (k, w) in enumerate(zip(job.repetitions, initial_weights(job))):
        stream = SubEpochStream(job.rng(k, "train"), job.layout, job.chunk)
        stream.skip(start)
        train_reference(job, table, w, stream.take(count), resume=None if state is None else state.network(i))


def _fastest(calls, n_jobs: int, rounds: int) -> float:
    """Wall seconds of the fastest of `rounds` runs of calls() (a fresh batch of delayed calls each time): a
    shared machine's neighbours slow single windows by up to 40 %."""
    from joblib import Parallel

    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        Parallel(n_jobs=n_jobs)(calls())
        best = min(best, time.perf_counter() - t0)
    return best


def _warm_worker(table: GestureTable) -> None:
    """Neither the one-time build of the compiled core (cached per machine) nor either trainer's first,
    slower steps (allocations, torch's first calls) are part of the timing."""
    import torch

    from countgrid.engines.compiled import library
    from countgrid.model.data import Layout
    from countgrid.runs.training import Job, Optimiser, train_population

    torch.set_num_threads(1)
    library()
    for cell in CONDITIONS.values():
        job = Job("warm", cell.arch(68), cell.layout(Layout(12, 10, 20, "stay")), Optimiser(0.005), 20, 0, (0, 1))
        train_population(job, table)
        _reference_window(job, table, None, 3)


def _warm(n_jobs: int, table: GestureTable) -> None:
    from joblib import Parallel, delayed

    from countgrid.engines.compiled import library

    library()
    Parallel(n_jobs=n_jobs)(delayed(_warm_worker)(table) for _ in range(n_jobs))


def shares(job: Job, table: GestureTable, schedule: int) -> dict:
    """Shares of one worker's population run of a full-length training: data (drawn and laid out as the
    training loop does it) and evaluation, against training steps timed at the start."""
    import torch

    from countgrid.engines.backprop import Inputs
    from countgrid.model.data import draw_sub_epochs
    from countgrid.runs.training import evaluate, train_population

    torch.set_num_threads(1)
    n, arch, layout = job.chunk, job.arch, job.layout

    def draw_and_lay_out():
        parts = [draw_sub_epochs(job.rng(k, "train"), layout, n) for k in job.repetitions]
        Inputs.of_sub_epochs(arch, parts, layout, table, torch.float32)

    draw_and_lay_out()
    t0 = time.perf_counter()
    draw_and_lay_out()
    data = (time.perf_counter() - t0) / n
    short = dataclasses.replace(job, sub_epochs=200)
    trained = train_population(short, table)
    t0 = time.perf_counter()
    train_population(short, table)
    step = (time.perf_counter() - t0) / 200
    t0 = time.perf_counter()
    evaluate(trained.params, short, table, 50)
    evaluation = time.perf_counter() - t0
    full = step * schedule + evaluation
    return {"data_share": data * schedule / full, "eval_share": evaluation / full}


def bench_condition(name: str, cell: Cell, table, layout, args) -> dict:
    """Per phase, each trainer's wall seconds per network per 1000 sub-epochs, and the schedule's."""
    from joblib import delayed

    from countgrid.engines.compiled import cache_dir
    from countgrid.runs.planning import populations
    from countgrid.runs.training import Job, Optimiser

    arch, layout = cell.arch(args.hidden), cell.layout(layout)
    reps = args.repetitions
    jobs = [Job(name, arch, layout, Optimiser(0.005), args.schedule, 0, p)
            for p in populations(reps, args.max_population, args.n_jobs, cells=1)]
    at = positions(args.schedule, args.sub_epochs)
    start_states = states(jobs, table, sorted(set(at.values())), args.n_jobs, args.states or cache_dir() / "bench")
    out = {"phases": {}}
    per_1000 = 1000 / reps
    for phase, position in at.items():
        windows = [(job, st[position]) for job, st in zip(jobs, start_states)]
        end = position + args.sub_epochs
        countgrid = _fastest(lambda: (delayed(_countgrid_window)(dataclasses.replace(job, sub_epochs=end), table, state)
                                      for job, state in windows), args.n_jobs, args.rounds)
        baseline = _fastest(lambda: (delayed(_reference_window)(job, table, state, args.baseline_sub_epochs)
                                     for job, state in windows), args.n_jobs, args.rounds)
        out["phases"][phase] = {"position": position, "countgrid": countgrid * per_1000 / args.sub_epochs,
                                "baseline": baseline * per_1000 / args.baseline_sub_epochs}
    for trainer in ("baseline", "countgrid"):
        t = {ph: v[trainer] for ph, v in out["phases"].items()}
        out[trainer] = (t["start"] + 2 * t["middle"] + t["end"]) / 4
    out.update(shares(jobs[0], table, args.schedule))
    out["flops"] = flops_per_sub_epoch(arch, layout.sequences, layout.steps * layout.substeps)
    return out


def options() -> Parser:
    """countgrid-bench's options."""
    parser = Parser(prog="countgrid-bench", description=__doc__, formatter_class=RawDescriptionHelpFormatter)
    parser.add_argument("--repetitions", type=int, default=15)
    parser.add_argument("--schedule", type=int, default=20000, help="the training's length in sub-epochs")
    parser.add_argument("--sub-epochs", type=int, default=2000, help="countgrid trainer's sub-epochs per window")
    parser.add_argument("--baseline-sub-epochs", type=int, default=100,
                        help="reference trainer's sub-epochs per window")
    parser.add_argument("--hidden", type=int, default=68)
    parser.add_argument("--rounds", type=int, default=3,
                        help="times each window (or, with --startup, each command) is run; the fastest is kept")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--max-population", type=int, default=15)
    parser.add_argument("--states", type=Path, default=None,
                        help="folder of the stored training states (default: the build cache's bench/)")
    parser.add_argument("--visual", action="store_true",
                        help="only compare the camera's visual maps with the ideal map (data and training cost)")
    parser.add_argument("--startup", action="store_true",
                        help="only time how long the commands take to start: --help, a config error, the report's "
                             "--help (countgrid.bench.startup)")
    parser.add_argument("--dask", action="store_true",
                        help="only time +study=1 on parallel=dask (a LocalCluster of --n-jobs workers) against "
                             "parallel=local (--repetitions, --schedule sub-epochs, the fastest of --rounds), and "
                             "print the planner's makespans on 1 to 128 workers (countgrid.bench.scaling)")
    parser.add_argument("--fit", type=Path, default=None, metavar="STORE",
                        help="only time a scoring-only search (countgrid.fit) over the paper's networks in STORE "
                             "against a rescoring run of the main command (countgrid.bench.fit_speed)")
    parser.add_argument("--fit-trials", type=int, default=50, help="with --fit: the search's trials")
    return parser


@guarded
def main(argv=None) -> None:
    parser = options()
    args = parser.parse_args(argv)
    if args.fit is not None:
        from countgrid.bench.fit_speed import report

        return report(args.fit, args.fit_trials)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1 (got {args.rounds})")
    for name in ("repetitions", "schedule", "sub_epochs", "baseline_sub_epochs", "hidden", "n_jobs", "max_population"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1 (got {getattr(args, name)})")
    if args.states is not None and args.states.exists() and not args.states.is_dir():
        raise InputError(f"--states {args.states}: not a folder; give the folder the training states are kept in "
                         "(it is made if missing)")
    if args.startup:
        from countgrid.bench.startup import report

        report(args.rounds)
        return
    if args.dask:
        from countgrid.bench.scaling import dask_against_local

        dask_against_local(args.repetitions, args.schedule, args.n_jobs, args.rounds)
        return
    from countgrid.model.data import GestureTable, Layout

    table = GestureTable.from_csv()
    layout = Layout(12, 10, 20, "stay")
    if args.visual:
        from countgrid.bench.visual_cost import visual_cost

        visual_cost(table, layout, args.sub_epochs)
        return
    speedup(args, table, layout)


def speedup(args, table, layout) -> None:
    """The trainers compared over the whole schedule (the module's docstring); prints `speedup:` last."""
    _warm(args.n_jobs, table)
    rate = matmul_rate()
    print(f"machine: {args.n_jobs} workers x 1 torch thread; large matmul {rate / 1e9:.0f} GFLOP/s per core")
    print(f"workload: {args.repetitions} repetitions, {args.hidden} hidden, a {args.schedule}-sub-epoch schedule; "
          f"windows of {args.sub_epochs} sub-epochs (countgrid) and {args.baseline_sub_epochs} (baseline) at its "
          f"start, middle and end, each the fastest of {args.rounds} rounds")
    speedup = None
    for name, cell in CONDITIONS.items():
        print(f"\n{name}:", flush=True)
        r = bench_condition(name, cell, table, layout, args)
        floor = r["flops"] * 1000 / (rate * args.n_jobs)  # s per network per 1000 sub-epochs, wall
        print(f"  {r['flops'] / 1e6:.1f} MFLOP per network-sub-epoch; seconds per network per 1000 sub-epochs:")
        for phase, v in r["phases"].items():
            print(f"  {phase:<6} (from sub-epoch {v['position']:>5}): baseline {v['baseline']:.3f}, "
                  f"countgrid {v['countgrid']:.3f}, ratio {v['baseline'] / v['countgrid']:.1f}x")
        start, end = (r["phases"][p]["countgrid"] for p in ("start", "end"))
        ratio = r["baseline"] / r["countgrid"]
        print(f"  whole schedule (start + 2 middle + end) / 4: baseline {r['baseline']:.3f}, "
              f"countgrid {r['countgrid']:.3f}")
        print(f"  ratio: {ratio:.1f}x; countgrid at the end / at the start: {end / start:.2f}; countgrid runs at "
              f"{floor / r['countgrid']:.0%} of the matmul limit ({floor:.3f} s)")
        print(f"  share of a {args.schedule}-sub-epoch population run: data generation and layout "
              f"{r['data_share']:.1%}, evaluation (50 test sets) {r['eval_share']:.1%}")
        if speedup is None:
            speedup = ratio
    print(f"speedup: {speedup:.1f}")


if __name__ == "__main__":
    main()
