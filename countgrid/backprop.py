"""A hand-written forward and backward pass of the population network (the fast trainer's engine).

It computes what model.forward + autograd compute (tests check both against each other and against
the plain reference trainer), arranged for small matrices on few cores, where every extra kernel
call and every pass over a large temporary costs more than the arithmetic:
- inputs constant over a sequence (trigger, visual, biases) are projected once per sequence;
- the Jordan loop fed by the network's own (linear) gesture output folds into the recurrence:
  h_t = f(drive_t + h_{t-1} W_hh + y_{t-1} W_loop) with y_{t-1} = h_{t-1} W_g + b_g is
  h_t = f(drive_t + b_g W_loop + h_{t-1} (W_hh + W_g W_loop)): one product per step;
- both output blocks are one matrix [W_numbers | W_gestures], so the backward step is one product
  [dz_t | delta_{t+1}] @ [W_out | M]^T, and the gradient of [W_out | M] is the sum over steps of
  h_t^T [dz_t | delta_{t+1}], accumulated in the same loop;
- states are time-major ([T, P, S, H]) so that every step reads and writes contiguous slices.
"""

from __future__ import annotations

import torch

from countgrid.data import GESTURE_DIMS, NUMBER_WORDS
from countgrid.model import Architecture, Batch


class Pass:
    """One forward pass over a batch, keeping what the backward pass needs."""

    def __init__(self, params: dict[str, torch.Tensor], arch: Architecture, batch: Batch):
        self.params, self.arch, self.batch = params, arch, batch
        W = params["input"]
        rows = arch.input_rows()
        P, S, T, H = batch.gesture.shape[0], batch.gesture.shape[1], batch.steps, arch.hidden
        self.shape = (T, P, S, H)
        self.gesture_tm = batch.gesture.permute(2, 0, 1, 3).contiguous()  # [T, P, S, 3]
        base = params["hidden_bias"][:, None, :]
        if "trigger" in rows:
            base = base + batch.trigger[None, :, None] * W[:, rows["trigger"]]
        if "visual" in rows:
            base = base + torch.bmm(batch.visual, W[:, rows["visual"]])
        base = base.expand(P, S, H).contiguous()
        recurrent = params["context"]
        first, later = base, base  # the drive at t = 0 and at t >= 1 before time-varying inputs
        # Time-varying inputs: the external gesture, and the previous target when the loop is teacher-forced.
        varying, varying_rows = [], []
        if "gesture" in rows:
            varying.append(self.gesture_tm)
            varying_rows.append(rows["gesture"])
        if arch.loop:
            W_loop = W[:, rows["loop"]]
            start = batch.loop_start.expand(P, 1, S, GESTURE_DIMS)
            if arch.loop_feed == "output":
                recurrent = torch.baddbmm(recurrent, params["gestures"], W_loop)
                first = base + (batch.loop_start @ W_loop)[:, None, :]
                later = base + torch.bmm(params["gestures_bias"][:, None, :], W_loop)
            else:
                varying.append(torch.cat([start.transpose(0, 1), self.gesture_tm[:-1]], dim=0))
                varying_rows.append(rows["loop"])
        self.varying = torch.cat(varying, dim=-1) if varying else None  # [T, P, S, k]
        self.varying_weight = torch.cat([W[:, r] for r in varying_rows], dim=1) if varying else None
        self.recurrent = recurrent
        self.blocks = [b for b in ("numbers", "gestures") if b in arch.outputs]
        self.W_out = torch.cat([params[b] for b in self.blocks], dim=2)  # [P, H, K]
        b_out = torch.cat([params[f"{b}_bias"] for b in self.blocks], dim=1)[:, None, :]
        K = self.W_out.shape[2]
        self.states = torch.empty(T, P, S, H, dtype=W.dtype)
        self.raw = torch.empty(T, P, S, K, dtype=W.dtype)  # output pre-activations (gestures: the outputs)
        act = torch.sigmoid_ if arch.activation == "sigmoid" else torch.tanh_
        for t in range(T):
            drive = first if t == 0 else later
            if self.varying is not None:
                drive = torch.baddbmm(drive, self.varying[t], self.varying_weight)
            if t == 0:
                self.states[0].copy_(drive)
            else:
                torch.baddbmm(drive, self.states[t - 1], recurrent, out=self.states[t])
            act(self.states[t])
            torch.baddbmm(b_out, self.states[t], self.W_out, out=self.raw[t])
        self.outputs = {}
        col = 0
        for b in self.blocks:
            width = NUMBER_WORDS if b == "numbers" else GESTURE_DIMS
            out = self.raw[..., col : col + width]
            self.outputs[b] = torch.sigmoid(out) if b == "numbers" else out
            col += width

    def sequence_major(self) -> dict[str, torch.Tensor]:
        """Outputs as [P, S, T, units], the layout of model.forward."""
        return {k: v.permute(1, 2, 0, 3) for k, v in self.outputs.items()}

    def backward(self) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """SSE losses per network and output block, and the gradient of their sum for every parameter."""
        params, arch, batch = self.params, self.arch, self.batch
        T, P, S, H = self.shape
        rows = arch.input_rows()
        K = self.W_out.shape[2]
        losses, grads = {}, {}
        # B[t] = [dz_t | delta_{t+1}]: the right-hand side of both the backward step and the gradients.
        B = torch.zeros(T, P, S, K + H, dtype=self.states.dtype)
        col = 0
        for b in self.blocks:
            out = self.outputs[b]
            if b == "numbers":
                err = out - batch.numbers.transpose(0, 1)[:, None]
                B[..., col : col + NUMBER_WORDS] = 2 * err * out * (1 - out)
                col += NUMBER_WORDS
            else:
                err = out - self.gesture_tm
                B[..., col : col + GESTURE_DIMS] = 2 * err
                col += GESTURE_DIMS
            losses[b] = (err * err).sum(dim=(0, 2, 3))
        back = torch.cat([self.W_out, self.recurrent], dim=2).transpose(1, 2)  # [P, K + H, H]
        sigmoid = arch.activation == "sigmoid"
        folded = arch.loop and arch.loop_feed == "output"  # only the folded loop needs `later`
        grad_cat = torch.zeros(P, H, K + H, dtype=B.dtype)  # sum_t h_t^T B[t] = [dW_out | dM]
        per_sequence = torch.zeros(P, S, H, dtype=B.dtype)  # sum_t delta_t
        later = torch.zeros(P, H, dtype=B.dtype)  # sum over t >= 1 and sequences of delta_t
        d_varying = None
        if self.varying is not None:
            d_varying = torch.zeros_like(self.varying_weight)
        for t in range(T - 1, -1, -1):
            h = self.states[t]
            grad_cat.baddbmm_(h.transpose(1, 2), B[t])
            delta = torch.bmm(B[t], back)
            slope = torch.addcmul(h, h, h, value=-1) if sigmoid else torch.addcmul(torch.ones_like(h), h, h,
                                                                                     value=-1)
            delta.mul_(slope)
            per_sequence.add_(delta)
            if self.varying is not None:
                d_varying.baddbmm_(self.varying[t].transpose(1, 2), delta)
            if t > 0:
                B[t - 1][..., K:] = delta
                if folded:
                    later.add_(delta.sum(1))
        first_delta = delta  # delta_0
        col = 0
        for b in self.blocks:
            width = NUMBER_WORDS if b == "numbers" else GESTURE_DIMS
            grads[b] = grad_cat[..., col : col + width].contiguous()
            grads[f"{b}_bias"] = B[..., col : col + width].sum(dim=(0, 2))
            col += width
        d_recurrent = grad_cat[..., K:].contiguous()
        grads["context"] = d_recurrent
        grads["hidden_bias"] = per_sequence.sum(1)
        d_input = torch.zeros_like(params["input"])
        if "trigger" in rows:
            d_input[:, rows["trigger"]] = batch.trigger[None, :] @ per_sequence
        if "visual" in rows:
            d_input[:, rows["visual"]] = torch.bmm(batch.visual.transpose(1, 2), per_sequence)
        if self.varying is not None:
            varying_names = [b for b in ("gesture", "loop") if b in rows and (b == "gesture" or
                                                                             arch.loop_feed == "target")]
            start = 0
            for name in varying_names:
                size = rows[name].stop - rows[name].start
                d_input[:, rows[name]] = d_varying[:, start : start + size]
                start += size
        if arch.loop and arch.loop_feed == "output":
            # Undo the fold: M = W_hh + W_g W_loop, and b_g W_loop feeds every step after the first.
            W_loop = params["input"][:, rows["loop"]]
            grads["gestures"] = grads["gestures"] + torch.bmm(d_recurrent, W_loop.transpose(1, 2))
            grads["gestures_bias"] = grads["gestures_bias"] + torch.bmm(W_loop, later[:, :, None])[..., 0]
            d_input[:, rows["loop"]] = (
                torch.bmm(params["gestures"].transpose(1, 2), d_recurrent)
                + params["gestures_bias"][:, :, None] * later[:, None, :]
                + batch.loop_start[None, :, None] * first_delta.sum(1)[:, None, :]
            )
        grads["input"] = d_input
        return losses, grads
