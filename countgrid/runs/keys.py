"""What a stored record is of: the network key and the score key, and the random streams drawn from them.

A *network* is a function of what trains it, and of nothing else: two cells trained alike, whatever
they are called and whichever study lists them, have one network key, draw the same initial weights and
sub-epochs from it, and so train the same network. A *score* is a network scored on some test sets
under some scoring rules; its key is the network's key with those. So a changed scoring setting finds
every network it needs in the store, and only the scoring is done again.

Each field below says why it is in. What is not here cannot change a trained network: the cell's name,
the study, how repetitions are split into populations or chunks, the number of workers.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from countgrid.engines import engine_class
from countgrid.model.words import NUMBER_WORDS

if TYPE_CHECKING:  # torch comes with the network: the keys are read by commands that never train
    from countgrid.model.data import Layout
    from countgrid.model.network import Architecture
    from countgrid.model.scoring import Rules

# Bump when the same description would now give another network or score (new arithmetic, new rules);
# records of another format are simply not found.
FORMAT = 4

# One generator per stream of a repetition: init and train from the network key (less the arithmetic and
# the length: draws_key), test and validation from the data key, so the sets a network is scored on never
# overlap what it was trained on.
STREAMS = {"init": 0, "train": 1, "test": 2, "validation": 3}


def has_gestures(job: Job) -> bool:
    """Whether any block of the network sees or produces gestures; only then do the padding and the
    gesture table reach its inputs, targets or loop."""
    a = job.arch
    return "gesture" in a.inputs or "gestures" in a.outputs or a.loop


def data_description(job: Job, k: int) -> dict:
    """What determines repetition k's sequences: the draws of its test and validation sets, and (with the
    rest of the network description) of its training sub-epochs."""
    layout, gestures = job.layout, has_gestures(job)
    # the words only reach a network that says them, the camera only one that sees: a network without a
    # numbers output (without a visual input) trains on the same draws whatever the words (the camera)
    numbers, sees = "numbers" in job.arch.outputs, "visual" in job.arch.inputs
    return {
        "steps": layout.steps,  # the sequence length
        "max_objects": layout.max_objects,  # which numbers of objects a sub-epoch holds
        "locations": layout.locations,  # the visual map's size, where objects can be
        "recitation": layout.recitation,  # Stage 1A's two fixed sequences instead of random sub-epochs
        "substeps": layout.substeps,  # network steps per step of a sequence (inputs held, targets repeated)
        # the number targets: one unit per word, or a phonetic vocabulary's feature vectors
        "words": None if layout.words is None or not numbers else layout.words.checksum,
        # the visual source: the ideal map, or the camera's maps (their pixels and noise)
        "camera": None if layout.camera is None or not sees else [layout.camera.checksum, layout.camera.noise],
        # the gesture padding and the prototypes set every gesture input, target and the loop's start
        "gesture_pad": layout.gesture_pad if gestures else None,
        "gesture_table": job.gestures if gestures else None,
        "seed": job.seed,  # the run's seed: another seed, other draws
        "repetition": k,  # each repetition its own draws
    }


def network_description(job: Job, k: int, draws: bool = False) -> dict:
    """Everything that determines repetition k's trained network (weights, loss curve, divergence); with
    `draws`, what its random draws are made from (see `draws_key`)."""
    a, opt = job.arch, job.optimiser
    description = {
        "format": FORMAT,
        "inputs": list(a.inputs),  # the input blocks (their order is the input kernel's rows)
        "outputs": list(a.outputs),  # the output blocks
        "hidden": a.hidden,  # the hidden layer's size
        # the numbers output's size (one-hot or phonetic); without that output, the one-hot size whatever the words
        "number_units": a.number_units if "numbers" in a.outputs else NUMBER_WORDS,
        "activation": a.activation,  # the hidden units' function
        "tau": a.tau,  # the hidden units' time constant (1: discrete time)
        "loop": a.loop,  # the Jordan gesture loop
        "loop_feed": a.loop_feed if a.loop else None,  # what the loop feeds back (own output or target)
        "data": data_description(job, k),  # the sequences it is trained on
        "optimiser": [opt.lr, list(opt.betas), opt.eps],  # Adam's settings
        "sub_epochs": job.sub_epochs,  # how long it trains
        "arithmetic": [job.engine, job.dtype],  # engines and precisions round differently
        # a Stage 2 network starts from its stages' repetition-k networks: their keys name its history
        "starts_from": [draws_key(stage, k) if draws else network_key(stage, k) for stage in job.stages],
    }
    # Choices made keys after networks were stored: named only away from their defaults, so that every network
    # trained at the defaults keeps the key it was stored under.
    if job.loss != "sum":
        description["loss"] = job.loss  # how the blocks' squared errors make the loss (train.loss)
    if job.optimiser.eps_form != "algorithm_1":
        description["adam_eps_form"] = job.optimiser.eps_form  # where Adam adds its eps
    if job.recurrent_init != "glorot_uniform":
        description["recurrent_init"] = job.recurrent_init  # the context weights' initialiser
    if a.loop_stops_gradient:
        description["loop_gradient"] = a.loop_gradient  # back-propagation stopped at the output-fed loop
    if a.loop and job.layout.loop_starts_at_zero():
        description["loop_start"] = job.layout.loop_start  # the loop's input at t = 0, where not the padding's
    if job.purpose:
        description["for"] = job.purpose  # a stage network of one loop variant's own (stage_networks=per_loop)
    if draws:
        del description["arithmetic"], description["sub_epochs"]
    return description


def digest(description) -> str:
    """A stable hash of a description made of JSON's types."""
    return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()


def network_key(job: Job, k: int) -> str:
    return digest(network_description(job, k))


def draws_key(job: Job, k: int) -> str:
    """What repetition k's initial weights and training sub-epochs are drawn from: its network key without
    the arithmetic and the length. Another engine or precision computes the same training from the same
    draws (their networks compare one for one), and a shorter training is the longer one's beginning (a
    training stopped and resumed is the uninterrupted one); each keeps a record of its own."""
    return digest(network_description(job, k, draws=True))


def data_key(job: Job, k: int) -> str:
    return digest({"format": FORMAT, "data": data_description(job, k)})


def score_key(network: str, test_sets: int, rules: Rules) -> str:
    """Which network was scored, on which test sets (its own test stream, how many) and by which rules."""
    return digest({
        "format": FORMAT,
        "network": network,  # the trained network (its key holds its data, hence its test stream)
        "sets": ["test", test_sets],  # the stream scored and how many sub-epochs of it
        "word_threshold": rules.word_threshold,  # when a number unit counts as a word
        "gesture_window": rules.gesture_window,  # which steps a gesture score counts
        # the rules added since (how a word and a gesture are read, which sequences are scored), each only
        # where it differs from its default: every score stored before they existed keeps its key
        **rules.changed(),
    })


def stream(key: str, name: str) -> np.random.Generator:
    """The generator of one stream (STREAMS) of the repetition a key describes; any string is a key."""
    entropy = int(hashlib.sha256(key.encode()).hexdigest(), 16)
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy, spawn_key=(STREAMS[name],))))


@dataclass(frozen=True)
class Optimiser:
    lr: float
    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = 1e-8
    eps_form: str = "algorithm_1"  # train.adam_eps_form: where eps is added (engines.adam_eps)


@dataclass(frozen=True)
class Job:
    """Everything that determines the training of some repetitions of one cell (`cell` only names it: the
    networks are those of countgrid.runs.keys.network_key, whatever the cell is called)."""

    cell: str
    arch: Architecture
    layout: Layout
    optimiser: Optimiser
    sub_epochs: int
    seed: int
    repetitions: tuple[int, ...]
    dtype: str = "float32"
    chunk: int = 500
    engine: str = "compiled"
    gestures: str = ""  # the gesture table's checksum (GestureTable.checksum)
    stages: tuple[Job, ...] = ()  # the stages whose repetition-k networks repetition k starts from
    loss: str = "sum"  # train.loss: how the output blocks' squared errors make the loss (model.network.loss_weights)
    recurrent_init: str = "glorot_uniform"  # model.recurrent_init: the context weights' initialiser
    # a stage network's purpose when Stage 2's loop variants have stage networks of their own
    # (study.stage2.stage_networks=per_loop): "loop" or "no loop"; "" when the stage networks are shared
    purpose: str = ""

    def rng(self, k: int, stream: str) -> np.random.Generator:
        """Repetition k's generator of one stream: init and train from its network key less the arithmetic
        and the length (keys.draws_key), test and validation from its data key."""
        key = draws_key(self, k) if stream in ("init", "train") else data_key(self, k)
        return _generator(key, stream)

    @property
    def loss_weights(self) -> dict[str, float]:
        """Each output block's factor on its sum of squared errors in the loss trained on (train.loss)."""
        from countgrid.model.network import loss_weights

        return loss_weights(self.arch, self.layout, self.loss)

    @property
    def core(self) -> str:
        """The recurrent core of the engine's forward pass (engines.CORES), which evaluation runs through
        engines.recurrent_core."""
        return engine_class(self.engine).core


# Job.rng's parameter is called stream, as its callers name it (job.rng(k, stream="test")): the function by
# another name
_generator = stream
