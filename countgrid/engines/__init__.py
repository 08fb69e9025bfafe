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
- autograd: model.forward and torch.autograd, the check on both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # torch is imported where it is used: config.validate reads ENGINES without it
    import torch

ENGINES = ("compiled", "backprop", "autograd")
# Every engine has leaky-integrator units (model.tau) and runs steps of several substeps (train.substeps).
LOSS_PARTS = ("numbers", "gestures")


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


def adam_eps(eps: float, beta2: float, step: int, hat: bool) -> float:
    """The eps torch's Adam (Algorithm 1: eps added to sqrt(v / (1 - beta2^step))) takes at step `step` (from
    1) to make TensorFlow's update, whose eps is "epsilon hat" (added to sqrt(v) itself: train.adam_eps_form):
    eps / sqrt(1 - beta2^step), which falls to eps as the bias correction fades; eps itself when not `hat`."""
    return eps / (1 - beta2**step) ** 0.5 if hat else eps


class TorchAdam:
    """torch's Adam over the stacked parameters (the torch engines), fused: one kernel for the whole
    update (half the time of foreach here), the same arithmetic. With eps_hat, TensorFlow's epsilon hat
    (adam_eps), set before every step."""

    def __init__(self, params: dict[str, torch.Tensor], lr: float, betas, eps: float, eps_hat: bool = False):
        import torch

        self.params, self.eps, self.beta2, self.eps_hat, self.steps = params, eps, betas[1], eps_hat, 0
        self.optimiser = torch.optim.Adam(list(params.values()), fused=True, lr=lr, betas=betas, eps=eps)

    def step(self) -> None:
        self.steps += 1
        if self.eps_hat:
            self.optimiser.param_groups[0]["eps"] = adam_eps(self.eps, self.beta2, self.steps, True)
        self.optimiser.step()

    def moments(self) -> tuple[dict, dict]:
        state = {name: self.optimiser.state[p] for name, p in self.params.items()}
        return ({n: s["exp_avg"].clone() for n, s in state.items()},
                {n: s["exp_avg_sq"].clone() for n, s in state.items()})

    def set_moments(self, done: int, exp_avg: dict, exp_avg_sq: dict) -> None:
        set_torch_moments(self.optimiser, self.params, done, exp_avg, exp_avg_sq)
        self.steps = done


def set_torch_moments(optimiser: torch.optim.Adam, params: dict[str, torch.Tensor], done: int, exp_avg: dict,
                      exp_avg_sq: dict) -> None:
    """A torch Adam's state as after `done` steps with these moments (also the reference trainer's)."""
    import torch

    for name, p in params.items():
        optimiser.state[p] = {"step": torch.tensor(float(done), dtype=torch.float32),
                              "exp_avg": exp_avg[name].clone(), "exp_avg_sq": exp_avg_sq[name].clone()}
