"""The recurrent core compiled from core.cpp (train.engine=compiled), loaded with ctypes.

Why hand-written: at these sizes (22 x 68 @ 68 x 68 per network and step) a torch call costs as much
as its arithmetic, and a sub-epoch needs about a hundred of them (see countgrid.bench). One compiled
call per sub-epoch runs the whole recurrence, forward and backward, with the activations and slopes
applied inside the products. It is built once per machine with the C++ compiler that pip needs for
any source package (g++, or $CXX) and `-march=native`, into a cache keyed by the source, the flags
and the CPU, so a cluster of mixed nodes builds one library per kind of node.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

import torch

from countgrid.choices import MAX_OUTPUTS  # core.cpp's, checked by config.validate too
from countgrid.engines.backprop import Inputs, Pass
from countgrid.engines.base import LOSS_PARTS
from countgrid.model.data import GestureTable, Layout, SubEpochs
from countgrid.model.network import Architecture

# -fno-math-errno: sqrt need not set errno, so it vectorises (the results are the same)
FLAGS = ("-O3", "-march=native", "-fno-math-errno", "-std=c++17", "-shared", "-fPIC")
# GCC's tuning for some CPUs (AMD Zen's, which -march=native selects there) splits chains of multiply-adds
# into a multiply and an add, which round differently: an AVX2 build tuned for Zen 2 trained other
# networks than the same build tuned for an Intel CPU (tests). These turn that off; a build takes the
# first set its compiler accepts (GCC 12 knows the first two names, GCC 13 all three, other compilers none).
TUNING = (("-mtune-ctrl=^avoid_fma_chains,^avoid_fma256_chains,^avoid_fma512_chains",),
          ("-mtune-ctrl=^avoid_fma_chains,^avoid_fma256_chains",), ())
ACTIVATION_CODES = {"sigmoid": 0, "tanh": 1}


class CompileError(RuntimeError):
    """The core cannot be built here; the message says why and what to choose instead."""


def cache_dir() -> Path:
    root = os.environ.get("COUNTGRID_CACHE") or Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return Path(root) / "countgrid"


def _cpu() -> str:
    """What -march=native depends on: the CPU's model and feature flags."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        return "\n".join(sorted({ln for ln in lines if ln.startswith(("flags", "model name"))}))
    except OSError:
        return platform.processor() or platform.machine()


class Matrix(ctypes.Structure):
    _fields_ = [("data", ctypes.c_void_p), ("stride", ctypes.c_long)]


SIZES = ("P", "T", "S", "H", "Ic", "Iv", "Kn", "Kg", "activation", "backward", "loop_row")
INPUTS = ("constant", "varying", "number_targets", "gesture_targets", "loop_start")
SHARED = ("number_targets", "loop_start")  # the same for every network: a plain pointer, not a Matrix
PARAMETERS = ("input", "hidden_bias", "recurrent", "numbers", "numbers_bias", "gestures", "gestures_bias")


class Args(ctypes.Structure):
    """The C struct Args of core.cpp, field for field."""

    _fields_ = ([(n, ctypes.c_int) for n in SIZES]
                + [(n, ctypes.c_void_p if n in SHARED else Matrix) for n in INPUTS]
                + [(n, Matrix) for n in PARAMETERS] + [("outputs", ctypes.c_void_p), ("loss", ctypes.c_void_p)]
                + [(f"d_{n}", Matrix) for n in PARAMETERS]
                + [(n, ctypes.c_double) for n in ("tau", "scale_numbers", "scale_gestures")]
                + [("loop_stopped", ctypes.c_int)])


MOVING = ("constant", "varying", "gesture_targets")  # the inputs that change from sub-epoch to sub-epoch


class Training(ctypes.Structure):
    """The C struct Training of core.cpp: a chunk of sub-epochs, each a core call and an Adam step."""

    _fields_ = ([("count", ctypes.c_int)] + [(n, Matrix) for n in MOVING]
                + [(f"{n}_step", ctypes.c_long) for n in MOVING]
                + [("losses", ctypes.c_void_p), ("tensors", ctypes.c_int)]
                + [(n, ctypes.c_void_p) for n in ("params", "grads", "m", "v", "sizes")]
                + [(n, ctypes.c_double) for n in ("lr", "beta1", "beta2", "eps")] + [("steps_before", ctypes.c_long)]
                + [("eps_hat", ctypes.c_int)])


@functools.cache
def library() -> ctypes.CDLL:
    """Build (once per machine and source) and load the core; CompileError says what to do if it can't."""
    source = resources.files("countgrid.engines").joinpath("core.cpp").read_text()
    compiler = os.environ.get("CXX", "g++")
    key = hashlib.sha256("\n".join([source, compiler, *FLAGS, *map(str, TUNING), _cpu()]).encode()).hexdigest()[:16]
    target = cache_dir() / f"core-{key}.so"
    if not target.exists():
        if shutil.which(compiler) is None:
            raise CompileError(f"train.engine=compiled needs a C++ compiler ({compiler!r} not found; set CXX); "
                               "or choose train.engine=backprop (same arithmetic in torch, slower)")
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            src, built = Path(tmp) / "core.cpp", Path(tmp) / "core.so"
            src.write_text(source)
            for tuning in TUNING:
                run = subprocess.run([compiler, *FLAGS, *tuning, str(src), "-o", str(built)], capture_output=True,
                                     text=True)
                if run.returncode == 0 or "mtune-ctrl" not in run.stderr:
                    break
            if run.returncode != 0:
                raise CompileError(f"train.engine=compiled: building the core with {compiler} failed:\n"
                                   f"{run.stderr[-2000:]}\nor choose train.engine=backprop")
            # which tuning flags the compiler took is known only now: kept beside the library for build_info
            recipe = Path(tmp) / "core.json"
            recipe.write_text(json.dumps({"compiler": compiler, "flags": [*FLAGS, *tuning]}))
            os.replace(recipe, target.with_suffix(".json"))
            os.replace(built, target)  # atomic: workers building at once each install a whole library
    lib = ctypes.CDLL(str(target))
    lib.countgrid_core.restype = ctypes.c_int
    lib.countgrid_core.argtypes = [ctypes.POINTER(Args)]
    pointers = ctypes.POINTER(ctypes.c_void_p)
    lib.countgrid_adam_step.restype = None
    lib.countgrid_adam_step.argtypes = [ctypes.c_int, pointers, pointers, pointers, pointers,
                                        ctypes.POINTER(ctypes.c_long), *[ctypes.c_double] * 4, ctypes.c_long,
                                        ctypes.c_int]
    lib.countgrid_train.restype = ctypes.c_int
    lib.countgrid_train.argtypes = [ctypes.POINTER(Args), ctypes.POINTER(Training)]
    lib.countgrid_lanes.restype = ctypes.c_int
    lib.countgrid_isa.restype = lib.countgrid_compiler.restype = ctypes.c_char_p
    lib.path = target
    return lib


def build_info() -> dict:
    """How the loaded core was built: the compiler (command and version), the flags it took, the floats
    per vector of its layout and the instruction sets the build enabled (a run records it in run.json)."""
    lib = library()
    try:
        recipe = json.loads(lib.path.with_suffix(".json").read_text())
    except (OSError, ValueError):  # a library built and cached before its recipe was kept
        recipe = {"compiler": os.environ.get("CXX", "g++"), "flags": [*FLAGS, "(tuning flags not recorded)"]}
    return {"compiler": recipe["compiler"], "compiler_version": lib.countgrid_compiler().decode(),
            "flags": recipe["flags"], "lanes": int(lib.countgrid_lanes()),
            "isa": lib.countgrid_isa().decode().strip(), "library": lib.path.name}


def _matrix(t: torch.Tensor | None) -> Matrix:
    """A population tensor [P, ...]: network p's copy at data + p * stride."""
    return Matrix(None, 0) if t is None else Matrix(t.data_ptr(), t.stride(0))


class Core:
    """The recurrent core (the contract of backprop.torch_core), one compiled call per batch. With reuse
    (the training loop's way: it consumes the results before the next step), calls on batches of one
    shape return the same result tensors, overwritten; without, fresh ones."""

    def __init__(self, reuse: bool = False):
        self.reuse, self.key, self.args, self.results, self.pointers = reuse, None, None, None, {}

    @staticmethod
    def shapes(sizes: dict, params: dict) -> dict[str, tuple[int, ...]]:
        """What the core reads, by name: it trusts these shapes, so every call checks them first."""
        P, T, S, H, Ic, Iv, Kn, Kg = (sizes[k] for k in ("P", "T", "S", "H", "Ic", "Iv", "Kn", "Kg"))
        return {"constant": (P, S, Ic), "varying": (P, T, S, Iv), "number_targets": (T, S, Kn),
                "gesture_targets": (P, T, S, Kg), "loop_start": (Kg,), "input": (P, params["input"].shape[1], H),
                "hidden_bias": (P, H), "recurrent": (P, H, H), "numbers": (P, H, Kn), "numbers_bias": (P, Kn),
                "gestures": (P, H, Kg), "gestures_bias": (P, Kg)}

    def _allocate(self, sizes: dict, params: dict, backward: bool) -> None:
        P, T, S, H = (sizes[k] for k in "PTSH")
        self.expected = self.shapes(sizes, params)
        read = sizes["Ic"] + sizes["Iv"]
        rows = max(read, sizes["loop_row"] + sizes["Kg"])  # the loop's rows follow the inputs'
        if self.expected["input"][1] < rows or 0 <= sizes["loop_row"] < read:
            raise ValueError(f"input weights have {self.expected['input'][1]} rows; the inputs and the loop "
                             f"(from row {sizes['loop_row']}) need {rows}")
        self.args = args = Args(**{k: sizes[k] for k in SIZES if k not in ("activation", "backward")},
                                activation=ACTIVATION_CODES[sizes["activation"]], backward=int(backward),
                                tau=float(sizes.get("tau", 1.0)), scale_numbers=float(sizes.get("scale_numbers", 1.0)),
                                scale_gestures=float(sizes.get("scale_gestures", 1.0)),
                                loop_stopped=int(sizes.get("loop_stopped", 0)))
        self.results = results = {}
        if not backward:
            results["outputs"] = torch.empty(P, T, S, sizes["Kn"] + sizes["Kg"])
            args.outputs = results["outputs"].data_ptr()
        else:
            results["loss"] = torch.empty(P, 2)
            args.loss = results["loss"].data_ptr()
            for name in PARAMETERS:
                if params.get(name) is not None:
                    shape = params[name].shape
                    # the core writes the input rows it reads (constant, varying, a folded loop's)
                    grad = torch.zeros(shape) if name == "input" else torch.empty(shape)
                    results[name] = grad
                    setattr(args, f"d_{name}", _matrix(grad))

    def __call__(self, sizes: dict, inputs: dict, params: dict, backward: bool) -> dict:
        key = (tuple(sizes.values()), backward, tuple(n for n in PARAMETERS if params.get(n) is not None))
        if not self.reuse or key != self.key:
            self._allocate(sizes, params, backward)
            self.key, self.pointers = key, {}
        if sizes["loop_row"] >= 0 and inputs.get("loop_start") is None:
            raise ValueError("a folded loop needs loop_start, the loop's input at t = 0")
        if not 1 <= sizes.get("tau", 1.0) < float("inf"):  # config.validate refuses it first, naming the key
            raise ValueError(f"a time constant is a finite number >= 1, not {sizes['tau']}")
        keep = []  # contiguous copies, alive through the call
        for name, t in (*inputs.items(), *params.items()):
            if t is None:
                continue
            if t.dtype != torch.float32:
                raise TypeError("the compiled core computes in float32 (for float64: train.engine=backprop)")
            if t.shape != self.expected[name]:
                raise ValueError(f"{name}: shape {tuple(t.shape)}, the core expects {self.expected[name]}")
            # each network's part must be contiguous; a shared input (one address for all) must be whole
            if not (t.is_contiguous() or (name not in SHARED and t[0].is_contiguous())):
                keep.append(t := t.contiguous())
            where = (t.data_ptr(), t.stride(0))
            if self.pointers.get(name) != where:  # between steps, most tensors stay where they are
                setattr(self.args, name, where[0] if name in SHARED else Matrix(*where))
                self.pointers[name] = where
        return self.call()

    def call(self) -> dict:
        """The compiled call on what the arguments hold now."""
        return self._check(library().countgrid_core(ctypes.byref(self.args)))

    def train(self, chunk: dict, count: int, losses: torch.Tensor, adam: Adam, grads) -> None:
        """After a checked call on sub-epoch 0 of a chunk ([P, C, ...] tensors), Adam's step on it and
        on each of sub-epochs 1..count-1 the core call and Adam's step, in one compiled call; the losses of
        each sub-epoch into losses [count, P, 2]. grads: the addresses of the results' gradients, in
        Adam's order."""
        if losses.shape != (count, self.args.P, 2) or losses.dtype != torch.float32 or not losses.is_contiguous():
            raise ValueError(f"losses: a contiguous float32 tensor of shape {(count, self.args.P, 2)}")
        t = Training(count=count, losses=losses.data_ptr(), **adam.training_fields(grads))
        for name in MOVING:
            tensor = chunk.get(name)
            if tensor is not None:
                setattr(t, name, _matrix(tensor))
                setattr(t, f"{name}_step", tensor.stride(1))
        self._check(library().countgrid_train(ctypes.byref(self.args), ctypes.byref(t)))
        adam.step_count += count

    def _check(self, status: int) -> dict:
        if status == 1:
            raise MemoryError("the compiled core could not allocate its scratch buffers")
        if status == 3:
            raise ValueError("the compiled core folds a gesture loop only with the gestures output")
        if status:
            raise ValueError(f"the compiled core takes at most {MAX_OUTPUTS} output units; use train.engine=backprop")
        return self.results


def core(sizes: dict, inputs: dict, params: dict, backward: bool) -> dict:
    """One call of the compiled core on fresh result tensors."""
    return Core()(sizes, inputs, params, backward)


class Adam:
    """Adam over float32 tensors updated in place, one compiled call per step: the update of
    torch.optim.Adam (no weight decay, no amsgrad) without its per-tensor Python bookkeeping, which at
    these sizes costs about a tenth of a training step. Tests hold it to the reference trainer's
    torch.optim.Adam over many steps."""

    def __init__(self, params: list[torch.Tensor], lr: float, betas: tuple[float, float], eps: float,
                 eps_hat: bool = False):
        if any(p.dtype != torch.float32 or not p.is_contiguous() for p in params):
            raise TypeError("compiled.Adam updates contiguous float32 tensors")
        self.params, self.lr, self.betas, self.eps, self.step_count = params, lr, betas, eps, 0
        self.eps_hat = eps_hat  # train.adam_eps_form=epsilon_hat: eps as TensorFlow's Adam adds it
        self.m = [torch.zeros_like(p) for p in params]
        self.v = [torch.zeros_like(p) for p in params]
        n = len(params)
        self._pointers = [(ctypes.c_void_p * n)(*[t.data_ptr() for t in ts]) for ts in (params, self.m, self.v)]
        self._sizes = (ctypes.c_long * n)(*[p.numel() for p in params])

    def step(self, grads: list[torch.Tensor]) -> None:
        grads = [g.contiguous() for g in grads]  # kept alive through the call
        self.step_pointers(self.pointers(grads))

    @staticmethod
    def pointers(grads: list[torch.Tensor]):
        """The gradients' addresses, for step_pointers (contiguous tensors that stay alive and in place)."""
        return (ctypes.c_void_p * len(grads))(*[g.data_ptr() for g in grads])

    def training_fields(self, grads) -> dict:
        """Adam's fields of core.cpp's Training (its step in the compiled chunk loop)."""
        p, m, v = (ctypes.cast(a, ctypes.c_void_p) for a in self._pointers)
        beta1, beta2 = self.betas
        return {"tensors": len(self.params), "params": p, "grads": ctypes.cast(grads, ctypes.c_void_p), "m": m,
                "v": v, "sizes": ctypes.cast(self._sizes, ctypes.c_void_p), "lr": self.lr, "beta1": beta1,
                "beta2": beta2, "eps": self.eps, "steps_before": self.step_count, "eps_hat": int(self.eps_hat)}

    def step_pointers(self, grads) -> None:
        self.step_count += 1
        p, m, v = self._pointers
        library().countgrid_adam_step(len(self.params), p, grads, m, v, self._sizes, self.lr, *self.betas, self.eps,
                                      self.step_count, int(self.eps_hat))


class CompiledEngine:
    """train.engine=compiled: sub-epoch 0 of each chunk goes through the checked path (Pass and Core check
    every shape; building a Pass each step would cost a tenth of the step), then one compiled call trains
    the whole chunk on what it set up: per sub-epoch the core and Adam, the inputs' addresses moved on by
    one sub-epoch, nothing else rebuilt (the core folds a gesture loop itself)."""

    core = "compiled"

    def __init__(self, params: dict[str, torch.Tensor], arch: Architecture, lr: float, betas, eps: float,
                 eps_hat: bool = False, loss_weights: dict[str, float] | None = None):
        self.params, self.arch, self.loss_weights = params, arch, loss_weights
        self.steps = Core(reuse=True)  # its results are consumed within the step
        self.adam = Adam(list(params.values()), lr, betas, eps, eps_hat)

    def lay_out(self, drawn: list[SubEpochs], layout: Layout, table: GestureTable, dtype: torch.dtype) -> Inputs:
        return Inputs.of_sub_epochs(self.arch, drawn, layout, table, dtype)

    def train_chunk(self, inputs: Inputs, count: int) -> torch.Tensor:
        first = Pass(self.params, self.arch, inputs[0], self.steps, self.loss_weights)
        losses = torch.empty(count, first.sizes["P"], len(LOSS_PARTS))
        _, grads = first.backward()
        # the gradients are the core's result tensors, rewritten in place by every call
        pointers = self.adam.pointers([grads[name] for name in self.params])
        self.steps.train(inputs.tensors(first.folded), count, losses, self.adam, pointers)
        return losses

    def moments(self) -> tuple[dict, dict]:
        names = list(self.params)
        return (dict(zip(names, (m.clone() for m in self.adam.m))),
                dict(zip(names, (v.clone() for v in self.adam.v))))

    def set_moments(self, done: int, exp_avg: dict, exp_avg_sq: dict) -> None:
        for i, name in enumerate(self.params):
            self.adam.m[i].copy_(exp_avg[name])
            self.adam.v[i].copy_(exp_avg_sq[name])
        self.adam.step_count = done
