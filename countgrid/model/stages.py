"""Pre-training stages and the weight transplant into a Stage 2 network (docs/model.md#study-2-tables-ii-and-iii).

A Stage 2 network's hidden layer is the stages' hidden layers side by side, in the declared order.
The transplant is one rule over blocks, whatever the stages: for each pre-trained stage, its input
block -> hidden weights, its hidden -> hidden (context) weights, its hidden -> output block weights
and their biases are copied into the stage's slice of hidden units. Everything else keeps the Stage 2
network's own Glorot draw over each whole matrix (zero for biases): the cross-weights between the
stages' units, inputs a stage did not have, and the Jordan loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from countgrid.model.network import Architecture


@dataclass(frozen=True)
class Segment:
    """One stage's share of a Stage 2 network: its architecture and its slice of the hidden units."""

    stage: str
    arch: Architecture
    hidden: slice


def segments(order: list[tuple[str, Architecture]]) -> list[Segment]:
    out, start = [], 0
    for stage, arch in order:
        out.append(Segment(stage, arch, slice(start, start + arch.hidden)))
        start += arch.hidden
    return out


def fits(stage: Architecture, cell: Architecture) -> str | None:
    """Why a stage's blocks cannot be transplanted into the cell's network, or None if they can."""
    missing_in = [b for b in stage.block_sizes() if b not in cell.block_sizes()]
    if missing_in:
        return f"the cell has no input block {', '.join(missing_in)}"
    missing_out = [b for b in stage.outputs if b not in cell.outputs]
    if missing_out:
        return f"the cell has no output block {', '.join(missing_out)}"
    if stage.locations != cell.locations:
        return "the stage and the cell have different numbers of locations"
    return None


def transplant(cell: Architecture, init: dict[str, np.ndarray],
               pretrained: list[tuple[Segment, dict[str, np.ndarray]]]) -> dict[str, np.ndarray]:
    """The Stage 2 network's initial weights: its own draw `init`, with the pre-trained blocks copied in."""
    weights = {k: v.copy() for k, v in init.items()}
    rows = cell.input_rows()
    for segment, stage in pretrained:
        h = segment.hidden
        for block, stage_rows in segment.arch.input_rows().items():
            weights["input"][rows[block], h] = stage["input"][stage_rows]
        weights["context"][h, h] = stage["context"]
        weights["hidden_bias"][h] = stage["hidden_bias"]
        for block in segment.arch.outputs:
            weights[block][h, :] = stage[block]
            weights[f"{block}_bias"] = stage[f"{block}_bias"].copy()
    return weights
