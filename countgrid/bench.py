"""`python -m countgrid.bench`: countgrid's trainer against the plain reference trainer, same machine.

Both run the same workload (15 repetitions of a cell) on the same 2 workers with one torch thread each:
- baseline: the plain per-network trainer (training.train_reference: one network, a Python loop over
  time, autograd), the repetitions split over the joblib processes;
- countgrid: the population trainer as `python -m countgrid` runs it (runner.run_job tasks).
The baseline runs fewer sub-epochs and is scaled per sub-epoch (its cost per sub-epoch is constant).
"""

from __future__ import annotations

import argparse
import time

import torch
from joblib import Parallel, delayed

from countgrid.backprop import Inputs
from countgrid.compiled import library
from countgrid.data import GestureTable, Layout, SubEpochStream, draw_sub_epochs, repetition_rng
from countgrid.grid import Cell
from countgrid.model import Architecture
from countgrid.runner import populations, run_job, split
from countgrid.training import Job, Optimiser, evaluate, initial_weights, train_population, train_reference

CONDITIONS = {
    "c8 (V, G -> N, G)": (("trigger", "visual", "gesture"), ("numbers", "gestures"), False),
    "c4 (V + loop -> N, G)": (("trigger", "visual"), ("numbers", "gestures"), True),
}


def flops_per_sub_epoch(arch: Architecture, sequences: int, steps: int) -> float:
    """Multiply-adds x 2 of one training step of one network: forward, then twice that backward."""
    rows = arch.input_rows()
    H, ST = arch.hidden, sequences * steps
    outputs = sum(arch.output_size(b) for b in arch.outputs)
    constant = sum(rows[b].stop - rows[b].start for b in ("trigger", "visual") if b in rows) * sequences * H
    varying = sum(rows[b].stop - rows[b].start for b in ("gesture", "loop") if b in rows) * ST * H
    forward = 2 * (ST * H * H + ST * H * outputs + constant + varying)
    return 3 * forward


def matmul_rate(seconds: float = 1.0) -> float:
    """FLOP/s of one thread on a large square product (the machine's practical limit per core)."""
    torch.set_num_threads(1)
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    a @ b
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return n * 2 * 1024**3 / (time.perf_counter() - t0)


def _reference_worker(job: Job, table: GestureTable, sub_epochs: int) -> float:
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    for k, w in zip(job.repetitions, initial_weights(job)):
        data = SubEpochStream(repetition_rng(job.seed, job.cell, k, "train"), job.layout, job.chunk).take(sub_epochs)
        train_reference(job, table, w, data)
    return time.perf_counter() - t0


def _warm_worker() -> None:
    torch.set_num_threads(1)
    library()  # the one-time build of the compiled core (cached per machine) is not part of the timing


def _warm(n_jobs: int) -> None:
    library()
    Parallel(n_jobs=n_jobs)(delayed(_warm_worker)() for _ in range(n_jobs))


def bench_condition(name, blocks, table, layout, args) -> dict:
    inputs, outputs, loop = blocks
    arch = Architecture(inputs, outputs, loop, args.hidden)
    reps = args.repetitions
    out = {}
    # Baseline: plain trainer, repetitions split over the workers.
    parts = split(reps, -(-reps // args.n_jobs))
    t0 = time.perf_counter()
    Parallel(n_jobs=args.n_jobs)(
        delayed(_reference_worker)(Job(name, arch, layout, Optimiser(0.005), args.baseline_sub_epochs, 0, p),
                                   table, args.baseline_sub_epochs) for p in parts)
    out["baseline"] = (time.perf_counter() - t0) / reps / args.baseline_sub_epochs * 1000
    # countgrid: the runner's tasks, as a study run makes them.
    cell = Cell("bench", name, name, name, arch, 0.005, args.sub_epochs, layout.gesture_pad, {})
    tasks = [Job(name, arch, layout, Optimiser(0.005), args.sub_epochs, 0, p)
             for p in populations(reps, args.max_population, args.n_jobs, cells=1)]
    t0 = time.perf_counter()
    Parallel(n_jobs=args.n_jobs)(delayed(run_job)(cell, job, table, 1, 0.5) for job in tasks)
    out["countgrid"] = (time.perf_counter() - t0) / reps / args.sub_epochs * 1000
    # Shares of one worker's population run of a full-length training: data (drawn and laid out as the
    # training loop does it), evaluation.
    torch.set_num_threads(1)
    job = tasks[0]
    n = job.chunk

    def draw_and_lay_out():
        parts = [draw_sub_epochs(repetition_rng(0, name, k, "train"), layout, n) for k in job.repetitions]
        Inputs.of_sub_epochs(arch, parts, layout, table, torch.float32)

    draw_and_lay_out()
    t0 = time.perf_counter()
    draw_and_lay_out()
    data = (time.perf_counter() - t0) / n
    short = Job(name, arch, layout, Optimiser(0.005), 200, 0, job.repetitions)
    trained = train_population(short, table)
    t0 = time.perf_counter()
    train_population(short, table)
    step = (time.perf_counter() - t0) / 200
    t0 = time.perf_counter()
    evaluate(trained.params, short, table, 50)
    evaluation = time.perf_counter() - t0
    full = step * 20000 + evaluation
    out["data_share"] = data * 20000 / full
    out["eval_share"] = evaluation / full
    out["flops"] = flops_per_sub_epoch(arch, layout.sequences, layout.steps)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repetitions", type=int, default=15)
    parser.add_argument("--sub-epochs", type=int, default=4000, help="countgrid trainer's sub-epochs")
    parser.add_argument("--baseline-sub-epochs", type=int, default=150, help="reference trainer's sub-epochs")
    parser.add_argument("--hidden", type=int, default=68)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--max-population", type=int, default=15)
    args = parser.parse_args(argv)
    table = GestureTable.from_csv()
    layout = Layout(12, 10, 20, "stay")
    _warm(args.n_jobs)
    rate = matmul_rate()
    print(f"machine: {args.n_jobs} workers x 1 torch thread; large matmul {rate / 1e9:.0f} GFLOP/s per core")
    print(f"workload: {args.repetitions} repetitions, {args.hidden} hidden; countgrid {args.sub_epochs} "
          f"sub-epochs, baseline {args.baseline_sub_epochs} sub-epochs (scaled per sub-epoch)")
    speedup = None
    for name, blocks in CONDITIONS.items():
        r = bench_condition(name, blocks, table, layout, args)
        ratio = r["baseline"] / r["countgrid"]
        floor = r["flops"] * 1000 / (rate * args.n_jobs)  # s per network per 1000 sub-epochs, wall
        print(f"\n{name}: {r['flops'] / 1e6:.1f} MFLOP per network-sub-epoch")
        print(f"  baseline (plain trainer):  {r['baseline']:.3f} s per network per 1000 sub-epochs")
        print(f"  countgrid (population):    {r['countgrid']:.3f} s per network per 1000 sub-epochs")
        print(f"  ratio: {ratio:.1f}x; countgrid runs at {floor / r['countgrid']:.0%} of the matmul limit "
              f"({floor:.3f} s)")
        print(f"  share of a 20000-sub-epoch population run: data generation and layout {r['data_share']:.1%}, "
              f"evaluation (50 test sets) {r['eval_share']:.1%}")
        if speedup is None:
            speedup = ratio
    print(f"speedup: {speedup:.1f}")


if __name__ == "__main__":
    main()
