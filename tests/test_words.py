"""Phonetic number words (the paper's future work): each word one..ten a vector of phonological features
from a shipped, sourced table, sigmoid outputs trained on those vectors, read back as the nearest word;
the error kind "swapped a similar word" and the word confusions in the report."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import run_countgrid

from countgrid.config import CONF_DIR
from countgrid.engines import recurrent_core
from countgrid.engines.backprop import Pass
from countgrid.model import scoring
from countgrid.model.data import Layout, draw_sub_epochs
from countgrid.model.network import Architecture, forward, glorot_init, make_batch, sse, stack_population
from countgrid.model.words import NUMBER_WORDS, WordsError, load, one_hot

ENGLISH = Path(CONF_DIR) / "words" / "english.yaml"


@pytest.fixture(scope="module")
def english():
    return load(ENGLISH)


def unit(words, name: str) -> int:
    return words.units.index(name)


def test_the_english_words_take_their_slots_features_from_the_table(english):
    assert english.words == ("one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")
    v = english.vectors
    assert v.shape == (NUMBER_WORDS, 29)
    two, six, seven, eight = (english.words.index(w) for w in ("two", "six", "seven", "eight"))
    coda = [i for i, u in enumerate(english.units) if u.startswith("coda:")]
    onset = [i for i, u in enumerate(english.units) if u.startswith("onset:")]
    assert not v[two, coda].any()  # T UW1: nothing after the vowel
    assert not v[eight, onset].any()  # EY1 T: nothing before it
    # six's coda K S: dorsal from k, strident from s (a slot is the union of its segments)
    assert v[six, unit(english, "coda:hi")] == 1 and v[six, unit(english, "coda:strid")] == 1
    # seven's unstressed vowel is left out: its coda is v and n only (n: nasal, v: labial)
    assert v[seven, unit(english, "coda:nas")] == 1 and v[seven, unit(english, "coda:lab")] == 1
    assert v[seven, unit(english, "coda:round")] == 0
    assert len({tuple(r) for r in v}) == NUMBER_WORDS and v.any(axis=1).all()  # distinct, none is silence


def test_similar_words_are_nearer_than_the_median_pair_and_one_hot_words_are_never_similar(english):
    d = english.distances()[1:, 1:]
    similar = english.similar()
    seven, ten, three = (english.words.index(w) + 1 for w in ("seven", "ten", "three"))
    assert similar[seven, ten] and similar[ten, seven]  # S EH1 V AH0 N and T EH1 N
    assert not similar[seven, three]
    assert not similar[0].any() and not similar[:, 0].any()  # silence is like no word
    pairs = ~np.eye(NUMBER_WORDS, dtype=bool)
    assert (d[similar[1:, 1:]] < np.median(d[pairs])).all()
    assert not one_hot().similar().any()


def test_phonetic_decoding_picks_the_nearest_word_and_silence_nearer_than_it(english):
    seven = english.vectors[6]
    out = np.stack([seven, 0.6 * seven, 0.4 * seven, np.zeros_like(seven),
                    0.9 * english.vectors[9] + 0.05])[None]  # [1, 5, units]
    words = scoring.decode_words(out, 0.5, english)[0]
    assert list(words) == [7, 7, scoring.SILENCE, scoring.SILENCE, 10]
    # the threshold is the key: a stricter one silences the 0.6 output too
    assert scoring.decode_words(out, 0.7, english)[0, 1] == scoring.SILENCE


def test_with_one_hot_vectors_the_phonetic_rule_is_spec_rule():
    out = np.random.default_rng(0).random((3, 40, 12, NUMBER_WORDS))
    for threshold in (0.5, 0.8):
        np.testing.assert_array_equal(scoring.decode_words(out, threshold, one_hot()),
                                      scoring.decode_words(out, threshold))


def said(*words):
    return np.array(list(words) + [0] * (12 - len(words)))


def test_a_wrong_word_similar_to_the_one_due_is_a_swap(english):
    similar = english.similar()
    assert scoring.error_kind(said(1, 2, 3, 4, 5, 6, 10), 7, similar) == scoring.SWAPPED  # ten for seven
    # without similarity (one-hot words) the same response is a skipped word, as before
    assert scoring.error_kind(said(1, 2, 3, 4, 5, 6, 10), 7, None) == "skipped_word"
    # three for seven is not a similar word: a repeated word
    assert scoring.error_kind(said(1, 2, 3, 4, 5, 6, 3), 7, similar) == "repeated_word"
    # the swap needs the words at the right steps: a wrong word and a silent step is not one
    assert scoring.error_kind(said(1, 2, 3, 4, 5, 10), 7, similar) == "skipped_word"
    assert scoring.error_kind(said(1, 2, 3, 4, 5, 6, 7), 7, similar) is None


def test_confusions_count_what_was_said_where_each_word_was_due():
    objects, trigger = np.array([3, 3, 2]), np.array([1.0, 0.0, 1.0])
    words = np.stack([said(1, 3, 3), said(0, 0, 0), said(1, 0)])[None]  # trigger-off sequence: not counted
    m = scoring.confusions(words, objects, trigger)[0]
    assert m.shape == (NUMBER_WORDS, NUMBER_WORDS + 1)
    assert m[0, 1] == 2  # one due twice, said twice
    assert m[1, 3] == 1 and m[1, 0] == 1  # two due twice: once "three", once silence
    assert m[2, 3] == 1 and m.sum() == 5


def test_phonetic_targets_are_the_words_vectors_then_silence(english):
    layout = Layout(12, 10, 20, "stay", words=english)
    targets = layout.number_targets()
    assert targets.shape == (layout.sequences, 12, 29)
    on_7 = np.flatnonzero((layout.objects == 7) & (layout.trigger == 1))[0]
    for k in range(1, 8):
        np.testing.assert_array_equal(targets[on_7, k - 1], english.vectors[k - 1])
    assert not targets[on_7, 7:].any() and not targets[layout.trigger == 0].any()


@pytest.mark.parametrize("engine, dtype, rtol", [("torch", torch.float64, 1e-10), ("compiled", torch.float32, 1e-5)])
@pytest.mark.parametrize("loop, outputs, hidden", [
    (False, ("numbers", "gestures"), 17), (True, ("numbers", "gestures"), 17),
    # 29 number units packed right after 3 or 67 hidden units (the compiled core packs them where that
    # saves a vector) run on past the hidden units' last vector into the next
    (False, ("numbers",), 3), (False, ("numbers",), 67),
])
def test_gradients_of_phonetic_outputs_equal_autograd(engine, dtype, rtol, loop, outputs, hidden, english, table):
    inputs = ("trigger", "visual") if loop else ("trigger", "visual", "gesture")
    arch = Architecture(inputs, outputs, loop, hidden, number_units=len(english.units))
    layout = Layout(12, 10, 20, "base", words=english)
    weights = [glorot_init(arch, np.random.default_rng(k)) for k in range(3)]
    sub = draw_sub_epochs(np.random.default_rng(9), layout, 3)
    truth = stack_population(weights, torch.float64)
    batch = make_batch(sub, layout, table, torch.float64)
    for p in truth.values():
        p.requires_grad_(True)
    expected = sse(forward(truth, arch, batch), batch)
    sum(expected.values()).sum().backward()
    params = stack_population(weights, dtype)
    losses, grads = Pass(params, arch, make_batch(sub, layout, table, dtype), recurrent_core(engine)).backward()
    for block in expected:
        torch.testing.assert_close(losses[block].double(), expected[block].detach(), rtol=rtol, atol=0)
    for name, p in truth.items():
        scale = p.grad.abs().max().item()
        torch.testing.assert_close(grads[name].double(), p.grad, rtol=rtol, atol=rtol * scale, msg=name)


BAD_TABLES = {
    "nine words": (lambda t: t["words"].pop("ten"), "it must list 10"),
    "unknown phoneme": (lambda t: t["words"].update(two="T OW1"), "the phoneme 'OW' of 'two'"),
    "unknown segment": (lambda t: t["phonemes"].update(UW="ʉ"), "the segment 'ʉ'"),
    "same vectors": (lambda t: t["words"].update(ten="S EH1 V AH0 N"), "the words seven and ten get the same vector"),
    "no vowel": (lambda t: t["words"].update(two="T"), "'two' has no vowel"),
    "unknown key": (lambda t: t.update(colour="blue"), "unknown key 'colour'"),
    "slot feature": (lambda t: t["slots"]["coda"].append("click"), "slots.coda names 'click'"),
    # eight (EY1 T) has no nasal and a vowel that is not low: it would be heard as silence
    "silent word": (lambda t: t["slots"].update(onset=["nas"], nucleus=["lo"], coda=["nas"]),
                    "the word 'eight' has no feature"),
}


@pytest.mark.parametrize("case", list(BAD_TABLES))
def test_a_table_that_cannot_give_the_words_vectors_is_refused_naming_the_file(case, tmp_path):
    import yaml

    table = yaml.safe_load(ENGLISH.read_text())
    change, message = BAD_TABLES[case]
    change(table)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(table, allow_unicode=True))
    with pytest.raises(WordsError, match=message) as error:
        load(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize("override, key", [
    ("numbers.encoding=klingon", "numbers.encoding"),
    ("numbers.words=missing.yaml", "numbers.words"),
    ("numbers.words=broken.yaml", "numbers.words"),
])
def test_bad_word_settings_are_one_line_and_exit_2(override, key, tmp_path):
    (tmp_path / "broken.yaml").write_text("words: [unclosed\n")
    proc = run_countgrid("debug=smoke", "numbers.encoding=phonetic", override, cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert key in proc.stderr and "Traceback" not in proc.stderr
    assert not list(tmp_path.glob("outputs/*/*/results.csv"))


def test_a_phonetic_run_reports_its_confusions_and_a_one_hot_run_has_none(app, tmp_path):
    app("numbers.encoding=phonetic", "condition=c8", "debug=smoke", "hydra.run.dir=phonetic")
    app("condition=c8", "debug=smoke", "hydra.run.dir=one_hot")
    phonetic = pd.read_csv(tmp_path / "phonetic" / "results.csv")
    counted = phonetic.filter(like="said_").sum(axis=1)
    # every step a word was due, once per scored response's word: sum over n of n, per test set
    assert (counted == 2 * sum(range(1, 11))).all()
    assert "errors_swapped_similar_word" in phonetic
    report = (tmp_path / "phonetic" / "report.md").read_text()
    assert "## Phonetic number words" in report and (tmp_path / "phonetic" / "figures" / "confusions.png").exists()
    one = pd.read_csv(tmp_path / "one_hot" / "results.csv")
    assert not one.filter(like="said_").columns.any() and "errors_swapped_similar_word" not in one
    assert "## Phonetic number words" not in (tmp_path / "one_hot" / "report.md").read_text()


def test_the_phonetic_study_is_study_1_with_phonetic_words():
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", ["+study=phonetic"])
        study_1 = compose("config", ["+study='1'"])
    assert cfg.numbers.encoding == "phonetic" and list(cfg.study.cells) == list(study_1.study.cells)
    assert study_1.numbers.encoding == "one_hot"


def test_the_encoding_is_part_of_the_store_key(english):
    from countgrid.runs.keys import network_key
    from countgrid.runs.training import Job, Optimiser

    def key(words, units=NUMBER_WORDS):
        arch = Architecture(("trigger",), ("numbers",), False, 5, number_units=units)
        return network_key(Job("c", arch, Layout(12, 10, 20, "stay", words=words), Optimiser(0.005), 10, 0, (0,)), 0)

    assert len({key(None), key(english), key(None, units=29)}) == 3
