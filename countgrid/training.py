"""Training: a population of repetitions as one batched computation, and the plain reference trainer.

Repetition k's initial weights and sub-epochs come from its own seeded streams (data.repetition_rng),
so a population of any size, split in any way over workers, trains repetition k identically.
Adam is elementwise, so one Adam over the stacked tensors is exactly P independent Adams.
"""

from __future__ import annotations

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
class Trained:
    params: dict[str, torch.Tensor]
    losses: np.ndarray  # [sub_epochs, P, 2]: SSE of the number and the gesture outputs per sub-epoch
    diverged_at: np.ndarray  # [P]: first sub-epoch with a non-finite loss, -1 if none
    extras: dict = field(default_factory=dict)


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


def train_population(
    job: Job, table: GestureTable, weights: list[dict[str, np.ndarray]] | None = None, progress=None,
    on_chunk=None,
) -> Trained:
    """Train the job's repetitions together; `progress(n)` is called with sub-epochs done since last call,
    `on_chunk(done, params)` after every chunk of data (for intermediate validation)."""
    dtype = DTYPES[job.dtype]
    params = stack_population(weights or initial_weights(job), dtype)
    manual = job.engine != "autograd"
    for p in params.values():
        p.requires_grad_(not manual)
    hyper = dict(lr=job.optimiser.lr, betas=job.optimiser.betas, eps=job.optimiser.eps)
    if job.engine == "compiled":
        steps = CompiledSteps(params, job.arch, **hyper)
    else:
        # fused: one kernel for the whole update (half the time of foreach here); the same Adam arithmetic.
        opt = torch.optim.Adam(list(params.values()), fused=True, **hyper)
    streams = [
        SubEpochStream(repetition_rng(job.seed, job.cell, k, "train"), job.layout, job.chunk)
        for k in job.repetitions
    ]
    P = len(job.repetitions)
    losses = torch.zeros(job.sub_epochs, P, len(LOSS_PARTS), dtype=torch.float64)
    finite = torch.ones(P, dtype=torch.bool)
    done = 0
    while done < job.sub_epochs:
        count = min(job.chunk, job.sub_epochs - done)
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
            on_chunk(done, {k: v.detach() for k, v in params.items()})
        # A diverged network stays NaN in its own slice (nothing is shared across the population); once
        # every network has diverged there is nothing left to train.
        finite &= torch.isfinite(losses[done - count : done]).all(dim=-1).all(dim=0)
        if not finite.any():
            losses[done:] = float("nan")
            if progress is not None:
                progress(job.sub_epochs - done)
            break
    return Trained({k: v.detach() for k, v in params.items()}, losses.numpy(), first_divergence(losses.numpy()))


def first_divergence(losses: np.ndarray) -> np.ndarray:
    """[steps, P, parts] -> [P] index of the first step whose loss is NaN or infinite, -1 if none."""
    bad = ~np.isfinite(losses).all(axis=-1)
    return np.where(bad.any(axis=0), bad.argmax(axis=0), -1)


def evaluate(
    params: dict[str, torch.Tensor], job: Job, table: GestureTable, sets: int, stream: str = "test",
    threshold: float = 0.5,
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
        table.prototypes, job.layout.max_objects, threshold,
    )


def train_reference(
    job: Job, table: GestureTable, weights: dict[str, np.ndarray], sub_epochs: SubEpochs
) -> tuple[ReferenceNetwork, np.ndarray]:
    """Train one network the plain way on the given sub-epochs [C, S, ...]; returns it and its losses [C]."""
    dtype = DTYPES[job.dtype]
    net = ReferenceNetwork(job.arch, weights, dtype)
    opt = torch.optim.Adam(net.parameters(), lr=job.optimiser.lr, betas=job.optimiser.betas,
                           eps=job.optimiser.eps)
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
