"""Training: a population of repetitions as one batched computation, and the plain reference trainer.

Repetition k's initial weights and sub-epochs come from its own seeded streams (Job.rng: drawn from its
network key, countgrid.runs.keys), so a population of any size, split in any way over workers, trains
repetition k identically, and so does any cell trained alike.
Adam is elementwise, so one Adam over the stacked tensors is exactly P independent Adams.
"""

from __future__ import annotations

import functools
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch

from countgrid.engines import LOSS_PARTS, adam_eps, engine_class, recurrent_core, set_torch_moments
from countgrid.engines.backprop import Pass
from countgrid.model import scoring
from countgrid.model.data import GestureTable, SubEpochs, SubEpochStream, draw_sub_epochs
from countgrid.model.network import (
    ReferenceNetwork,
    init_weights,
    make_batch,
    stack_population,
    weighted,
)
from countgrid.runs import keys

# Job and Optimiser are the key's (countgrid.runs.keys); training.Job is where the API page names them
from countgrid.runs.keys import Job, Optimiser  # noqa: F401

DTYPES = {"float32": torch.float32, "float64": torch.float64}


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
    # [sub-epochs trained, P, 2]: SSE of the number and the gesture outputs per sub-epoch (whatever train.loss)
    losses: np.ndarray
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


def initial_weights(job: Job) -> list[dict[str, np.ndarray]]:
    return [init_weights(job.arch, job.rng(k, "init"), job.recurrent_init) for k in job.repetitions]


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
    opt = job.optimiser
    engine = engine_class(job.engine)(params, job.arch, lr=opt.lr, betas=opt.betas, eps=opt.eps,
                                      eps_hat=opt.eps_form == "epsilon_hat", loss_weights=job.loss_weights)
    streams = [
        SubEpochStream(job.rng(k, "train"), job.layout, job.chunk)
        for k in job.repetitions
    ]
    start = 0 if resume is None else resume.done
    if resume is not None:
        engine.set_moments(start, resume.exp_avg, resume.exp_avg_sq)
        for s in streams:
            s.skip(start)
    losses = torch.zeros(job.sub_epochs - start, len(job.repetitions), len(LOSS_PARTS), dtype=torch.float64)
    finite = torch.ones(len(job.repetitions), dtype=torch.bool)
    done = 0
    while done < job.sub_epochs - start:
        count = min(job.chunk, job.sub_epochs - start - done)
        chunk = engine.lay_out([s.take(count) for s in streams], job.layout, table, dtype)
        losses[done : done + count] = engine.train_chunk(chunk, count)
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
    exp_avg, exp_avg_sq = engine.moments() if job.sub_epochs > start else (resume.exp_avg, resume.exp_avg_sq)
    final = {k: v.detach() for k, v in params.items()}
    at = first_divergence(losses.numpy())
    return Trained(final, losses.numpy(), np.where(at >= 0, at + start, -1),
                   state=State(job.sub_epochs, {k: v.clone() for k, v in final.items()}, exp_avg, exp_avg_sq))


def first_divergence(losses: np.ndarray) -> np.ndarray:
    """[steps, P, parts] -> [P] index of the first step whose loss is NaN or infinite, -1 if none."""
    bad = ~np.isfinite(losses).all(axis=-1)
    return np.where(bad.any(axis=0), bad.argmax(axis=0), -1)


def scored_sub_epochs(job: Job, sets: int, stream: str = "test") -> SubEpochs:
    """Each repetition's own `sets` sub-epochs from `stream`, as one long sub-epoch [P, sets x S, ...]."""
    per_rep = [draw_sub_epochs(job.rng(k, stream), job.layout, sets)
               for k in job.repetitions]
    S = job.layout.sequences
    return SubEpochs(np.stack([d.visual.reshape(sets * S, -1) for d in per_rep]),
                     np.stack([d.gesture_index.reshape(sets * S, -1) for d in per_rep]))


# Within remembered_outputs(): each scored population's outputs on its sets, by its networks' keys.
_REMEMBERED: dict | None = None
REMEMBERED_POPULATIONS = 200  # about 10 MB each at 15 repetitions and 50 test sets


@contextmanager
def remembered_outputs():
    """Within it, `evaluate` keeps a population's outputs on its test (or validation) sets by its networks'
    keys, and scores them again from there: the fit scores the same stored networks under many scoring
    rules, and a network's outputs are the same under every rule. Only for stored networks: a network in
    training has its key before it has its weights."""
    global _REMEMBERED
    previous, _REMEMBERED = _REMEMBERED, {}
    try:
        yield
    finally:
        _REMEMBERED = previous


@flushing_denormals
def evaluate(
    params: dict[str, torch.Tensor], job: Job, table: GestureTable, sets: int, stream: str = "test",
    rules: scoring.Rules = scoring.Rules(),
) -> dict[str, np.ndarray]:
    """Score every repetition on its own `sets` sub-epochs from `stream` (test or validation)."""
    memo = None if _REMEMBERED is None else (tuple(keys.network_key(job, k) for k in job.repetitions), sets, stream)
    if memo is not None and memo in _REMEMBERED:
        flat, outputs = _REMEMBERED[memo]
    else:
        flat = scored_sub_epochs(job, sets, stream)
        batch = make_batch(flat, job.layout, table, params["input"].dtype, repeat=sets)
        with torch.no_grad():
            forward = Pass(params, job.arch, batch, recurrent_core(job.core)).outputs()
            outputs = {k: v.numpy() for k, v in forward.items()}
        if memo is not None:
            if len(_REMEMBERED) >= REMEMBERED_POPULATIONS:
                _REMEMBERED.clear()
            _REMEMBERED[memo] = flat, outputs
    k = job.layout.substeps
    objects, trigger = np.tile(job.layout.objects, sets), np.tile(job.layout.trigger, sets)
    words = job.layout.words
    scores = scoring.score({b: o[:, :, k - 1 :: k] for b, o in outputs.items()}, flat.gesture_index, objects,
                           trigger, table.prototypes, job.layout.max_objects, rules, words)
    if k > 1 and len(outputs) == 2:
        scores["synchrony"] = scoring.synchrony(outputs, flat.gesture_index, objects, trigger, table.prototypes,
                                                k, rules.word_threshold, words, rules.word_rule)
    return scores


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
        set_torch_moments(opt, dict(net.weights.items()), resume.done, resume.exp_avg, resume.exp_avg_sq)
    losses = []
    done = 0 if resume is None else resume.done
    for c in range(len(sub_epochs.visual)):
        opt.param_groups[0]["eps"] = adam_eps(job.optimiser.eps, job.optimiser.betas[1], done + c + 1,
                                              job.optimiser.eps_form == "epsilon_hat")
        b = make_batch(sub_epochs[c : c + 1], job.layout, table, dtype)
        out = net(b.trigger, b.visual[0], b.gesture[0], b.loop_start)
        parts = {}
        if "numbers" in out:
            parts["numbers"] = ((out["numbers"] - b.numbers) ** 2).sum()
        if "gestures" in out:
            parts["gestures"] = ((out["gestures"] - b.gesture[0]) ** 2).sum()
        opt.zero_grad()
        weighted(parts, job.loss_weights).backward()
        opt.step()
        losses.append(sum(parts.values()).item())  # the sum of squared errors whatever train.loss
    return net, np.array(losses)
