"""Training: a population of repetitions as one batched computation, and the plain reference trainer.

Repetition k's initial weights and sub-epochs come from its own seeded streams (data.repetition_rng),
so a population of any size, split in any way over workers, trains repetition k identically.
Adam is elementwise, so one Adam over the stacked tensors is exactly P independent Adams.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import torch

from countgrid import scoring
from countgrid.backprop import Inputs, Pass, fold_loop, unfold_loop
from countgrid.data import GestureTable, Layout, SubEpochs, SubEpochStream, draw_sub_epochs, repetition_rng
from countgrid.model import Architecture, Batch, ReferenceNetwork, forward, glorot_init, sse, stack_population

DTYPES = {"float32": torch.float32, "float64": torch.float64}
# compiled: the hand-written pass with its recurrent core compiled (fastest, float32); backprop: the same
# pass all in torch; autograd: model.forward + torch.autograd (the check on both).
ENGINES = ("compiled", "backprop", "autograd")
LOSS_PARTS = ("numbers", "gestures")


@dataclass(frozen=True)
class Optimiser:
    lr: float
    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = 1e-8


@dataclass(frozen=True)
class Job:
    """Everything that determines the training of some repetitions of one cell."""

    cell: str
    arch: Architecture
    layout: Layout
    optimiser: Optimiser
    sub_epochs: int
    seed: int
    repetitions: tuple[int, ...]
    dtype: str = "float32"
    chunk: int = 500
    engine: str = "compiled"

    @property
    def core(self) -> str:
        """The recurrent core of the hand-written pass (backprop.CORES)."""
        return "compiled" if self.engine == "compiled" else "torch"


@dataclass
class State:
    """A population's training state after `done` sub-epochs: its weights and Adam's moments, which with
    the repetitions' streams (advanced by `done` sub-epochs) continue the training exactly."""

    done: int
    params: dict[str, torch.Tensor]
    exp_avg: dict[str, torch.Tensor]
    exp_avg_sq: dict[str, torch.Tensor]

    def network(self, i: int) -> State:
        """Network i's own state (every tensor without the population axis), for the reference trainer."""
        def pick(tensors):
            return {k: v[i].clone() for k, v in tensors.items()}

        return State(self.done, pick(self.params), pick(self.exp_avg), pick(self.exp_avg_sq))


@dataclass
class Trained:
    params: dict[str, torch.Tensor]
    losses: np.ndarray  # [sub-epochs trained, P, 2]: SSE of the number and the gesture outputs per sub-epoch
    diverged_at: np.ndarray  # [P]: first sub-epoch with a non-finite loss, -1 if none
    extras: dict = field(default_factory=dict)
    state: State | None = None  # where the training stopped (to continue it: train_population(resume=...))


def flushing_denormals(function):
    """Run with denormal floats flushed to zero (torch.set_flush_denormal: FTZ and DAZ in this thread).

    Late in training small gradients and Adam's moments fall below the smallest normal float, and x86
    arithmetic on denormals is many times slower; TensorFlow, the paper's framework, flushes them in its
    own threads. torch has no getter for the mode, so it is set off again after (torch's default). The
    compiled core sets the same mode itself around every call.
    """
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        torch.set_flush_denormal(True)
        try:
            return function(*args, **kwargs)
        finally:
            torch.set_flush_denormal(False)

    return wrapper


def make_batch(
    sub: SubEpochs, layout: Layout, table: GestureTable, dtype: torch.dtype, repeat: int = 1
) -> Batch:
    """Tensors for P networks from stacked sub-epochs [P, S', ...] (S' = repeat x the layout's S)."""
    prototypes = torch.tensor(table.prototypes, dtype=dtype)
    return Batch(
        trigger=torch.tensor(np.tile(layout.trigger, repeat), dtype=dtype),
        visual=torch.as_tensor(sub.visual, dtype=dtype),
        gesture=prototypes[torch.as_tensor(sub.gesture_index)],
        numbers=torch.tensor(np.tile(layout.number_targets(), (repeat, 1, 1)), dtype=dtype),
        loop_start=prototypes[table.loop_start_index(layout.gesture_pad)],
    )


def initial_weights(job: Job) -> list[dict[str, np.ndarray]]:
    return [glorot_init(job.arch, repetition_rng(job.seed, job.cell, k, "init")) for k in job.repetitions]


class CompiledSteps:
    """train.engine=compiled's inner loop over a chunk: per sub-epoch two compiled calls (the core, Adam),
    the inputs' addresses moved on by one sub-epoch, the folded loop refolded in place, and nothing else
    rebuilt; building a Pass each step costs a tenth of the step. Sub-epoch 0 of each chunk goes through
    the checked path (Pass and Core check every shape), the rest reuse what it set up."""

    def __init__(self, params: dict[str, torch.Tensor], arch: Architecture, lr: float, betas, eps: float):
        from countgrid.compiled import Adam, Core

        self.params, self.arch = params, arch
        self.core = Core(reuse=True)  # its results are consumed within the step
        self.adam = Adam(list(params.values()), lr, betas, eps)

    def run(self, inputs: Inputs, count: int) -> torch.Tensor:
        """Train on sub-epochs 0..count-1 of `inputs` ([P, C, ...]) in turn; their losses [count, P, 2]."""
        first = Pass(self.params, self.arch, inputs[0], self.core)
        losses = torch.empty(count, first.sizes["P"], len(LOSS_PARTS))
        _, grads = first.backward()
        # the gradients are the core's result tensors, rewritten in place by every call
        pointers = self.adam.pointers([grads[name] for name in self.params])
        chunk = inputs.tensors()
        for c in range(count):
            if c > 0:
                if first.folded:
                    fold_loop(self.params, self.arch, inputs.loop_start, out=first.core_params)
                self.core.move_to(chunk, c)
                results = self.core.call()
                if first.folded:
                    unfold_loop(self.params, self.arch, inputs.loop_start, results, grads)
            losses[c] = self.core.results["loss"]
            self.adam.step_pointers(pointers)
        return losses


class Moments:
    """Adam's first and second moments of either optimiser (compiled.Adam, torch.optim.Adam), by parameter
    name, to read for a State and to set from one."""

    def __init__(self, optimiser, params: dict[str, torch.Tensor]):
        self.optimiser, self.params = optimiser, params

    def get(self) -> tuple[dict, dict]:
        names, opt = list(self.params), self.optimiser
        if isinstance(opt, torch.optim.Optimizer):
            state = [opt.state[p] for p in self.params.values()]
            return ({n: s["exp_avg"].clone() for n, s in zip(names, state)},
                    {n: s["exp_avg_sq"].clone() for n, s in zip(names, state)})
        return dict(zip(names, (m.clone() for m in opt.m))), dict(zip(names, (v.clone() for v in opt.v)))

    def set(self, state: State) -> None:
        opt = self.optimiser
        if isinstance(opt, torch.optim.Optimizer):
            for name, p in self.params.items():
                opt.state[p] = {"step": torch.tensor(float(state.done), dtype=torch.float32),
                                "exp_avg": state.exp_avg[name].clone(), "exp_avg_sq": state.exp_avg_sq[name].clone()}
            return
        for i, name in enumerate(self.params):
            opt.m[i].copy_(state.exp_avg[name])
            opt.v[i].copy_(state.exp_avg_sq[name])
        opt.step_count = state.done


@flushing_denormals
def train_population(
    job: Job, table: GestureTable, weights: list[dict[str, np.ndarray]] | None = None, progress=None,
    on_chunk=None, resume: State | None = None,
) -> Trained:
    """Train the job's repetitions together up to job.sub_epochs; `progress(n)` is called with sub-epochs
    done since last call, `on_chunk(done, params)` after every chunk of data (for intermediate validation).
    With `resume` (a Trained.state), training goes on from where it stopped, exactly as if it never had:
    the streams are advanced past the sub-epochs already trained, and the losses cover the rest only."""
    dtype = DTYPES[job.dtype]
    if resume is not None:
        params = {k: v.detach().clone().to(dtype) for k, v in resume.params.items()}
    else:
        params = stack_population(weights or initial_weights(job), dtype)
    manual = job.engine != "autograd"
    for p in params.values():
        p.requires_grad_(not manual)
    hyper = dict(lr=job.optimiser.lr, betas=job.optimiser.betas, eps=job.optimiser.eps)
    if job.engine == "compiled":
        steps = CompiledSteps(params, job.arch, **hyper)
        moments = Moments(steps.adam, params)
    else:
        # fused: one kernel for the whole update (half the time of foreach here); the same Adam arithmetic.
        opt = torch.optim.Adam(list(params.values()), fused=True, **hyper)
        moments = Moments(opt, params)
    streams = [
        SubEpochStream(repetition_rng(job.seed, job.cell, k, "train"), job.layout, job.chunk)
        for k in job.repetitions
    ]
    start = 0
    if resume is not None:
        start = resume.done
        moments.set(resume)
        for s in streams:
            s.skip(start)
    P = len(job.repetitions)
    losses = torch.zeros(job.sub_epochs - start, P, len(LOSS_PARTS), dtype=torch.float64)
    finite = torch.ones(P, dtype=torch.bool)
    done = 0
    while done < job.sub_epochs - start:
        count = min(job.chunk, job.sub_epochs - start - done)
        drawn = [s.take(count) for s in streams]
        if manual:  # laid out once per chunk, as the pass reads it
            inputs = Inputs.of_sub_epochs(job.arch, drawn, job.layout, table, dtype)
        else:
            batches = make_batch(SubEpochs.stack(drawn, axis=1), job.layout, table, dtype)  # [C, P, ...]
        if job.engine == "compiled":
            losses[done : done + count] = steps.run(inputs, count)
        else:
            for c in range(count):
                if manual:
                    with torch.no_grad():
                        parts, grads = Pass(params, job.arch, inputs[c], job.core).backward()
                    for name, p in params.items():
                        p.grad = grads[name]
                    opt.step()
                else:
                    batch = Batch(batches.trigger, batches.visual[c], batches.gesture[c], batches.numbers,
                                  batches.loop_start)
                    parts = sse(forward(params, job.arch, batch), batch)
                    opt.zero_grad(set_to_none=True)
                    sum(parts.values()).sum().backward()
                    opt.step()
                with torch.no_grad():
                    for i, name in enumerate(LOSS_PARTS):
                        if name in parts:
                            losses[done + c, :, i] = parts[name].detach()
        done += count
        if progress is not None:
            progress(count)
        if on_chunk is not None:
            on_chunk(start + done, {k: v.detach() for k, v in params.items()})
        # A diverged network stays NaN in its own slice (nothing is shared across the population); once
        # every network has diverged there is nothing left to train.
        finite &= torch.isfinite(losses[done - count : done]).all(dim=-1).all(dim=0)
        if not finite.any():
            losses[done:] = float("nan")
            if progress is not None:
                progress(job.sub_epochs - start - done)
            break
    exp_avg, exp_avg_sq = moments.get() if job.sub_epochs > start else (resume.exp_avg, resume.exp_avg_sq)
    final = {k: v.detach() for k, v in params.items()}
    at = first_divergence(losses.numpy())
    return Trained(final, losses.numpy(), np.where(at >= 0, at + start, -1),
                   state=State(job.sub_epochs, {k: v.clone() for k, v in final.items()}, exp_avg, exp_avg_sq))


def first_divergence(losses: np.ndarray) -> np.ndarray:
    """[steps, P, parts] -> [P] index of the first step whose loss is NaN or infinite, -1 if none."""
    bad = ~np.isfinite(losses).all(axis=-1)
    return np.where(bad.any(axis=0), bad.argmax(axis=0), -1)


@flushing_denormals
def evaluate(
    params: dict[str, torch.Tensor], job: Job, table: GestureTable, sets: int, stream: str = "test",
    rules: scoring.Rules = scoring.Rules(),
) -> dict[str, np.ndarray]:
    """Score every repetition on its own `sets` sub-epochs from `stream` (test or validation)."""
    per_rep = [draw_sub_epochs(repetition_rng(job.seed, job.cell, k, stream), job.layout, sets)
               for k in job.repetitions]
    S = job.layout.sequences
    flat = SubEpochs(
        np.stack([d.visual.reshape(sets * S, -1) for d in per_rep]),
        np.stack([d.gesture_index.reshape(sets * S, -1) for d in per_rep]),
    )
    batch = make_batch(flat, job.layout, table, params["input"].dtype, repeat=sets)
    with torch.no_grad():
        outputs = {k: v.numpy() for k, v in Pass(params, job.arch, batch, job.core).outputs().items()}
    return scoring.score(
        outputs, flat.gesture_index, np.tile(job.layout.objects, sets), np.tile(job.layout.trigger, sets),
        table.prototypes, job.layout.max_objects, rules,
    )


@flushing_denormals
def train_reference(
    job: Job, table: GestureTable, weights: dict[str, np.ndarray], sub_epochs: SubEpochs, resume: State | None = None,
) -> tuple[ReferenceNetwork, np.ndarray]:
    """Train one network the plain way on the given sub-epochs [C, S, ...]; returns it and its losses [C].
    With `resume` (one network's State), from its weights and Adam moments instead of `weights`."""
    dtype = DTYPES[job.dtype]
    if resume is not None:
        weights = {k: v.numpy() for k, v in resume.params.items()}
    net = ReferenceNetwork(job.arch, weights, dtype)
    opt = torch.optim.Adam(net.parameters(), lr=job.optimiser.lr, betas=job.optimiser.betas,
                           eps=job.optimiser.eps)
    if resume is not None:
        Moments(opt, dict(net.weights.items())).set(resume)
    losses = []
    for c in range(len(sub_epochs.visual)):
        b = make_batch(sub_epochs[c : c + 1], job.layout, table, dtype)
        out = net(b.trigger, b.visual[0], b.gesture[0], b.loop_start)
        loss = 0.0
        if "numbers" in out:
            loss = loss + ((out["numbers"] - b.numbers) ** 2).sum()
        if "gestures" in out:
            loss = loss + ((out["gestures"] - b.gesture[0]) ** 2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return net, np.array(losses)
