"""A hand-written forward and backward pass of the population network (the fast trainers' engine).

It computes what model.network.forward + autograd compute (tests check both against each other and against
the plain reference trainer), arranged for small matrices on few cores:
- inputs constant over a sequence (trigger, visual, bias) are projected once per sequence, the
  time-varying ones (gesture input, teacher-forced loop) for all steps at once, and their gradients
  come from the deltas in products over all steps;
- the Jordan loop fed by the network's own (linear) gesture output folds into the recurrence:
  h_t = f(drive_t + h_{t-1} W_hh + y_{t-1} W_loop) with y_{t-1} = h_{t-1} W_g + b_g is
  h_t = f(drive_t + b_g W_loop + h_{t-1} (W_hh + W_g W_loop)): one product per step; its gradients
  are unfolded afterwards;
- the recurrent core (fold, drive, recurrence, outputs, losses, deltas, gradients, unfold) is
  `torch_core` below or the same in compiled code (countgrid.engines.compiled, train.engine=compiled: one call
  per sub-epoch).
Tensors are network-major, [P, T, S, units], so that products over all steps are single bmm calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from countgrid.engines.base import LOSS_PARTS, TorchAdam
from countgrid.model.data import GESTURE_DIMS, GestureTable, Layout, SubEpochs
from countgrid.model.network import Architecture, Batch, leaky


@dataclass
class Inputs:
    """A batch as the core reads it: constant [P, S, Ic] (trigger, visual), varying [P, T, S, Iv] (gesture
    input, teacher-forced loop), number targets [T, S, units], gesture targets [P, T, S, 3]. A chunk of
    sub-epochs has a second dimension [P, C, ...], and inputs[c] is sub-epoch c (each network's part of it
    contiguous, as the compiled core needs)."""

    constant: torch.Tensor | None
    varying: torch.Tensor | None
    number_targets: torch.Tensor | None
    gesture_targets: torch.Tensor | None
    loop_start: torch.Tensor

    @classmethod
    def of(cls, arch: Architecture, batch: Batch) -> Inputs:
        """The inputs of one batch (model.network.forward's layout)."""
        gesture = batch.gesture.transpose(1, 2)  # [P, T, S, 3]
        trigger = batch.trigger[None, :, None].expand(*batch.visual.shape[:-1], 1)
        return cls._assemble(arch, trigger, batch.visual, gesture, batch.numbers.transpose(0, 1), batch.loop_start)

    @classmethod
    def of_sub_epochs(cls, arch: Architecture, parts: list[SubEpochs], layout: Layout, table: GestureTable,
                      dtype: torch.dtype) -> Inputs:
        """A chunk: each network's sub-epochs [C, ...], laid out [P, C, ...] in one pass (what
        model.network.forward would read, by make_batch, without the sequence-major copies on the way)."""
        np_dtype = np.float32 if dtype == torch.float32 else np.float64
        prototypes = table.prototypes.astype(np_dtype)
        parts = [SubEpochs(p.visual, layout.held(p.gesture_index, axis=-1)) for p in parts]  # as make_batch
        C, S, T = parts[0].gesture_index.shape
        gesture = np.empty((len(parts), C, T, S, prototypes.shape[1]), np_dtype)
        visual = np.empty((len(parts), *parts[0].visual.shape), np_dtype)
        for p, part in enumerate(parts):  # written in place: no stacked copy
            # np.take gathers the gesture values 4x faster than torch indexing here
            np.take(prototypes, np.swapaxes(part.gesture_index, -1, -2), axis=0, out=gesture[p])
            visual[p] = part.visual
        trigger = torch.tensor(layout.trigger, dtype=dtype)[:, None].expand(*visual.shape[:-1], 1)
        numbers = layout.held(layout.number_targets(), axis=-2)
        return cls._assemble(arch, trigger, torch.from_numpy(visual), torch.from_numpy(gesture),
                             torch.tensor(np.swapaxes(numbers, 0, 1), dtype=dtype),
                             torch.from_numpy(prototypes[table.loop_start_index(layout.gesture_pad,
                                                                                layout.loop_start)]))

    @classmethod
    def _assemble(cls, arch, trigger, visual, gesture, number_targets, loop_start) -> Inputs:
        """trigger [..., S, 1], visual [..., S, L], gesture [..., T, S, 3], number targets [T, S, units]."""
        rows = arch.input_rows()
        constant = [x for b, x in (("trigger", trigger), ("visual", visual)) if b in rows]
        varying = [gesture] if "gesture" in rows else []
        if arch.loop and arch.loop_feed == "target":
            start = loop_start.expand(*gesture.shape[:-3], 1, *gesture.shape[-2:])
            varying.append(torch.cat([start, gesture[..., :-1, :, :]], dim=-3))
        return cls(
            torch.cat(constant, dim=-1) if constant else None,
            (torch.cat(varying, dim=-1) if len(varying) > 1 else varying[0].contiguous()) if varying else None,
            number_targets.contiguous() if "numbers" in arch.outputs else None,
            gesture.contiguous() if "gestures" in arch.outputs else None,
            loop_start,
        )

    @property
    def networks(self) -> int:
        """P, the population's size (the number targets are shared, so not from them)."""
        return next(t for t in (self.constant, self.varying, self.gesture_targets) if t is not None).shape[0]

    def __getitem__(self, c: int) -> Inputs:
        def pick(t):
            return None if t is None else t[:, c]

        return Inputs(pick(self.constant), pick(self.varying), self.number_targets, pick(self.gesture_targets),
                      self.loop_start)

    def tensors(self, folded: bool) -> dict[str, torch.Tensor | None]:
        """What the core reads; the loop's start only when the core folds the loop."""
        return {"constant": self.constant, "varying": self.varying, "number_targets": self.number_targets,
                "gesture_targets": self.gesture_targets, **({"loop_start": self.loop_start} if folded else {})}


def torch_core(sizes: dict, inputs: dict, params: dict, backward: bool) -> dict:
    """The recurrent core in torch; compiled.core computes the same (see core.cpp for the contract)."""
    P, T, S, H, Ic, Iv, Kn = (sizes[k] for k in ("P", "T", "S", "H", "Ic", "Iv", "Kn"))
    loop = slice(sizes["loop_row"], sizes["loop_row"] + sizes["Kg"]) if sizes["loop_row"] >= 0 else None
    elman = params["recurrent"]  # R itself: what the gradient goes back through when the loop stops it
    if loop is not None:
        folded = fold_loop(params, loop, inputs["loop_start"])
        params = {**params, **folded}
    act = torch.sigmoid if sizes["activation"] == "sigmoid" else torch.tanh
    W_in, constant, varying = params["input"], inputs["constant"], inputs["varying"]
    recurrent = params["recurrent"]
    tau = sizes.get("tau", 1.0)
    states, acts = recur(input_drive(sizes, inputs, params), recurrent, act, tau)
    blocks = [b for b in ("numbers", "gestures") if params.get(b) is not None]
    weights = torch.cat([params[b] for b in blocks], dim=2)
    bias = torch.cat([params[f"{b}_bias"] for b in blocks], dim=1)
    raw = torch.baddbmm(bias[:, None], states.view(P, T * S, H), weights).view(P, T, S, -1)
    outputs = torch.cat([torch.sigmoid(raw[..., :Kn]), raw[..., Kn:]], dim=-1)
    if not backward:  # a forward call returns the outputs; a backward one the losses and gradients
        return {"outputs": outputs}
    result, dz = output_deltas(sizes, inputs, outputs)
    slope = acts - acts * acts if sizes["activation"] == "sigmoid" else 1 - acts * acts
    from_outputs = torch.bmm(dz.view(P, T * S, -1), weights.transpose(1, 2)).view(P, T, S, H)
    through = elman if sizes.get("loop_stopped") else recurrent  # model.loop_gradient=stopped: R^T, not M^T
    delta = recur_back(from_outputs, slope, through.transpose(1, 2).contiguous(), tau)
    result["recurrent"] = torch.bmm(states[:, :-1].reshape(P, -1, H).transpose(1, 2), delta[:, 1:].reshape(P, -1, H))
    d_weights = torch.bmm(states.view(P, T * S, H).transpose(1, 2), dz.view(P, T * S, -1))
    d_bias = dz.sum(dim=(1, 2))
    if Kn:
        result["numbers"], result["numbers_bias"] = d_weights[..., :Kn], d_bias[:, :Kn]
    if sizes["Kg"]:
        result["gestures"], result["gestures_bias"] = d_weights[..., Kn:], d_bias[:, Kn:]
    per_sequence = delta.sum(dim=1)  # the constant inputs feed every step
    d_input = torch.zeros_like(W_in)
    if Ic:
        d_input[:, :Ic] = torch.bmm(constant.transpose(1, 2), per_sequence)
    if Iv:
        d_input[:, Ic : Ic + Iv] = torch.bmm(varying.reshape(P, T * S, Iv).transpose(1, 2), delta.view(P, T * S, H))
    result["input"] = d_input
    result["hidden_bias"] = per_sequence.sum(dim=1)
    if loop is not None:
        result["gestures"] = result["gestures"].contiguous()
        unfold_loop(params, loop, inputs["loop_start"], delta[:, 0].sum(dim=1), delta[:, 1:].sum(dim=(1, 2)),
                    result, through=not sizes.get("loop_stopped"))
    return result


def output_deltas(sizes: dict, inputs: dict, outputs: torch.Tensor) -> tuple[dict, torch.Tensor]:
    """{"loss": each block's sum of squared errors [P, 2]} and dz [P, T, S, units], the gradient of the loss
    trained on with respect to the output units' pre-activations (each block's weighted by its loss weight)."""
    P, T, S, Kn = (sizes[k] for k in ("P", "T", "S", "Kn"))
    targets = []
    if Kn:
        targets.append(inputs["number_targets"].expand(P, T, S, Kn))
    if sizes["Kg"]:
        targets.append(inputs["gesture_targets"])
    err = outputs - torch.cat(targets, dim=-1)
    loss = torch.stack([(err[..., :Kn] ** 2).sum(dim=(1, 2, 3)), (err[..., Kn:] ** 2).sum(dim=(1, 2, 3))], 1)
    dz = 2 * err
    for part, name in ((slice(None, Kn), "scale_numbers"), (slice(Kn, None), "scale_gestures")):
        # train.loss=mean: each block's mean squared error (a factor of 1 is not multiplied in)
        if (scale := sizes.get(name, 1.0)) != 1:
            dz[..., part] *= scale
    dz[..., :Kn] *= outputs[..., :Kn] * (1 - outputs[..., :Kn])
    return {"loss": loss}, dz


def input_drive(sizes: dict, inputs: dict, params: dict) -> torch.Tensor:
    """What the inputs (and the folded gesture loop) add to each hidden unit at each step: [P, T, S, H]."""
    P, T, S, H, Ic, Iv = (sizes[k] for k in ("P", "T", "S", "H", "Ic", "Iv"))
    W_in, constant, varying = params["input"], inputs["constant"], inputs["varying"]
    base = params["hidden_bias"][:, None, :]
    if Ic:
        base = torch.baddbmm(base, constant, W_in[:, :Ic])
    drive = base[:, None].expand(P, T, S, H)
    if Iv:
        drive = drive + torch.bmm(varying.reshape(P, T * S, Iv), W_in[:, Ic : Ic + Iv]).view(P, T, S, H)
    if params.get("first") is not None:
        drive = drive.clone()
        drive[:, 0] += params["first"][:, None]
        drive[:, 1:] += params["later"][:, None, None]
    return drive


def recur(drive: torch.Tensor, recurrent: torch.Tensor, act, tau: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The hidden states h [P, T, S, H] from the drive (all but the recurrent term) and the activations
    f(z_t) they are made of (the same tensor for discrete-time units, tau = 1). Leaky units:
    h_t = (1 - 1/tau) h_{t-1} + (1/tau) f(z_t), h_{-1} = 0, in model.network.forward's order of operations."""
    T = drive.shape[1]
    states = torch.empty(drive.shape, dtype=drive.dtype)
    if tau == 1:
        states[:, 0] = act(drive[:, 0])
        for t in range(1, T):
            states[:, t] = act(torch.baddbmm(drive[:, t], states[:, t - 1], recurrent))
        return states, states
    acts = torch.empty_like(states)
    acts[:, 0] = act(drive[:, 0])
    states[:, 0] = leaky(torch.zeros_like(acts[:, 0]), acts[:, 0], tau)
    for t in range(1, T):
        acts[:, t] = act(torch.baddbmm(drive[:, t], states[:, t - 1], recurrent))
        states[:, t] = leaky(states[:, t - 1], acts[:, t], tau)
    return states, acts


def recur_back(from_outputs: torch.Tensor, slope: torch.Tensor, back: torch.Tensor, tau: float) -> torch.Tensor:
    """dL/dz_t [P, T, S, H], the pre-activations' gradients, back through time from the outputs' share of
    dL/dh_t (back = R^T). Leaky units: dL/dh_t = its outputs' + (1 - 1/tau) dL/dh_{t+1} + dL/dz_{t+1} R^T
    and dL/dz_t = dL/dh_t f'(z_t) / tau."""
    T = from_outputs.shape[1]
    delta = torch.empty_like(from_outputs)
    if tau == 1:
        d = from_outputs[:, T - 1] * slope[:, T - 1]
        delta[:, T - 1] = d
        for t in range(T - 2, -1, -1):
            d = torch.baddbmm(from_outputs[:, t], d, back) * slope[:, t]
            delta[:, t] = d
        return delta
    keep, take = 1 - 1 / tau, 1 / tau
    dh = from_outputs[:, T - 1]
    d = dh * slope[:, T - 1] * take
    delta[:, T - 1] = d
    for t in range(T - 2, -1, -1):
        dh = torch.baddbmm(from_outputs[:, t], d, back) + keep * dh
        d = dh * slope[:, t] * take
        delta[:, t] = d
    return delta


def run_core(core, *args) -> dict:
    """core: a callable with torch_core's signature (countgrid.engines.recurrent_core's, or a reusing
    compiled.Core); None for torch_core."""
    return (core or torch_core)(*args)


class Pass:
    """One batch through the population: `outputs()` forward only, `backward()` losses and gradients."""

    def __init__(self, params: dict[str, torch.Tensor], arch: Architecture, inputs: Inputs | Batch,
                 core=None, loss_weights: dict[str, float] | None = None):
        self.params, self.arch, self.core = params, arch, core
        weights = loss_weights or {}
        self.inputs = inputs if isinstance(inputs, Inputs) else Inputs.of(arch, inputs)
        rows = arch.input_rows()
        self.folded = arch.loop and arch.loop_feed == "output"
        varying = self.inputs.varying
        targets = self.inputs.gesture_targets
        T, S = targets.shape[1:3] if targets is not None else self.inputs.number_targets.shape[:2]
        self.sizes = {
            "P": self.inputs.networks, "T": T, "S": S, "H": arch.hidden,
            "Ic": sum(rows[b].stop - rows[b].start for b in ("trigger", "visual") if b in rows),
            "Iv": 0 if varying is None else varying.shape[-1],
            "Kn": arch.output_size("numbers") if "numbers" in arch.outputs else 0,
            "Kg": GESTURE_DIMS if "gestures" in arch.outputs else 0,
            "activation": arch.activation,
            "loop_row": rows["loop"].start if self.folded else -1,
            "tau": arch.tau,
            "loop_stopped": int(self.folded and arch.loop_stops_gradient),
            # each block's factor on its squared errors (train.loss); the losses returned stay the sums
            "scale_numbers": float(weights.get("numbers", 1.0)), "scale_gestures": float(weights.get("gestures", 1.0)),
        }
        core_params = {"input": params["input"], "hidden_bias": params["hidden_bias"],
                       "recurrent": params["context"]}
        for b in ("numbers", "gestures"):
            if b in arch.outputs:
                core_params[b], core_params[f"{b}_bias"] = params[b], params[f"{b}_bias"]
        self.core_params = core_params

    def _run(self, backward: bool) -> dict:
        return run_core(self.core, self.sizes, self.inputs.tensors(self.folded), self.core_params, backward)

    def outputs(self) -> dict[str, torch.Tensor]:
        """Outputs per block as [P, S, T, units] (the layout of model.network.forward)."""
        outputs, col, out = self._run(backward=False)["outputs"], 0, {}
        for b in ("numbers", "gestures"):
            if b in self.arch.outputs:
                width = self.arch.output_size(b)
                out[b] = outputs[..., col : col + width].transpose(1, 2)
                col += width
        return out

    def backward(self) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """SSE losses per network and output block, and for every parameter the gradient of their sum, each
        block's weighted by its loss weight."""
        params, arch = self.params, self.arch
        core = self._run(backward=True)
        losses = {b: core["loss"][:, i] for i, b in enumerate(("numbers", "gestures")) if b in arch.outputs}
        grads = {name: core[name].contiguous() for name in params if name in core and name != "context"}
        grads["context"] = core["recurrent"]
        return losses, grads


def fold_loop(params: dict, loop: slice, loop_start: torch.Tensor) -> dict:
    """The output-fed loop (input rows `loop`) folded into the recurrence: recurrent W_hh + W_g W_loop,
    and the loop's drive at t = 0 (loop_start W_loop) and after (b_g W_loop)."""
    W_loop = params["input"][:, loop]
    return {"recurrent": torch.baddbmm(params["recurrent"], params["gestures"], W_loop),
            "first": (loop_start @ W_loop).contiguous(),
            "later": torch.bmm(params["gestures_bias"][:, None, :], W_loop)[:, 0]}


def unfold_loop(params: dict, loop: slice, loop_start: torch.Tensor, first: torch.Tensor, later: torch.Tensor,
                grads: dict, through: bool = True) -> None:
    """Undo the fold in the gradients, in place: M = W_hh + W_g W_loop (grads["recurrent"] is dL/dM,
    which is dL/dW_hh), and b_g W_loop feeds every step after the first (first, later: the sums of the
    deltas at t = 0 and over t >= 1). Without `through` (model.loop_gradient=stopped) the gesture weights get
    no gradient by way of the loop, and W_loop that of an input: the looped outputs times the deltas."""
    W_loop = params["input"][:, loop]
    d_recurrent = grads["recurrent"]
    if through:
        grads["gestures"].baddbmm_(d_recurrent, W_loop.transpose(1, 2))
        grads["gestures_bias"].add_(torch.bmm(W_loop, later[:, :, None])[..., 0])
    grads["input"][:, loop] = (
        torch.bmm(params["gestures"].transpose(1, 2), d_recurrent)
        + params["gestures_bias"][:, :, None] * later[:, None, :]
        + loop_start[None, :, None] * first[:, None, :]
    )


class BackpropEngine(TorchAdam):
    """train.engine=backprop: a Pass with the torch core per sub-epoch, torch's Adam."""

    core = "torch"

    def __init__(self, params: dict[str, torch.Tensor], arch: Architecture, lr: float, betas, eps: float,
                 eps_hat: bool = False, loss_weights: dict[str, float] | None = None):
        super().__init__(params, lr, betas, eps, eps_hat)
        self.arch, self.loss_weights = arch, loss_weights

    def lay_out(self, drawn: list[SubEpochs], layout: Layout, table: GestureTable, dtype: torch.dtype) -> Inputs:
        return Inputs.of_sub_epochs(self.arch, drawn, layout, table, dtype)

    def train_chunk(self, inputs: Inputs, count: int) -> torch.Tensor:
        losses = torch.zeros(count, inputs.networks, len(LOSS_PARTS), dtype=torch.float64)
        for c in range(count):
            with torch.no_grad():
                parts, grads = Pass(self.params, self.arch, inputs[c], torch_core, self.loss_weights).backward()
            for name, p in self.params.items():
                p.grad = grads[name]
            self.step()
            for i, name in enumerate(LOSS_PARTS):
                if name in parts:
                    losses[c, :, i] = parts[name]
        return losses
