"""Scoring a network's responses (docs/model.md#scoring).

Counting: the word at a step is the most active number unit if it exceeds the threshold, else
silence; a response is correct only if all steps match. Phonetic words (numbers.encoding: phonetic) are
read the same way in their own space: the nearest word, said if the output is nearer to it than to
silence by the threshold's measure (decode_words); for one-hot words that is exactly the rule above.
Gestures: each output is read as its nearest prototype (20 locations, base, zero); a sequence scores the
share of the elements in its window that match. The default window is the first n+1 elements (the paper's
example, 3 of 10 = 30 %, divides by n; n+1 includes the first padding step: the network must also stop
pointing, or stay, correctly); a reading (docs/model.md#open-questions-and-readings) may choose another
(`scoring.gesture_window`). Both accuracies are taken over trigger-on sequences with n = 1..max_objects.

Rules the paper's text leaves open, each a key whose default is the rule above (docs/model.md#scoring):
how a word is read (`scoring.word_rule`), whether a gesture must be the nearest prototype or within a
tolerance of its target (`scoring.gesture_tolerance`), among which prototypes (`scoring.gesture_prototypes`),
and which sequences are scored (`scoring.empty_set`,
the trigger-on sequences with no object; `scoring.trigger_off`, the trigger-off ones).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from countgrid.choices import (  # noqa: F401 - the scores and rules, by name
    GESTURE_PROTOTYPES,
    GESTURE_WINDOWS,
    MEASURES,
    WORD_RULES,
)
from countgrid.model.words import NUMBER_WORDS, Vocabulary

SILENCE = 0


# The rules added after the score key's first fields; each enters the key only where it is not its default.
NEW_RULES = ("word_rule", "gesture_tolerance", "gesture_prototypes", "empty_set", "trigger_off")


@dataclass(frozen=True)
class Rules:
    """How responses are scored: the config's `scoring` keys."""

    word_threshold: float = 0.5
    gesture_window: str = "n_plus_1"
    word_rule: str = "most_active"  # WORD_RULES
    # None: a gesture is right if its nearest prototype is the target's; a number t: if it lies within t times
    # the distance from the target's prototype to the nearest other prototype (0.5: half-way to it)
    gesture_tolerance: float | None = None
    # all: a gesture is read among the 22 prototypes; targets: among those due at some scored step
    gesture_prototypes: str = "all"
    empty_set: bool = False  # also score the trigger-on sequences with n = 0 (the network must stay silent)
    trigger_off: bool = False  # also score the trigger-off sequences (silence, the padding's gesture)

    def __post_init__(self):
        if self.gesture_window not in GESTURE_WINDOWS:
            raise ValueError(f"gesture_window {self.gesture_window!r}; allowed: {', '.join(GESTURE_WINDOWS)}")
        if self.word_rule not in WORD_RULES:
            raise ValueError(f"word_rule {self.word_rule!r}; allowed: {', '.join(WORD_RULES)}")
        if self.gesture_prototypes not in GESTURE_PROTOTYPES:
            raise ValueError(f"gesture_prototypes {self.gesture_prototypes!r}; "
                             f"allowed: {', '.join(GESTURE_PROTOTYPES)}")
        if self.gesture_tolerance is not None and not 0 < self.gesture_tolerance <= 1:
            raise ValueError(f"gesture_tolerance {self.gesture_tolerance!r}; allowed: null or a number in (0, 1]")

    def changed(self) -> dict:
        """The rules added since the score key's fields were fixed, where they differ from their defaults:
        a score under the default rules keeps the key it always had."""
        default = Rules()
        return {name: getattr(self, name) for name in NEW_RULES
                if getattr(self, name) != getattr(default, name)}


NO_WORD = -1  # every_unit: more than one unit above the threshold, which no target is


def decode_words(numbers: np.ndarray, threshold: float = 0.5, words: Vocabulary | None = None,
                 rule: str = "most_active") -> np.ndarray:
    """[..., T, units] activations -> [..., T] words (1..10), 0 for silence.

    One-hot (words None): the most active unit, if it exceeds the threshold; under rule every_unit, the
    one unit above the threshold (silence if none is, NO_WORD if several are). Phonetic: the nearest word w
    (Euclidean), said if the output o's projection on it, o.w / |w|^2, exceeds the threshold: at 0.5, if o
    is nearer to w than to silence (the zero vector). With one-hot vectors both rules are the same rule."""
    if words is None and rule == "every_unit":
        above = numbers > threshold
        on = above.sum(axis=-1)
        return np.where(on == 1, above.argmax(axis=-1) + 1, np.where(on == 0, SILENCE, NO_WORD))
    if words is None:
        best = numbers.argmax(axis=-1)
        return np.where(numbers.max(axis=-1) > threshold, best + 1, SILENCE)
    vectors = words.vectors
    dots = numbers @ vectors.T  # [..., T, 10]
    norms = (vectors**2).sum(axis=-1)
    best = (norms - 2 * dots).argmin(axis=-1)  # |o - w|^2 without |o|^2, the same for every word
    projection = np.take_along_axis(dots, best[..., None], axis=-1)[..., 0] / norms[best]
    return np.where(projection > threshold, best + 1, SILENCE)


def target_words(objects: np.ndarray, trigger: np.ndarray, steps: int) -> np.ndarray:
    """[S] n and trigger -> [S, T] target words: 1..n then silence when the trigger is on."""
    step = np.arange(steps)[None, :]
    on = (trigger[:, None] > 0) & (step < objects[:, None])
    return np.where(on, step + 1, SILENCE)


def counted(objects: np.ndarray, trigger: np.ndarray, rules: Rules = Rules()) -> np.ndarray:
    """Which sequences are scored: trigger on and at least one object; with rules.empty_set also trigger on
    and none, with rules.trigger_off also every trigger-off sequence."""
    on = trigger > 0
    return (on & (objects >= (0 if rules.empty_set else 1))) | (~on if rules.trigger_off else False)


def counting_correct(words: np.ndarray, objects: np.ndarray, trigger: np.ndarray) -> np.ndarray:
    """[..., S, T] decoded words -> [..., S] whether each whole response is right."""
    return (words == target_words(objects, trigger, words.shape[-1])).all(axis=-1)


def within_tolerance(gestures: np.ndarray, target_index: np.ndarray, prototypes: np.ndarray,
                     tolerance: float, candidates: np.ndarray | None = None) -> np.ndarray:
    """[..., 3] gesture outputs and [...] target prototype indices -> [...] whether each output lies within
    `tolerance` times the distance from its target's prototype to the nearest other prototype (of the
    `candidates` indices, default all; False where the output is not finite)."""
    gaps = np.sqrt(((prototypes[:, None] - prototypes[None]) ** 2).sum(axis=-1))
    np.fill_diagonal(gaps, np.inf)
    others = gaps if candidates is None else gaps[:, candidates]
    radius = tolerance * others.min(axis=1)  # [prototypes]
    distance = np.sqrt(((gestures - prototypes[target_index]) ** 2).sum(axis=-1))
    return distance <= radius[target_index]


def nearest_prototype(gestures: np.ndarray, prototypes: np.ndarray) -> np.ndarray:
    """[..., 3] gesture outputs -> [...] index of the nearest prototype (Euclidean; the first of equals, and
    0 where the output is not finite, as argmin over all distances at once).

    One prototype at a time: all distances at once were a [..., prototypes, 3] float64 temporary, about
    100 MB for a population's 50 test sets, and most of its evaluation time."""
    gestures = np.asarray(gestures, dtype=np.result_type(gestures, prototypes))

    def distance(prototype):
        d = (gestures[..., 0] - prototype[0]) ** 2  # summed in the order sum(axis=-1) adds
        for c in range(1, len(prototype)):
            d += (gestures[..., c] - prototype[c]) ** 2
        return d

    nearest, best = distance(prototypes[0]), np.zeros(gestures.shape[:-1], dtype=np.intp)
    for j in range(1, len(prototypes)):
        d = distance(prototypes[j])
        closer = d < nearest  # strictly: the first of equals stays, and NaN is never closer
        best[closer] = j
        np.copyto(nearest, d, where=closer)
    return best


def read_gestures(gestures: np.ndarray, target_index: np.ndarray, prototypes: np.ndarray, rules: Rules,
                  due: np.ndarray) -> np.ndarray:
    """[..., S, T, 3] gesture outputs -> [..., S, T] the prototype each is read as, or -1 for none (within a
    tolerance: the target's where the output is near enough to it). Under gesture_prototypes=targets only the
    prototypes due at some scored step (`due` [..., S, T]) are candidates."""
    candidates = np.unique(target_index[due]) if rules.gesture_prototypes == "targets" else None
    if rules.gesture_tolerance is not None:
        near = within_tolerance(gestures, target_index, prototypes, rules.gesture_tolerance, candidates)
        return np.where(near, target_index, -1)
    if candidates is None:
        return nearest_prototype(gestures, prototypes)
    return candidates[nearest_prototype(gestures, prototypes[candidates])]


def gesture_window(target_index: np.ndarray, objects: np.ndarray, locations: int, window: str) -> np.ndarray:
    """[..., S, T] target prototype indices -> [..., S, T] which steps the gesture score counts."""
    steps = np.arange(target_index.shape[-1])
    if window == "all":
        return np.ones(target_index.shape, dtype=bool)
    first = steps < objects[:, None] + (0 if window == "n" else 1)  # [S, T]
    if window == "pointing":
        return first & (target_index < locations)  # prototypes 0..locations-1 are the locations
    return np.broadcast_to(first, target_index.shape)


def gesture_share(read: np.ndarray, target_index: np.ndarray, objects: np.ndarray, locations: int,
                  window: str = "n_plus_1") -> np.ndarray:
    """[..., S, T] read and target prototype indices -> [..., S] share correct of the steps in the window
    (0 for a sequence with none, e.g. trigger off under `pointing`: such sequences are never scored)."""
    counted_steps = gesture_window(target_index, objects, locations, window)
    hits = (read == target_index) & counted_steps
    return hits.sum(axis=-1) / np.maximum(counted_steps.sum(axis=-1), 1)


def by_objects(per_sequence: np.ndarray, objects: np.ndarray, mask: np.ndarray, max_objects: int) -> np.ndarray:
    """[..., S] -> [..., max_objects] mean over the scored sequences with n = 1..max_objects (NaN for an
    n that has no sequence, as in recitation)."""
    cols = []
    for n in range(1, max_objects + 1):
        pick = mask & (objects == n)
        cols.append(per_sequence[..., pick].mean(axis=-1) if pick.any() else np.full(per_sequence.shape[:-1], np.nan))
    return np.stack(cols, axis=-1)


ERRORS = ("silent", "stopped_early", "counted_past", "swapped_similar_word", "repeated_word", "skipped_word",
          "mistimed")
SWAPPED = "swapped_similar_word"  # possible only where some words are more alike than others (phonetic)


def error_kind(words: np.ndarray, n: int, similar: np.ndarray | None = None) -> str | None:
    """What kind of mistake a counting response is (None if it is correct), as children's studies report:
    silent; stopped early (1..m, m < n); counted past n (1..m, m > n); swapped a similar word (a word at
    each of the n steps, every wrong one similar to the word due: `similar` [11, 11], Vocabulary.similar);
    repeated a word; skipped (or otherwise mis-ordered) a word; mistimed (the right words with a silent
    step inside)."""
    steps = len(words)
    target = np.where(np.arange(steps) < n, np.arange(steps) + 1, SILENCE)
    if (words == target).all():
        return None
    said = [int(w) for w in words if w != SILENCE]
    if not said:
        return "silent"
    wrong = words != target
    if similar is not None and ((words != SILENCE) == (target != SILENCE)).all() \
            and similar[target[wrong], words[wrong]].all():
        return SWAPPED
    counting_on = said == list(range(1, len(said) + 1))
    if counting_on and len(said) < n:
        return "stopped_early"
    if counting_on and len(said) > n:
        return "counted_past"
    if counting_on:
        return "mistimed"
    return "repeated_word" if len(set(said)) < len(said) else "skipped_word"


def error_counts(words: np.ndarray, objects: np.ndarray, trigger: np.ndarray,
                 similar: np.ndarray | None = None, rules: Rules = Rules()) -> np.ndarray:
    """[P, S, T] decoded words -> [P, len(ERRORS)] numbers of scored responses of each error kind (a
    trigger-off response is due silence, as for n = 0)."""
    mask = counted(objects, trigger, rules)
    due = np.where(trigger > 0, objects, 0)
    counts = np.zeros((words.shape[0], len(ERRORS)), dtype=int)
    steps = np.arange(words.shape[-1])
    target = np.where(steps < due[:, None], steps + 1, SILENCE)  # [S, T], as error_kind has it
    # only a wrong response has a kind: classify those alone (most responses are right, and one call a
    # response was most of a rescoring's time)
    for p, s in zip(*np.nonzero((words != target).any(axis=-1) & mask)):
        kind = error_kind(words[p, s], int(due[s]), similar)
        if kind is not None:
            counts[p, ERRORS.index(kind)] += 1
    return counts


def confusion_column(due: int, said: int) -> str:
    """results.csv's column of how often word `due` came out as `said` (0: silence), phonetic runs only."""
    return f"said_{due}_as_{said}"


def confusions(words: np.ndarray, objects: np.ndarray, trigger: np.ndarray) -> np.ndarray:
    """[P, S, T] decoded words -> [P, 10, 11] how often, at the steps where word d is due (trigger on, step
    d - 1 < n), the network said s (column 0: silence; column d: the word due)."""
    target = target_words(objects, trigger, words.shape[-1])  # [S, T]
    due = target != SILENCE
    out = np.zeros((words.shape[0], NUMBER_WORDS, NUMBER_WORDS + 1), dtype=int)
    for p in range(words.shape[0]):
        np.add.at(out[p], (target[due] - 1, words[p][due]), 1)
    return out


def synchrony(outputs: dict[str, np.ndarray], gesture_index: np.ndarray, objects: np.ndarray, trigger: np.ndarray,
              prototypes: np.ndarray, substeps: int, threshold: float = 0.5,
              vocabulary: Vocabulary | None = None, rule: str = "most_active") -> np.ndarray:
    """[P] the mean lag, in substeps, from the gesture output reaching a pointing step's target to the
    number word of that step being said (positive: the word comes after the gesture), over the pointing
    steps (trigger on, t < n) where both happen within the step; NaN for a network with no such step.

    outputs: both blocks at every substep [P, S, T x substeps, units]; gesture_index [P, S, T] per step."""
    P, S = gesture_index.shape[:2]
    T = gesture_index.shape[2]
    words = decode_words(outputs["numbers"], threshold, vocabulary, rule).reshape(P, S, T, substeps)
    read = nearest_prototype(outputs["gestures"], prototypes).reshape(P, S, T, substeps)
    target = target_words(objects, trigger, T)  # [S, T]
    said = words == target[None, :, :, None]
    reached = read == gesture_index[..., None]
    both = (target != SILENCE)[None] & said.any(axis=-1) & reached.any(axis=-1)
    lag = np.where(both, said.argmax(axis=-1) - reached.argmax(axis=-1), 0).sum(axis=(1, 2))
    pairs = both.sum(axis=(1, 2))
    return np.where(pairs > 0, lag / np.maximum(pairs, 1), np.nan)


def score(
    outputs: dict[str, np.ndarray],
    gesture_index: np.ndarray,
    objects: np.ndarray,
    trigger: np.ndarray,
    prototypes: np.ndarray,
    max_objects: int,
    rules: Rules = Rules(),
    vocabulary: Vocabulary | None = None,
) -> dict[str, np.ndarray]:
    """Scores in percent, per network: counting, gestures [P] and their by-n profiles [P, max_objects];
    the counting errors by kind, and with phonetic words (a vocabulary) the word confusions [P, 10, 11].

    outputs: block -> [P, S, T, units] over all test sequences; gesture_index [P, S, T]; objects and
    trigger [S]. Blocks a network does not have are absent from the result.
    """
    mask = counted(objects, trigger, rules)
    profile = mask & (trigger > 0)  # the by-n profiles: trigger-on responses whatever else is scored
    result = {}
    if "numbers" in outputs:
        words = decode_words(outputs["numbers"], rules.word_threshold, vocabulary, rules.word_rule)
        correct = counting_correct(words, objects, trigger).astype(float)
        result["counting"] = 100 * correct[..., mask].mean(axis=-1)
        result["counting_by_n"] = 100 * by_objects(correct, objects, profile, max_objects)
        similar = None if vocabulary is None else vocabulary.similar()
        result["errors"] = error_counts(words, objects, trigger, similar, rules)
        result["responses"] = int(mask.sum())
        if vocabulary is not None:
            result["confusions"] = confusions(words[..., mask, :], objects[mask], trigger[mask])
    if "gestures" in outputs:
        locations = len(prototypes) - 2
        window = np.broadcast_to(gesture_window(gesture_index, objects, locations, rules.gesture_window),
                                 gesture_index.shape)
        # a sequence whose window holds no step (`pointing`: n = 0, trigger off) is not a gesture response
        scored = mask & window.any(axis=-1).reshape(-1, len(objects)).any(axis=0)
        read = read_gestures(outputs["gestures"], gesture_index, prototypes, rules, window & scored[:, None])
        share = gesture_share(read, gesture_index, objects, locations, rules.gesture_window)
        result["gestures"] = 100 * share[..., scored].mean(axis=-1)
        result["gestures_by_n"] = 100 * by_objects(share, objects, scored & profile, max_objects)
    return result
