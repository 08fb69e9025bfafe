"""What every engine shares: the loss's parts and Adam (torch's, and the eps that makes TensorFlow's update).
The interface an engine implements is the package's docstring (countgrid.engines)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # torch is imported where it is used: config.validate reads ENGINES without it
    import torch

# Every engine has leaky-integrator units (model.tau) and runs steps of several substeps (train.substeps).
LOSS_PARTS = ("numbers", "gestures")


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
