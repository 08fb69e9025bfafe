"""A network is a function of what trains it, not of its cell's name: the network and score keys
(countgrid.runs.keys) and the streams drawn from them."""

import dataclasses

import numpy as np
import pytest
import torch

from countgrid.model.data import GestureTable, Layout
from countgrid.model.network import Architecture
from countgrid.model.scoring import Rules
from countgrid.model.visual import CameraMaps
from countgrid.model.words import Vocabulary
from countgrid.runs import keys
from countgrid.runs.training import Job, Optimiser, evaluate, train_population

C4 = Architecture(("trigger", "visual"), ("numbers", "gestures"), True, 8)


def job(**changes) -> Job:
    base = Job("c4", C4, Layout(12, 10, 20, "stay"), Optimiser(0.005), 30, 0, (0, 1), gestures="table-a")
    return dataclasses.replace(base, **changes)


def arch(**changes) -> Architecture:
    return dataclasses.replace(C4, **changes)


def layout(**changes) -> Layout:
    return dataclasses.replace(Layout(12, 10, 20, "stay"), **changes)


@pytest.fixture(scope="module")
def table():
    return GestureTable.from_csv()


def test_two_cells_trained_alike_under_other_names_train_the_same_networks_and_scores(table):
    a, b = job(cell="c4", gestures=table.checksum), job(cell="L_No", gestures=table.checksum)
    assert keys.network_key(a, 1) == keys.network_key(b, 1)
    first, second = train_population(a, table), train_population(b, table)
    for name in first.params:
        assert torch.equal(first.params[name], second.params[name])
    assert np.array_equal(first.losses, second.losses)
    scored = [evaluate(t.params, j, table, 3) for t, j in ((first, a), (second, b))]
    for measure in ("counting", "gestures"):
        assert np.array_equal(scored[0][measure], scored[1][measure])


TRAINING_CHANGES = {
    "inputs": dict(arch=arch(inputs=("trigger", "visual", "gesture"))),
    "outputs": dict(arch=arch(outputs=("numbers",))),
    "hidden": dict(arch=arch(hidden=9)),
    "activation": dict(arch=arch(activation="tanh")),
    "tau": dict(arch=arch(tau=2.0)),
    "loop": dict(arch=arch(loop=False)),
    "loop_feed": dict(arch=arch(loop_feed="target")),
    "number_units": dict(arch=arch(number_units=29)),
    "locations": dict(layout=layout(locations=19)),
    "steps": dict(layout=layout(steps=13)),
    "max_objects": dict(layout=layout(max_objects=9)),
    "recitation": dict(layout=layout(recitation=True)),
    "substeps": dict(layout=layout(substeps=3)),
    "gesture_pad": dict(layout=layout(gesture_pad="base")),
    "words": dict(layout=layout(words=Vocabulary("w", ("one",), ("a:b",), ((1,),)))),
    "camera": dict(layout=layout(camera=CameraMaps.of(np.ones((20, 1, 20)), 0.0))),
    "gesture table": dict(gestures="table-b"),
    "lr": dict(optimiser=Optimiser(0.01)),
    "betas": dict(optimiser=Optimiser(0.005, (0.8, 0.999))),
    "eps": dict(optimiser=Optimiser(0.005, eps=1e-7)),
    "sub_epochs": dict(sub_epochs=31),
    "engine": dict(engine="backprop"),
    "dtype": dict(dtype="float64"),
    "seed": dict(seed=1),
    "stages": dict(stages=(job(arch=arch(outputs=("gestures",), loop=False)),)),
    "loss": dict(loss="mean"),
    "recurrent_init": dict(recurrent_init="orthogonal"),
    "stage networks' purpose": dict(purpose="loop"),
    "loop_gradient": dict(arch=arch(loop_gradient="stopped")),
    "adam_eps_form": dict(optimiser=Optimiser(0.005, eps_form="epsilon_hat")),
}


@pytest.mark.parametrize("field", TRAINING_CHANGES)
def test_a_change_of_any_one_training_field_is_another_network(field):
    assert keys.network_key(job(**TRAINING_CHANGES[field]), 0) != keys.network_key(job(), 0)


def test_the_repetition_is_another_network_and_a_stage_s_key_is_part_of_its_cells():
    assert keys.network_key(job(), 0) != keys.network_key(job(), 1)
    stage = job(arch=arch(outputs=("gestures",), loop=False))
    built = job(stages=(stage,))
    assert keys.network_key(built, 0) != keys.network_key(job(stages=(dataclasses.replace(stage, seed=5),)), 0)


@pytest.mark.parametrize("changes", [dict(cell="other"), dict(repetitions=(0, 1, 2, 3)), dict(chunk=7)])
def test_what_cannot_change_a_network_is_not_in_its_key(changes):
    assert keys.network_key(job(**changes), 0) == keys.network_key(job(), 0)


def test_without_a_gesture_block_neither_the_padding_nor_the_gesture_table_is_in_the_key():
    recite = arch(inputs=("trigger",), outputs=("numbers",), loop=False)
    assert keys.network_key(job(arch=recite), 0) == keys.network_key(
        job(arch=recite, layout=layout(gesture_pad="base"), gestures="table-b"), 0)


WORDS = Vocabulary("w", tuple(f"w{i}" for i in range(10)), ("a:b", "a:c"), tuple((i % 2, i // 5) for i in range(10)))
CAMERA = CameraMaps.of(np.random.default_rng(0).random((20, 1, 20)), 0.0)


@pytest.mark.parametrize("blocks, other", [
    (dict(outputs=("gestures",), loop=False), dict(words=WORDS)),  # no numbers output: the words are not said
    (dict(inputs=("trigger", "gesture")), dict(camera=CAMERA)),  # no visual input: the camera is not seen
])
def test_words_a_network_does_not_say_and_a_camera_it_does_not_see_are_not_in_its_key(blocks, other, table):
    plain = job(arch=arch(**blocks), gestures=table.checksum)
    varied = dataclasses.replace(plain, layout=layout(**other),
                                 arch=arch(**blocks, number_units=len(WORDS.units)) if "words" in other else plain.arch)
    assert keys.network_key(varied, 0) == keys.network_key(plain, 0)
    assert keys.data_key(varied, 0) == keys.data_key(plain, 0)
    first, second = train_population(plain, table), train_population(varied, table)  # and it trains the same
    for name in first.params:
        assert torch.equal(first.params[name], second.params[name])
    scored = [evaluate(t.params, j, table, 3) for t, j in ((first, plain), (second, varied))]
    assert scored[0].keys() == scored[1].keys()
    for measure in scored[0]:
        assert np.array_equal(scored[0][measure], scored[1][measure], equal_nan=True)


def test_a_scoring_field_changes_only_the_score_key():
    network = keys.network_key(job(), 0)
    plain = keys.score_key(network, 50, Rules())
    others = [keys.score_key(network, 51, Rules()), keys.score_key(network, 50, Rules(word_threshold=0.6)),
              keys.score_key(network, 50, Rules(gesture_window="all"))]
    assert len({plain, *others}) == 4
    assert keys.network_key(job(), 0) == network  # the network key holds no scoring setting
    assert keys.data_key(job(), 0) == keys.data_key(job(arch=arch(hidden=30), optimiser=Optimiser(0.1)), 0)


def test_the_default_rules_keep_the_score_key_of_every_score_stored_before_the_new_rules():
    import hashlib
    import json

    network = "f" * 64
    # the score key's description as it was before the rules of scoring.NEW_RULES
    before = {"format": keys.FORMAT, "network": network, "sets": ["test", 50], "word_threshold": 0.5,
              "gesture_window": "n_plus_1"}
    today = hashlib.sha256(json.dumps(before, sort_keys=True).encode()).hexdigest()
    assert keys.score_key(network, 50, Rules()) == today
    others = [Rules(word_rule="every_unit"), Rules(gesture_tolerance=0.5), Rules(gesture_tolerance=0.25),
              Rules(gesture_prototypes="targets"), Rules(empty_set=True), Rules(trigger_off=True)]
    scored = {keys.score_key(network, 50, rules) for rules in others}
    assert len(scored) == len(others) and keys.score_key(network, 50, Rules()) not in scored


def test_init_and_train_streams_follow_the_network_test_streams_the_data():
    def first(j, stream):
        return j.rng(0, stream).random(4).tobytes()

    other = job(optimiser=Optimiser(0.02))
    assert first(other, "train") != first(job(), "train") and first(other, "init") != first(job(), "init")
    assert first(other, "test") == first(job(), "test") and first(other, "validation") == first(job(), "validation")
    assert first(job(), "test") != first(job(), "validation")


def test_another_engine_precision_or_length_is_another_network_from_the_same_draws():
    for other in (job(engine="backprop"), job(dtype="float64"), job(sub_epochs=60)):
        assert keys.network_key(other, 0) != keys.network_key(job(), 0)
        assert other.rng(0, "init").random(4).tobytes() == job().rng(0, "init").random(4).tobytes()
        assert other.rng(0, "train").random(4).tobytes() == job().rng(0, "train").random(4).tobytes()


# The training choices made keys after networks were stored (train.loss, train.adam_eps_form,
# model.recurrent_init, model.loop_start, model.loop_gradient, study.stage2.stage_networks): at their defaults
# every network keeps the key it was stored under and trains bit for bit as before them. The digests were
# computed at commit a72ac32, before the keys existed.
STORED_KEYS = "29ceeb20d00ca12949da58912533faaf812fe9ba9fc618d56e83475f833e856a"
STORED_NETWORKS = {  # the compiled engine (its builds train the same networks on any CPU: test_model)
    "stay": ("00e564a80cb1d7e07245aae6e0c43fa7fd645262074de6ee28819e054a933a7d",
             "2aa1362062f864406f3b4419d9b723d62b38cd0de668c37111637ef1877c4684"),
    "base": ("fdee0ec80e954e823d1d5df12fcb8794865be1c34feb3ec58d619e660158e462",
             "04872184e2711b37555133c7e9c2651f957db2e1e2d2729b47dfa6fa357348cf"),
}


def test_at_the_new_keys_defaults_every_study_cell_keeps_its_stored_key():
    import hashlib

    from hydra import compose, initialize_config_dir

    from countgrid.config import CONF_DIR, gesture_table
    from countgrid.runs import grid

    described = []
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        for overrides in (["+study='1'"], ["+study='2'"], ["+study='2'", "gesture_pad=base"]):
            cfg = compose(config_name="config", overrides=overrides)
            settings = grid.settings(cfg, gesture_table(cfg))
            for cell in grid.cells(cfg):
                j = cell.job(settings, (0, 1))
                described.append((cell.name, keys.network_key(j, 0), keys.network_key(j, 1)))
    assert hashlib.sha256(repr(described).encode()).hexdigest() == STORED_KEYS


@pytest.mark.parametrize("pad", ["stay", "base"])
def test_at_the_new_keys_defaults_a_network_trains_bit_for_bit_as_before_them(pad):
    import hashlib

    shipped = GestureTable.from_csv()
    defaults = job(arch=arch(loop_gradient="through"), layout=layout(gesture_pad=pad, loop_start="pad"),
                   optimiser=Optimiser(0.005, eps=1e-8, eps_form="algorithm_1"), gestures=shipped.checksum,
                   chunk=16, loss="sum", recurrent_init="glorot_uniform", purpose="")
    trained = train_population(defaults, shipped)
    digest = hashlib.sha256()
    for name in sorted(trained.params):
        digest.update(trained.params[name].numpy().tobytes())
    digest.update(trained.losses.tobytes())
    assert (keys.network_key(defaults, 0), digest.hexdigest()) == STORED_NETWORKS[pad]


NEW_TRAINING_CHOICES = {
    "train.loss=mean": dict(loss="mean"),
    "model.recurrent_init=orthogonal": dict(recurrent_init="orthogonal"),
    "model.loop_start=zero": dict(layout=layout(gesture_pad="base", loop_start="zero")),
    "study.stage2.stage_networks=per_loop": dict(purpose="no loop"),
    "model.loop_gradient=stopped": dict(arch=arch(loop_gradient="stopped")),
    "train.adam_eps_form=epsilon_hat": dict(optimiser=Optimiser(0.005, eps_form="epsilon_hat")),
}


@pytest.mark.parametrize("choice", NEW_TRAINING_CHOICES)
def test_a_new_training_choice_away_from_its_default_is_another_key_and_other_weights(choice, table):
    changes = NEW_TRAINING_CHOICES[choice]
    plain = job(gestures=table.checksum, **({"layout": layout(gesture_pad="base")} if "layout" in changes else {}))
    varied = dataclasses.replace(plain, **changes)
    assert keys.network_key(varied, 0) != keys.network_key(plain, 0)
    assert keys.data_key(varied, 0) == keys.data_key(plain, 0)  # scored on the same test sets
    first, second = train_population(plain, table), train_population(varied, table)
    assert not torch.equal(first.params["context"], second.params["context"])


def test_the_loops_zero_start_is_in_the_key_only_where_it_changes_the_loops_input():
    base, stay = layout(gesture_pad="base"), layout(gesture_pad="stay")
    zero_base, zero_stay = layout(gesture_pad="base", loop_start="zero"), layout(gesture_pad="stay", loop_start="zero")
    assert keys.network_key(job(layout=zero_base), 0) != keys.network_key(job(layout=base), 0)
    # under stay the padding's trigger-off gesture is the zero gesture already: the same network
    assert keys.network_key(job(layout=zero_stay), 0) == keys.network_key(job(layout=stay), 0)
    # without the loop nothing reads it
    plain = arch(loop=False)
    assert keys.network_key(job(arch=plain, layout=zero_base), 0) == keys.network_key(job(arch=plain, layout=base), 0)


def test_a_stopped_loop_gradient_is_in_the_key_only_where_a_gradient_went_through_the_loop():
    for blocks in (dict(loop=False), dict(loop_feed="target")):  # no loop; teacher forcing: nothing to stop
        assert keys.network_key(job(arch=arch(**blocks, loop_gradient="stopped")), 0) == \
            keys.network_key(job(arch=arch(**blocks)), 0)
