"""The number words one..ten as the network says them: one unit per word (docs/model.md#the-network), or a vector of
phonological features (`numbers.encoding: phonetic`, the paper's future work: words "more similar to
names used in human language", which "could be swapped").

A phonetic vocabulary is read from a word table (conf/words/english.yaml documents the format and its
sources): each word's phonemes, each phoneme's IPA segments, each segment's features, and which features
the three slots of a word (onset, nucleus, coda) carry. The vector of a word is the slots' features side
by side, 1 where any segment of the slot has the feature. Silence is the all-zero vector, as in one-hot.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

if TYPE_CHECKING:
    import numpy as np

NUMBER_WORDS = 10
ENCODINGS = ("one_hot", "phonetic")
SLOTS = ("onset", "nucleus", "coda")
TABLE_KEYS = ("name", "words", "phonemes", "unstressed", "segments", "slots")
VOWEL = "syl"  # a segment with this feature is a vowel (PanPhon's syllabic)


class WordsError(ValueError):
    """A word table that cannot give the number words their vectors; the message says what is wrong."""


@dataclass(frozen=True)
class Vocabulary:
    """The number words of a phonetic encoding: names in counting order and their feature vectors."""

    name: str
    words: tuple[str, ...]
    units: tuple[str, ...]  # output unit names, "slot:feature"
    code: tuple[tuple[int, ...], ...]  # [words][units] 0/1

    @property
    def vectors(self) -> np.ndarray:
        """[10, units] the target of each word (row k-1: word k)."""
        import numpy as np  # here, not at the top: checking a config loads a table without numpy

        return np.array(self.code, dtype=float)

    def distances(self) -> np.ndarray:
        """[11, 11] Euclidean distances between silence (index 0, the zero vector) and the words 1..10."""
        import numpy as np

        points = np.vstack([np.zeros(len(self.units)), self.vectors])
        return np.sqrt(((points[:, None] - points[None]) ** 2).sum(axis=-1))

    def similar(self) -> np.ndarray:
        """[11, 11] which pairs of different words are similar: nearer than the median distance between two
        different words (silence is similar to nothing). Equidistant words (one-hot) are never similar."""
        import numpy as np

        d = self.distances()
        words = d[1:, 1:]
        median = np.median(words[~np.eye(len(words), dtype=bool)])
        out = np.zeros_like(d, dtype=bool)
        out[1:, 1:] = (words < median) & ~np.eye(len(words), dtype=bool)
        return out

    @property
    def checksum(self) -> str:
        return hashlib.sha256(json.dumps([self.words, self.units, self.code]).encode()).hexdigest()[:16]


def one_hot() -> Vocabulary:
    """The one-hot words: one unit per word (what the one-hot encoding trains; its distances are all equal)."""
    names = tuple(str(k) for k in range(1, NUMBER_WORDS + 1))
    return Vocabulary("one_hot", names, names, tuple(tuple(int(i == k) for i in range(NUMBER_WORDS))
                                                     for k in range(NUMBER_WORDS)))


def table_path(words: str, conf_dir: str | Path) -> Path:
    """A table's file: a name of conf/words/ (english), else a path."""
    shipped = Path(conf_dir) / "words" / f"{words}.yaml"
    return shipped if shipped.is_file() and "/" not in words else Path(words)


def load(path: Path) -> Vocabulary:
    """Read and check a word table; WordsError names the file and what is wrong."""
    try:
        table = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise WordsError(f"cannot read {path}: {getattr(error, 'strerror', None) or error}") from None
    except yaml.YAMLError as error:
        raise WordsError(f"{path} is not YAML ({str(error).splitlines()[0]})") from None
    if not isinstance(table, dict):
        raise WordsError(f"{path}: a word table is a mapping with keys {', '.join(TABLE_KEYS)}")
    if unknown := sorted(set(table) - set(TABLE_KEYS)):
        raise WordsError(f"{path}: unknown key {unknown[0]!r}; allowed keys: {', '.join(TABLE_KEYS)}")
    for key, kind in (("words", dict), ("phonemes", dict), ("segments", dict), ("slots", dict)):
        if not isinstance(table.get(key), kind) or not table[key]:
            raise WordsError(f"{path}: {key} must be a non-empty mapping")
    return _vocabulary(path, table)


def _vocabulary(path: Path, table: dict) -> Vocabulary:
    words = table["words"]
    if len(words) != NUMBER_WORDS:
        raise WordsError(f"{path}: words lists {len(words)} words; it must list {NUMBER_WORDS}, one per number "
                         f"1..{NUMBER_WORDS} in counting order")
    slots = table["slots"]
    if sorted(slots) != sorted(SLOTS):
        raise WordsError(f"{path}: slots must give the features of {', '.join(SLOTS)} (it has {', '.join(slots)})")
    segments = {str(k): set(_names(path, f"segments.{k}", v)) for k, v in table["segments"].items()}
    known = set().union(*segments.values())
    units = []
    for slot in SLOTS:
        for feature in _names(path, f"slots.{slot}", slots[slot]):
            if feature not in known:
                raise WordsError(f"{path}: slots.{slot} names {feature!r}, a feature no segment has")
            units.append(f"{slot}:{feature}")
    code = []
    for word, spoken in words.items():
        parts = _slots(path, str(word), str(spoken).split(), table, segments)
        code.append(tuple(int(bool(parts[slot] & {feature}))
                          for slot, feature in (unit.split(":") for unit in units)))
    if empty := [str(w) for w, c in zip(words, code) if not any(c)]:
        raise WordsError(f"{path}: the word {empty[0]!r} has no feature of its slots: it would be silence")
    if len(set(code)) < len(code):
        same = [str(w) for w, c in zip(words, code) if code.count(c) > 1]
        raise WordsError(f"{path}: the words {' and '.join(same)} get the same vector; add a feature that tells "
                         "them apart to slots")
    return Vocabulary(str(table.get("name", path.stem)), tuple(str(w) for w in words), tuple(units), tuple(code))


def _names(path: Path, key: str, value) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise WordsError(f"{path}: {key} must be a list of feature names")
    return value


def _split(ipa: str, segments: dict) -> list[str]:
    """An IPA string as the table's segments, longest first (a diphthong is two)."""
    out, rest = [], ipa
    while rest:
        match = next((rest[:n] for n in range(len(rest), 0, -1) if rest[:n] in segments), None)
        if match is None:
            raise KeyError(rest)
        out.append(match)
        rest = rest[len(match):]
    return out


def _slots(path: Path, word: str, phonemes: list[str], table: dict, segments: dict) -> dict[str, set[str]]:
    """A word's features in each slot: the onset before its primary-stressed vowel (else its first vowel),
    the nucleus, and the consonants of the coda after it."""
    spoken = []  # (segments' features, is a vowel, primary stress)
    for phoneme in phonemes:
        symbol, stress = phoneme.rstrip("012"), phoneme[len(phoneme.rstrip("012")):]
        ipa = (table.get("unstressed") or {}).get(symbol) if stress == "0" else None
        ipa = ipa or table["phonemes"].get(symbol)
        if ipa is None:
            raise WordsError(f"{path}: the phoneme {symbol!r} of {word!r} is not in phonemes")
        try:
            parts = _split(str(ipa), segments)
        except KeyError as missing:
            raise WordsError(f"{path}: the segment {missing.args[0]!r} of {symbol} ({ipa}) is not in segments") \
                from None
        features = set().union(*(segments[s] for s in parts))
        spoken.append((features, VOWEL in features, stress == "1"))
    vowels = [i for i, (_, vowel, _) in enumerate(spoken) if vowel]
    if not vowels:
        raise WordsError(f"{path}: {word!r} has no vowel (a segment with {VOWEL!r}) to be its nucleus")
    nucleus = next((i for i in vowels if spoken[i][2]), vowels[0])

    def union(items):
        return set().union(*(f for f, vowel, _ in items if not vowel))

    return {"onset": union(spoken[:nucleus]), "nucleus": spoken[nucleus][0], "coda": union(spoken[nucleus + 1:])}
