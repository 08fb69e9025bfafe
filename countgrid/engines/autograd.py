"""train.engine=autograd: model.network.forward and torch.autograd, the check on the hand-written engines."""

from __future__ import annotations

import torch

from countgrid.engines.base import LOSS_PARTS, TorchAdam
from countgrid.model.data import GestureTable, Layout, SubEpochs
from countgrid.model.network import Architecture, Batch, forward, make_batch, sse, weighted


class AutogradEngine(TorchAdam):
    core = "torch"  # evaluation's forward pass

    def __init__(self, params: dict[str, torch.Tensor], arch: Architecture, lr: float, betas, eps: float,
                 eps_hat: bool = False, loss_weights: dict[str, float] | None = None):
        for p in params.values():
            p.requires_grad_(True)
        super().__init__(params, lr, betas, eps, eps_hat)
        self.arch = arch
        self.loss_weights = loss_weights or {block: 1.0 for block in arch.outputs}

    @staticmethod
    def lay_out(drawn: list[SubEpochs], layout: Layout, table: GestureTable, dtype: torch.dtype) -> Batch:
        return make_batch(SubEpochs.stack(drawn, axis=1), layout, table, dtype)  # [C, P, ...]

    def train_chunk(self, chunk: Batch, count: int) -> torch.Tensor:
        losses = torch.empty(count, chunk.visual.shape[1], len(LOSS_PARTS), dtype=torch.float64)
        for c in range(count):
            batch = Batch(chunk.trigger, chunk.visual[c], chunk.gesture[c], chunk.numbers, chunk.loop_start)
            parts = sse(forward(self.params, self.arch, batch), batch)
            self.optimiser.zero_grad(set_to_none=True)
            weighted(parts, self.loss_weights).sum().backward()
            self.step()
            with torch.no_grad():
                for i, name in enumerate(LOSS_PARTS):
                    losses[c, :, i] = parts[name].detach() if name in parts else 0.0
        return losses
