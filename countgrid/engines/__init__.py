"""The engines that train a population (train.engine), behind one interface.

An engine trains a population's stacked parameters in place, one chunk of sub-epochs at a time:

    engine = engine_class(name)(params, arch, lr=..., betas=..., eps=..., eps_hat=..., loss_weights=...)
    chunk = engine.lay_out(drawn, layout, table, dtype)  # each network's sub-epochs, as this engine reads them
    losses = engine.train_chunk(chunk, count)            # [count, P, 2]: per sub-epoch, SSE of numbers, gestures
    exp_avg, exp_avg_sq = engine.moments()               # Adam's state by parameter name (to stop and resume)
    engine.set_moments(done, exp_avg, exp_avg_sq)

and `engine.core` names the recurrent core of its forward pass (evaluation runs the same arithmetic).
- compiled: the hand-written pass with its recurrent core compiled (engines/core.cpp), float32, fastest;
- backprop: the same pass all in torch (float32 or float64);
- autograd: model.network.forward and torch.autograd, the check on both.
What they share (the loss's parts, Adam) is countgrid.engines.base, which they import; this module looks them
up by name (engine_class, recurrent_core) and none of them imports it.
"""

from __future__ import annotations

# The implementations import countgrid.engines.base, never this module: it looks them up by name.
from countgrid.engines.base import LOSS_PARTS, TorchAdam, adam_eps, set_torch_moments  # noqa: F401

ENGINES = ("compiled", "backprop", "autograd")
# The recurrent cores an engine's forward pass runs (its `core`), looked up by recurrent_core.
CORES = ("torch", "compiled")


def engine_class(name: str):
    """The class of engine `name` (one of ENGINES)."""
    if name == "compiled":
        from countgrid.engines.compiled import CompiledEngine

        return CompiledEngine
    if name == "backprop":
        from countgrid.engines.backprop import BackpropEngine

        return BackpropEngine
    from countgrid.engines.autograd import AutogradEngine

    return AutogradEngine


def recurrent_core(name: str):
    """The recurrent core `name` (an engine's `core`: "torch" or "compiled"), a function with the signature
    of backprop.torch_core, for a Pass to run."""
    if name == "compiled":
        from countgrid.engines.compiled import core

        return core
    from countgrid.engines.backprop import torch_core

    return torch_core
