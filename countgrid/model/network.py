"""The Elman + Jordan network (docs/model.md#the-network), as a population of independent networks.

Every weight carries a leading population dimension P: repetition k of a cell is slice k of every
tensor, so a whole cell trains as one batched computation. Weights are whole matrices, as a Keras
SimpleRNN holds them: one input kernel over all input blocks (rows in the order trigger, visual,
gesture, loop), one context (hidden -> hidden) kernel, one kernel per output block. Glorot limits
use each whole matrix's fan-in and fan-out, and blocks are row/column slices of those matrices
(which is what a weight transplant copies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from countgrid import choices
from countgrid.choices import INPUT_BLOCKS
from countgrid.model.data import GESTURE_DIMS, NUMBER_WORDS, GestureTable, Layout, SubEpochs

ACTIVATIONS = {name: getattr(torch, name) for name in choices.ACTIVATIONS}


@dataclass(frozen=True)
class Architecture:
    """Which blocks a network has and how big it is."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    loop: bool
    hidden: int
    locations: int = 20
    activation: str = "sigmoid"
    loop_feed: str = "output"
    # model.tau: leaky-integrator (continuous-time) hidden units, h_t = (1 - 1/tau) h_{t-1} + (1/tau) f(...);
    # 1 is the discrete-time network.
    tau: float = 1.0
    # Units of the numbers output: one per word, or a phonetic vocabulary's features (numbers.encoding).
    number_units: int = NUMBER_WORDS
    # model.loop_gradient: back-propagation through the output-fed loop (through), or not (stopped: the looped
    # output is an input to the next step, its gradient not followed back into the step that produced it)
    loop_gradient: str = "through"

    @property
    def loop_stops_gradient(self) -> bool:
        """Whether the gradient stops at the loop (only an output-fed loop carries one at all)."""
        return self.loop and self.loop_feed == "output" and self.loop_gradient == "stopped"

    def block_sizes(self) -> dict[str, int]:
        sizes = {"trigger": 1, "visual": self.locations, "gesture": GESTURE_DIMS}
        rows = {b: sizes[b] for b in INPUT_BLOCKS if b in self.inputs}
        if self.loop:
            rows["loop"] = GESTURE_DIMS
        return rows

    def input_rows(self) -> dict[str, slice]:
        """Rows of the input kernel that belong to each input block (loop last)."""
        rows, start = {}, 0
        for block, size in self.block_sizes().items():
            rows[block] = slice(start, start + size)
            start += size
        return rows

    @property
    def input_size(self) -> int:
        return sum(self.block_sizes().values())

    def output_size(self, block: str) -> int:
        return self.number_units if block == "numbers" else GESTURE_DIMS

    def shapes(self) -> dict[str, tuple[int, ...]]:
        """Parameter name -> shape of one network's tensor."""
        h = self.hidden
        shapes = {"input": (self.input_size, h), "context": (h, h), "hidden_bias": (h,)}
        for block in self.outputs:
            shapes[block] = (h, self.output_size(block))
            shapes[f"{block}_bias"] = (self.output_size(block),)
        return shapes

    @property
    def parameter_count(self) -> int:
        return int(sum(np.prod(s) for s in self.shapes().values()))


def glorot_init(arch: Architecture, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """One network's initial weights: Glorot-uniform over each whole matrix, zero biases."""
    params = {}
    for name, shape in arch.shapes().items():  # fixed order: the draw sequence is part of the seed contract
        if len(shape) == 2:
            limit = np.sqrt(6.0 / (shape[0] + shape[1]))
            params[name] = rng.uniform(-limit, limit, size=shape)
        else:
            params[name] = np.zeros(shape)
    return params


def init_weights(arch: Architecture, rng: np.random.Generator, recurrent: str = "glorot_uniform"
                 ) -> dict[str, np.ndarray]:
    """One network's initial weights: glorot_init's, the context weights orthogonal instead with
    `recurrent="orthogonal"` (model.recurrent_init). The orthogonal matrix is drawn after every Glorot draw,
    so the default's draws are untouched and the other matrices are the default's own."""
    params = glorot_init(arch, rng)
    if recurrent == "orthogonal":
        params["context"] = orthogonal(arch.hidden, rng)
    return params


def orthogonal(n: int, rng: np.random.Generator) -> np.ndarray:
    """TensorFlow's orthogonal initialiser at gain 1 (Keras' recurrent default): Q of the QR decomposition of
    a standard normal n x n matrix, each column's sign set by R's diagonal (so uniform over the orthogonal
    matrices)."""
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def loss_weights(arch: Architecture, layout: Layout, loss: str = "sum") -> dict[str, float]:
    """Each output block's factor on its sum of squared errors in the loss trained on (train.loss): 1 (sum),
    or one over the block's units x network steps x sequences (mean: the block's mean squared error, as
    Keras' compile(loss='mse') reduces each output before summing them)."""
    if loss == "sum":
        return {block: 1.0 for block in arch.outputs}
    cells = layout.sequences * layout.steps * layout.substeps
    return {block: 1.0 / (cells * arch.output_size(block)) for block in arch.outputs}


def stack_population(networks: list[dict[str, np.ndarray]], dtype: torch.dtype) -> dict[str, torch.Tensor]:
    """Stack per-network weights into population tensors [P, ...]."""
    return {name: torch.tensor(np.stack([n[name] for n in networks]), dtype=dtype) for name in networks[0]}


@dataclass
class Batch:
    """Inputs and targets of S sequences for each of P networks, as tensors."""

    trigger: torch.Tensor  # [S]
    visual: torch.Tensor  # [P, S, L]
    gesture: torch.Tensor  # [P, S, T, 3]: gesture target values (also the external gesture input)
    numbers: torch.Tensor  # [S, T, units] number targets (same for every network)
    loop_start: torch.Tensor  # [3]: the looped input at t = 0 (the trigger-off gesture)

    @property
    def steps(self) -> int:
        return self.gesture.shape[2]


def leaky(h: torch.Tensor, activated: torch.Tensor, tau: float) -> torch.Tensor:
    """The next hidden state of leaky-integrator units, the Euler form of a continuous-time RNN:
    (1 - 1/tau) h_{t-1} + (1/tau) f(z_t); at tau = 1 the discrete-time unit's f(z_t) itself."""
    return activated if tau == 1 else (1 - 1 / tau) * h + (1 / tau) * activated


def forward(params: dict[str, torch.Tensor], arch: Architecture, batch: Batch,
            keep_hidden: bool = False) -> dict[str, torch.Tensor]:
    """Run every network of the population over the batch: output block -> [P, S, T, units]; with
    keep_hidden, also "hidden" -> [P, S, T, hidden], the hidden state after each step."""
    act = ACTIVATIONS[arch.activation]
    rows = arch.input_rows()
    W = params["input"]
    P, S, T = batch.gesture.shape[0], batch.gesture.shape[1], batch.steps
    # Trigger and visual are constant over a sequence: project them once, not once per step.
    drive = params["hidden_bias"][:, None, :].expand(P, S, arch.hidden)
    if "trigger" in rows:
        drive = drive + batch.trigger[None, :, None] * W[:, rows["trigger"]]
    if "visual" in rows:
        drive = drive + torch.bmm(batch.visual, W[:, rows["visual"]])
    drive = drive[:, :, None, :]
    if "gesture" in rows:  # external gesture: all steps in one product
        drive = drive + torch.bmm(batch.gesture.reshape(P, S * T, -1), W[:, rows["gesture"]]).reshape(
            P, S, T, -1
        )
    else:
        drive = drive.expand(P, S, T, arch.hidden)
    h = torch.zeros(P, S, arch.hidden, dtype=W.dtype)
    looped = batch.loop_start.expand(P, S, GESTURE_DIMS)
    hidden, gestures = [], []
    for t in range(T):
        pre = drive[:, :, t] + torch.bmm(h, params["context"])
        if arch.loop:
            pre = pre + torch.bmm(looped, W[:, rows["loop"]])
        h = leaky(h, act(pre), arch.tau)
        hidden.append(h)
        if arch.loop:
            y = torch.baddbmm(params["gestures_bias"][:, None, :], h, params["gestures"])
            gestures.append(y)
            fed = y.detach() if arch.loop_stops_gradient else y
            looped = fed if arch.loop_feed == "output" else batch.gesture[:, :, t]
    states = torch.stack(hidden, dim=2)  # [P, S, T, H]
    out = {"hidden": states} if keep_hidden else {}
    flat = states.reshape(P, S * T, arch.hidden)
    if "numbers" in arch.outputs:
        out["numbers"] = torch.sigmoid(
            torch.baddbmm(params["numbers_bias"][:, None, :], flat, params["numbers"])
        ).reshape(P, S, T, -1)
    if "gestures" in arch.outputs:
        if arch.loop:
            out["gestures"] = torch.stack(gestures, dim=2)
        else:
            out["gestures"] = torch.baddbmm(
                params["gestures_bias"][:, None, :], flat, params["gestures"]
            ).reshape(P, S, T, -1)
    return out


def sse(outputs: dict[str, torch.Tensor], batch: Batch) -> dict[str, torch.Tensor]:
    """Sum of squared errors per network and output block: block -> [P]."""
    losses = {}
    if "numbers" in outputs:
        losses["numbers"] = ((outputs["numbers"] - batch.numbers) ** 2).sum(dim=(1, 2, 3))
    if "gestures" in outputs:
        losses["gestures"] = ((outputs["gestures"] - batch.gesture) ** 2).sum(dim=(1, 2, 3))
    return losses


def weighted(parts: dict[str, torch.Tensor], weights: dict[str, float]) -> torch.Tensor:
    """The loss trained on: each block's part (sse) times its weight (loss_weights), summed. A weight of 1 is
    not multiplied in, so the sum of squared errors is computed exactly as without weights."""
    return sum(part if weights[block] == 1 else weights[block] * part for block, part in parts.items())


class ReferenceNetwork(torch.nn.Module):
    """One network written the plain way: its own parameters, a Python loop over time, autograd.

    It is the yardstick the population trainer is checked and benchmarked against.
    """

    def __init__(self, arch: Architecture, weights: dict[str, np.ndarray], dtype=torch.float32):
        super().__init__()
        self.arch = arch
        self.weights = torch.nn.ParameterDict(
            {k: torch.nn.Parameter(torch.tensor(v, dtype=dtype)) for k, v in weights.items()}
        )

    def forward(self, trigger, visual, gesture, loop_start):
        """trigger [S], visual [S, L], gesture [S, T, 3] -> block -> [S, T, units]."""
        w, arch = self.weights, self.arch
        act = ACTIVATIONS[arch.activation]
        S, T = gesture.shape[0], gesture.shape[1]
        h = torch.zeros(S, arch.hidden, dtype=w["input"].dtype)
        looped = loop_start.expand(S, GESTURE_DIMS)
        numbers, gestures = [], []
        for t in range(T):
            parts = {"trigger": trigger[:, None], "visual": visual, "gesture": gesture[:, t], "loop": looped}
            x = torch.cat([parts[b] for b in arch.block_sizes()], dim=1)
            h = leaky(h, act(x @ w["input"] + h @ w["context"] + w["hidden_bias"]), arch.tau)
            if "numbers" in arch.outputs:
                numbers.append(torch.sigmoid(h @ w["numbers"] + w["numbers_bias"]))
            if "gestures" in arch.outputs:
                y = h @ w["gestures"] + w["gestures_bias"]
                gestures.append(y)
                fed = y.detach() if arch.loop_stops_gradient else y
                looped = fed if arch.loop_feed == "output" else gesture[:, t]
        out = {}
        if numbers:
            out["numbers"] = torch.stack(numbers, dim=1)
        if gestures:
            out["gestures"] = torch.stack(gestures, dim=1)
        return out


def make_batch(
    sub: SubEpochs, layout: Layout, table: GestureTable, dtype: torch.dtype, repeat: int = 1
) -> Batch:
    """Tensors for P networks from stacked sub-epochs [P, S', ...] (S' = repeat x the layout's S); with
    layout.substeps k, every step held for k network steps (inputs and targets repeated: T x k steps)."""
    prototypes = torch.tensor(table.prototypes, dtype=dtype)
    return Batch(
        trigger=torch.tensor(np.tile(layout.trigger, repeat), dtype=dtype),
        visual=torch.as_tensor(sub.visual, dtype=dtype),
        gesture=prototypes[torch.as_tensor(layout.held(sub.gesture_index, axis=-1))],
        numbers=torch.tensor(np.tile(layout.held(layout.number_targets(), axis=-2), (repeat, 1, 1)), dtype=dtype),
        loop_start=prototypes[table.loop_start_index(layout.gesture_pad, layout.loop_start)],
    )
