"""docs/model.md#sequences-and-targets and #the-sub-epoch: one sequence and one sub-epoch."""

import numpy as np
import pytest

from countgrid.model.data import Layout, SubEpochStream, draw_sub_epochs
from countgrid.runs import keys


@pytest.fixture(params=["stay", "base"])
def layout(request):
    return Layout(steps=12, max_objects=10, locations=20, gesture_pad=request.param)


def test_a_sub_epoch_has_an_off_and_an_on_sequence_for_every_n(layout):
    assert layout.sequences == 22
    assert list(layout.objects) == [n for n in range(11) for _ in (0, 1)]
    assert list(layout.trigger) == [0.0, 1.0] * 11


def test_visual_input_marks_n_distinct_locations_normalised_to_one(layout):
    sub = draw_sub_epochs(np.random.default_rng(1), layout, 40)
    active = sub.visual > 0
    assert (active.sum(-1) == layout.objects).all()
    n = layout.objects
    sums = sub.visual.sum(-1)
    assert np.allclose(sums[:, n > 0], 1.0) and np.allclose(sums[:, n == 0], 0.0)
    assert np.allclose(sub.visual[sub.visual > 0], np.broadcast_to(1 / np.maximum(n, 1)[None, :, None],
                                                                   sub.visual.shape)[sub.visual > 0])


def test_trigger_off_twin_sees_the_same_objects(layout):
    sub = draw_sub_epochs(np.random.default_rng(2), layout, 10)
    assert np.array_equal(sub.visual[:, 0::2], sub.visual[:, 1::2])


def test_gestures_point_at_the_objects_left_to_right_then_pad(layout):
    sub = draw_sub_epochs(np.random.default_rng(3), layout, 30)
    base, zero = 20, 21
    for c in range(30):
        for s, (n, trig) in enumerate(zip(layout.objects, layout.trigger)):
            g = sub.gesture_index[c, s]
            if not trig:
                assert (g == (zero if layout.gesture_pad == "stay" else base)).all()
                continue
            locations = np.flatnonzero(sub.visual[c, s])
            assert list(g[:n]) == sorted(locations)
            if layout.gesture_pad == "base":
                assert (g[n:] == base).all()
            else:
                assert (g[n:] == (locations.max() if n else zero)).all()


def test_number_targets_say_one_to_n_then_silence(layout):
    targets = layout.number_targets()
    for s, (n, trig) in enumerate(zip(layout.objects, layout.trigger)):
        words = [int(np.argmax(t)) + 1 if t.any() else 0 for t in targets[s]]
        expected = list(range(1, n + 1)) + [0] * (12 - n) if trig else [0] * 12
        assert words == expected
        assert (targets[s].sum(-1) <= 1).all()


def test_chunked_stream_equals_one_long_draw(layout):
    long = draw_sub_epochs(keys.stream("c1/3", "train"), layout, 100)
    stream = SubEpochStream(keys.stream("c1/3", "train"), layout, chunk=7)
    parts = [stream.take(k) for k in (5, 30, 1, 64)]
    assert np.array_equal(np.concatenate([p.visual for p in parts]), long.visual)
    assert np.array_equal(np.concatenate([p.gesture_index for p in parts]), long.gesture_index)


def test_every_step_draws_fresh_locations(layout):
    sub = draw_sub_epochs(keys.stream("c1/0", "train"), layout, 50)
    assert len({sub.visual[c].tobytes() for c in range(50)}) == 50


def test_streams_depend_on_the_key_and_the_stream_only(layout):
    def first(key, name):
        return draw_sub_epochs(keys.stream(key, name), layout, 1).visual.tobytes()

    reference = first("a", "train")
    assert first("a", "train") == reference
    others = [first("b", "train"), first("a", "init"), first("a", "test"), first("a", "validation")]
    assert len(set(others + [reference])) == 5


@pytest.mark.parametrize("skipped", [0, 3, 7, 14, 21, 30])
def test_skipping_sub_epochs_leaves_the_stream_where_taking_them_would(layout, skipped):
    taken = SubEpochStream(keys.stream("c/1", "train"), layout, 7)
    taken.take(2)
    if skipped:
        taken.take(skipped)
    skipping = SubEpochStream(keys.stream("c/1", "train"), layout, 7)
    skipping.take(2)
    skipping.skip(skipped)
    a, b = taken.take(12), skipping.take(12)
    assert (a.visual == b.visual).all() and (a.gesture_index == b.gesture_index).all()
