"""docs/model.md#scoring: scoring counting responses and gestures, on hand-built outputs."""

import hashlib

import numpy as np
import pytest

from countgrid.model import scoring

T = 12


def activations(words, threshold_margin=0.4):
    """Number-unit activations that decode to `words` (0 = silence: all units low)."""
    out = np.full((len(words), 10), 0.1)
    for t, w in enumerate(words):
        if w:
            out[t, w - 1] = 0.5 + threshold_margin
    return out


def counting_result(words, n):
    numbers = activations(words)[None, None]  # one network, one sequence
    words_read = scoring.decode_words(numbers)
    return bool(scoring.counting_correct(words_read, np.array([n]), np.array([1.0]))[0, 0])


def test_correct_count_is_one_to_n_then_silence():
    assert counting_result([1, 2, 3] + [0] * 9, 3)


def test_counting_past_n_is_wrong():
    assert not counting_result([1, 2, 3, 4] + [0] * 8, 3)


def test_stopping_early_is_wrong():
    assert not counting_result([1, 2] + [0] * 10, 3)


def test_silence_is_wrong_for_n_objects_and_right_with_the_trigger_off():
    assert not counting_result([0] * T, 3)
    words = scoring.decode_words(activations([0] * T)[None, None])
    assert scoring.counting_correct(words, np.array([3]), np.array([0.0]))[0, 0]


def test_a_unit_below_threshold_is_silence():
    numbers = np.full((T, 10), 0.1)
    numbers[0, 0] = 0.49
    assert scoring.decode_words(numbers)[0] == scoring.SILENCE
    numbers[0, 0] = 0.51
    assert scoring.decode_words(numbers)[0] == 1


PROTOTYPES = np.vstack([np.column_stack([np.arange(1.0, 21.0), np.zeros(20), np.zeros(20)]),
                        [[0.0, 5.0, 0.0]], [[0.0, 0.0, 0.0]]])  # 20 locations, base, zero


def test_gesture_is_read_as_its_nearest_prototype():
    outputs = np.array([[3.2, 0, 0], [0.3, 4.0, 0], [0.1, 0.1, 0.1]])
    assert list(scoring.nearest_prototype(outputs, PROTOTYPES)) == [2, 20, 21]  # location 3, base, zero


def test_a_gesture_halfway_between_two_prototypes_is_read_as_the_first_and_a_non_finite_one_as_location_1():
    outputs = np.array([[2.5, 0, 0], [np.nan, 0, 0], [np.inf, 0, 0], [0, -np.inf, 0]], dtype=np.float32)
    assert list(scoring.nearest_prototype(outputs, PROTOTYPES)) == [1, 0, 0, 0]


def test_reading_many_gestures_at_once_gives_what_the_distance_to_every_prototype_gives():
    outputs = np.random.default_rng(0).normal(0, 6, size=(3, 50, 12, 3)).astype(np.float32)
    outputs[0, 0, :3] = PROTOTYPES[[4, 20, 21]]
    distances = ((outputs[..., None, :].astype(float) - PROTOTYPES) ** 2).sum(axis=-1)
    assert np.array_equal(scoring.nearest_prototype(outputs, PROTOTYPES), distances.argmin(axis=-1))


def test_gestures_score_the_first_n_plus_one_elements():
    n = 3
    target = np.array([2, 5, 9] + [9] * 9)  # stay at the last one
    read = target.copy()
    read[1] = 4  # one wrong of the first four
    read[6] = 0  # wrong, but outside the first n+1: not scored
    share = scoring.gesture_share(read[None, None], target[None, None], np.array([n]), 20)
    assert share[0, 0] == pytest.approx(3 / 4)


BASE = 20  # PROTOTYPES' base row


def hand_made(pad):
    """One trigger-on sequence with n = 3 under a padding, the network reading every step right except the
    first padding step (the (n+1)-th), and the last step."""
    target = np.array([2, 5, 9] + ([9] * 9 if pad == "stay" else [BASE] * 9))
    read = target.copy()
    read[3] = 0  # the (n+1)-th element: the first padding step
    read[11] = 0
    return read[None, None], target[None, None], np.array([3])


@pytest.mark.parametrize("pad", ["stay", "base"])
def test_the_gesture_windows_on_hand_made_outputs(pad):
    read, target, n = hand_made(pad)
    share = {w: scoring.gesture_share(read, target, n, 20, w)[0, 0] for w in scoring.GESTURE_WINDOWS}
    assert share["n_plus_1"] == pytest.approx(3 / 4)
    assert share["n"] == pytest.approx(1.0)
    assert share["all"] == pytest.approx(10 / 12)
    # pointing: the steps of the first n+1 whose target is a location
    assert share["pointing"] == share["n_plus_1" if pad == "stay" else "n"]


def test_pointing_equals_n_plus_1_under_stay_and_n_under_base_for_every_n():
    rng = np.random.default_rng(1)
    for pad in ("stay", "base"):
        for n in range(1, 11):
            locs = np.sort(rng.choice(20, n, replace=False))
            pad_value = locs[-1] if pad == "stay" else BASE
            target = np.concatenate([locs, np.full(T - n, pad_value)])[None, None]
            read = np.where(rng.random(T) < 0.5, target, 21)  # half the steps read as the zero gesture
            same = "n_plus_1" if pad == "stay" else "n"
            assert scoring.gesture_share(read, target, np.array([n]), 20, "pointing") == \
                scoring.gesture_share(read, target, np.array([n]), 20, same)


def test_an_unknown_gesture_window_is_refused():
    with pytest.raises(ValueError, match="gesture_window"):
        scoring.Rules(gesture_window="first_two")


def test_score_averages_trigger_on_sequences_with_one_to_ten_objects():
    objects = np.repeat(np.arange(11), 2)
    trigger = np.tile([0.0, 1.0], 11)
    targets = scoring.target_words(objects, trigger, T)
    numbers = np.stack([activations(w) for w in targets])
    numbers[3] = activations([0] * T)  # n = 1, trigger on: silent, wrong
    numbers[0] = activations([1] + [0] * 11)  # n = 0, trigger off: wrong, but not scored
    gesture_index = np.zeros((22, T), dtype=int)
    result = scoring.score({"numbers": numbers[None]}, gesture_index[None], objects, trigger, PROTOTYPES, 10)
    assert result["counting"][0] == pytest.approx(90.0)
    assert result["counting_by_n"][0, 0] == 0.0 and (result["counting_by_n"][0, 1:] == 100).all()


@pytest.mark.parametrize("words, kind", [
    ([1, 2, 3, 4], None),
    ([0, 0, 0, 0], "silent"),
    ([1, 2, 0, 0], "stopped_early"),
    ([1, 2, 3, 4, 5, 0], "counted_past"),
    ([1, 2, 2, 3, 4], "repeated_word"),
    ([1, 3, 4, 5], "skipped_word"),
    ([1, 2, 0, 3, 4], "mistimed"),
])
def test_counting_errors_are_classified_as_childrens_studies_report(words, kind):
    response = np.array(words + [0] * (T - len(words)))
    assert scoring.error_kind(response, 4) == kind


def test_error_counts_cover_every_wrong_scored_response():
    objects = np.array([3, 3, 4])
    trigger = np.array([1.0, 0.0, 1.0])
    words = np.zeros((1, 3, T), dtype=int)
    words[0, 0, :2] = [1, 2]  # n = 3, stops early
    words[0, 1, :1] = [1]  # trigger off: not a scored response
    words[0, 2, :4] = [1, 2, 3, 4]  # correct
    counts = scoring.error_counts(words, objects, trigger)
    assert dict(zip(scoring.ERRORS, counts[0])) == {kind: int(kind == "stopped_early") for kind in scoring.ERRORS}


# The rules the paper's text leaves open (docs/model.md#scoring): each a key whose default is the rule above.

def test_two_units_above_threshold_are_the_most_active_word_but_no_word_when_every_unit_is_read():
    numbers = np.full((1, 3, 10), 0.1)
    numbers[0, 0, [1, 4]] = [0.9, 0.6]  # units 2 and 5 both above 0.5
    numbers[0, 1, 2] = 0.7  # unit 3 alone
    assert list(scoring.decode_words(numbers)[0]) == [2, 3, scoring.SILENCE]
    assert list(scoring.decode_words(numbers, rule="every_unit")[0]) == [scoring.NO_WORD, 3, scoring.SILENCE]


def test_every_unit_reads_exactly_what_most_active_reads_when_at_most_one_unit_is_above_threshold():
    rng = np.random.default_rng(3)
    numbers = rng.random((4, 22, T, 10)) * 0.55  # at most one unit above 0.5 at a step, by construction below
    numbers[numbers.argsort(axis=-1) < 9] *= 0.9  # every unit but the most active one under 0.5
    assert np.array_equal(scoring.decode_words(numbers), scoring.decode_words(numbers, rule="every_unit"))


def test_a_gesture_nearest_its_target_but_past_half_way_to_a_neighbour_is_wrong_within_a_tolerance_of_one_half():
    outputs = np.array([[3.2, 0, 0], [3.45, 0, 0.3], [2.4, 0, 0]])  # location 3 sits at x = 3, 1 from each neighbour
    target = np.array([2, 2, 2])
    assert list(scoring.nearest_prototype(outputs, PROTOTYPES) == target) == [True, True, False]
    assert list(scoring.within_tolerance(outputs, target, PROTOTYPES, 0.5)) == [True, False, False]
    assert list(scoring.within_tolerance(outputs, target, PROTOTYPES, 0.1)) == [False, False, False]
    assert not scoring.within_tolerance(np.array([[np.nan, 0, 0]]), target[:1], PROTOTYPES, 1.0)[0]


def test_among_the_prototypes_due_a_gesture_nearest_an_unused_one_is_read_as_the_nearest_one_due():
    objects, trigger = np.array([2]), np.array([1.0])
    due = np.array([[[0, 1, 1] + [1] * (T - 3)]])  # stay: locations 1, 2, then location 2 repeated
    outputs = PROTOTYPES[due].copy()
    outputs[0, 0, 1] = [2.0, 3.0, 0.0]  # nearest the base (0, 5, 0), then location 2 (2, 0, 0)
    plain = scoring.score({"gestures": outputs}, due, objects, trigger, PROTOTYPES, 10)
    targets = scoring.score({"gestures": outputs}, due, objects, trigger, PROTOTYPES, 10,
                            scoring.Rules(gesture_prototypes="targets"))
    assert plain["gestures"][0] == pytest.approx(100 * 2 / 3) and targets["gestures"][0] == 100


def test_the_scored_sequences_are_trigger_on_with_one_object_or_more_unless_the_rules_add_the_others():
    objects = np.repeat(np.arange(11), 2)
    trigger = np.tile([0.0, 1.0], 11)
    on = trigger > 0
    assert np.array_equal(scoring.counted(objects, trigger), on & (objects >= 1))
    assert np.array_equal(scoring.counted(objects, trigger, scoring.Rules(empty_set=True)), on)
    assert np.array_equal(scoring.counted(objects, trigger, scoring.Rules(trigger_off=True)), (objects >= 1) | ~on)
    assert scoring.counted(objects, trigger, scoring.Rules(empty_set=True, trigger_off=True)).all()


def sub_epoch_outputs(seed=0, networks=3):
    """Random outputs of a few networks for one sub-epoch, with the targets the scorer compares them to."""
    rng = np.random.default_rng(seed)
    objects = np.repeat(np.arange(11), 2)
    trigger = np.tile([0.0, 1.0], 11)
    targets = scoring.target_words(objects, trigger, T)
    numbers = np.stack([activations(w) for w in targets])[None].repeat(networks, axis=0)
    numbers = numbers + rng.normal(0, 0.15, numbers.shape)
    gesture_index = rng.integers(0, 22, (networks, 22, T))
    gestures = PROTOTYPES[gesture_index] + rng.normal(0, 0.4, gesture_index.shape + (3,))
    return {"numbers": numbers, "gestures": gestures}, gesture_index, objects, trigger


def test_the_default_rules_score_as_the_rules_before_them():
    """The scores of these outputs by countgrid.model.scoring as it was before the rules were added (commit
    1269e27's parent), pinned here: the default rules must give them to the bit."""
    outputs, gesture_index, objects, trigger = sub_epoch_outputs()
    result = scoring.score(outputs, gesture_index, objects, trigger, PROTOTYPES, 10, scoring.Rules())
    assert result["counting"].tolist() == [100.0, 70.0, 80.0]
    assert result["gestures"].tolist() == [78.15404040404042, 82.03860028860028, 75.6067821067821]
    assert result["errors"].tolist() == [[0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 3, 0, 0], [0, 0, 0, 0, 2, 0, 0]]
    assert result["responses"] == 10
    assert result["counting_by_n"].tolist() == [[100.0] * 10, [100.0, 100, 100, 0, 100, 100, 100, 0, 0, 100],
                                                [100.0, 0, 100, 100, 100, 0, 100, 100, 100, 100]]
    assert hashlib.sha256(np.round(result["gestures_by_n"], 9).tobytes()).hexdigest()[:16] == "6ff2d8dd4b7fbadf"


@pytest.mark.parametrize("rule", [{"word_rule": "every_unit"}, {"gesture_tolerance": 0.5}, {"empty_set": True},
                                  {"trigger_off": True}])
def test_each_other_rule_scores_otherwise_and_keeps_the_by_n_profiles_on_trigger_on_sequences(rule):
    outputs, gesture_index, objects, trigger = sub_epoch_outputs()
    plain = scoring.score(outputs, gesture_index, objects, trigger, PROTOTYPES, 10)
    other = scoring.score(outputs, gesture_index, objects, trigger, PROTOTYPES, 10, scoring.Rules(**rule))
    measure = "counting" if "word_rule" in rule else "gestures"
    assert not np.array_equal(plain[measure], other[measure])
    if "word_rule" not in rule and "gesture_tolerance" not in rule:  # only the sequences scored changed
        assert other["responses"] > plain["responses"]
        for by_n in ("counting_by_n", "gestures_by_n"):
            assert np.array_equal(plain[by_n], other[by_n])


def test_a_window_without_a_step_is_not_a_gesture_response():
    """Under `pointing`, an n = 0 or trigger-off sequence has no location target: it is left out, not scored 0."""
    outputs, gesture_index, objects, trigger = sub_epoch_outputs()
    stay = np.where(np.arange(T)[None, :] < np.maximum(objects, 1)[:, None], 3, 21)  # locations, then zero
    stay = np.where((trigger > 0)[:, None], stay, 21)[None].repeat(3, axis=0)
    outputs["gestures"] = PROTOTYPES[stay]  # every gesture exactly right
    for rule in ({}, {"empty_set": True}, {"trigger_off": True}):
        result = scoring.score(outputs, stay, objects, trigger, PROTOTYPES, 10,
                               scoring.Rules(gesture_window="pointing", **rule))
        assert (result["gestures"] == 100).all()


def test_error_counts_read_a_trigger_off_response_as_due_silence():
    objects, trigger = np.array([3, 3]), np.array([0.0, 0.0])
    words = np.zeros((1, 2, T), dtype=int)
    words[0, 1, :3] = [1, 2, 3]  # counted with the trigger off
    counts = scoring.error_counts(words, objects, trigger, rules=scoring.Rules(trigger_off=True))
    assert dict(zip(scoring.ERRORS, counts[0])) == {kind: int(kind == "counted_past") for kind in scoring.ERRORS}


@pytest.mark.parametrize("bad", [{"word_rule": "argmax"}, {"gesture_tolerance": 0.0}, {"gesture_tolerance": 1.5},
                                 {"gesture_prototypes": "postures"}])
def test_a_rule_the_scorer_does_not_know_is_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        scoring.Rules(**bad)
