"""Sub-epochs: the 22 sequences of one Adam step (docs/model.md#the-sub-epoch), drawn vectorised.

A sub-epoch holds, for every number of objects n = 0..max_objects, a trigger-off and a trigger-on
sequence that share the same random locations. Only the locations are random, so a draw is one
uniform array per sub-epoch; everything else (trigger, number targets) is fixed by n and the trigger.
Gesture targets are kept as prototype indices into the gesture table (20 locations, base, zero),
which is also what the scorer compares against.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from countgrid.model.visual import DRAWS, CameraMaps, camera_stream
from countgrid.model.words import NUMBER_WORDS, Vocabulary

GESTURE_DIMS = 3


class TableError(ValueError):
    """A gesture table that cannot serve as the prototypes; the message says what is wrong."""


@dataclass(frozen=True)
class GestureTable:
    """Gesture prototypes in PCA space: rows 0..L-1 the locations (left to right), L the base, L+1 zero."""

    prototypes: np.ndarray  # [L + 2, 3], row-major
    checksum: str

    def __post_init__(self):
        # Row-major whatever the source: a table read by pandas comes column-major, and a prototype row
        # must be contiguous where it is handed on by address (the loop's start, to the compiled core).
        object.__setattr__(self, "prototypes", np.ascontiguousarray(self.prototypes, dtype=float))

    @property
    def locations(self) -> int:
        return self.prototypes.shape[0] - 2

    @property
    def base_index(self) -> int:
        return self.locations

    @property
    def zero_index(self) -> int:
        return self.locations + 1

    def loop_start_index(self, gesture_pad: str, start: str = "pad") -> int:
        """The gesture the Jordan loop sees at t = 0 (model.loop_start): the trigger-off gesture of that
        padding (pad), or the zero gesture (zero), which is the same under stay."""
        return self.zero_index if gesture_pad == "stay" or start == "zero" else self.base_index

    @classmethod
    def from_csv(cls, path: str | Path | None = None, scale: float = 1.0) -> GestureTable:
        """Read a postures table (rows loc00.., base; columns pc1..pc3); None reads the shipped robot table.

        `scale` multiplies every PCA score (the zero prototype stays zero); the checksum, which keys stored
        results, covers it, and is the file's own checksum at scale 1. A table that cannot serve as
        prototypes raises TableError saying what is wrong.
        """
        name = str(path) if path is not None else "postures.csv"
        if path is None:
            text = resources.files("countgrid.robot").joinpath("postures.csv").read_text()
        else:
            try:
                text = Path(path).read_text()
            except (OSError, UnicodeDecodeError) as error:
                raise TableError(f"cannot read {name}: {getattr(error, 'strerror', None) or error}") from None
        try:
            frame = pd.read_csv(pd.io.common.StringIO(text), comment="#", index_col=0)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as error:
            raise TableError(f"{name} is not a CSV table ({str(error).splitlines()[0]})") from None
        pcs = [f"pc{i}" for i in range(1, GESTURE_DIMS + 1)]
        if missing := [c for c in pcs if c not in frame.columns]:
            raise TableError(f"{name} lacks the column(s) {', '.join(missing)} (it needs pc1..pc{GESTURE_DIMS}, "
                             "one row per location and a 'base' row)")
        if "base" not in frame.index:
            raise TableError(f"{name} has no 'base' row (the home posture's gesture)")
        values = frame[pcs].apply(pd.to_numeric, errors="coerce")
        finite = np.isfinite(values.to_numpy(float)).all(axis=1)
        if not finite.all():
            raise TableError(f"{name}: row {values.index[~finite][0]!r} has a value that is not a finite number")
        locations = values.drop(index="base").to_numpy(float)
        base = values.loc[["base"]].to_numpy(float)
        prototypes = scale * np.vstack([locations, base, np.zeros((1, GESTURE_DIMS))])
        if len(np.unique(prototypes, axis=0)) < len(prototypes):
            raise TableError(f"{name}: two prototypes coincide (the locations, the base and the zero gesture "
                             "must all differ, or a gesture cannot be read back)")
        identity = text if scale == 1 else f"{text}\nscale={float(scale)!r}"
        return cls(prototypes, hashlib.sha256(identity.encode()).hexdigest()[:16])

    @classmethod
    def from_array(cls, locations: np.ndarray, base: np.ndarray) -> GestureTable:
        prototypes = np.vstack([locations, np.reshape(base, (1, -1)), np.zeros((1, locations.shape[1]))])
        return cls(prototypes, hashlib.sha256(prototypes.tobytes()).hexdigest()[:16])


@dataclass(frozen=True)
class Layout:
    """The fixed part of every sub-epoch: which sequence has which n and trigger."""

    steps: int
    max_objects: int
    locations: int
    gesture_pad: str  # "stay" | "base"
    # Recitation (Stage 1A): only the pair with n = max_objects, i.e. silence, and the trigger-on
    # sequence saying 1..max_objects then silence.
    recitation: bool = False
    # Network steps per step of a sequence (train.substeps): inputs held and targets repeated over them,
    # a step scored at its last.
    substeps: int = 1
    # The number words' targets (numbers.encoding: phonetic): each word's feature vector; None is one unit
    # per word.
    words: Vocabulary | None = None
    # The visual maps from the robot's camera (visual.source: camera); None is the ideal map.
    camera: CameraMaps | None = None
    # The Jordan loop's input at t = 0 (model.loop_start): the padding's trigger-off gesture, or zero.
    loop_start: str = "pad"

    def loop_starts_at_zero(self) -> bool:
        """Whether model.loop_start changes the loop's first input from the padding's (only under base)."""
        return self.loop_start == "zero" and self.gesture_pad != "stay"

    @property
    def counts(self) -> np.ndarray:
        """The numbers of objects of a sub-epoch, one off/on pair each."""
        return np.array([self.max_objects]) if self.recitation else np.arange(self.max_objects + 1)

    @property
    def sequences(self) -> int:
        return 2 * len(self.counts)

    @property
    def objects(self) -> np.ndarray:
        """n of each sequence: 0, 0, 1, 1, ..., max_objects, max_objects."""
        return np.repeat(self.counts, 2)

    @property
    def trigger(self) -> np.ndarray:
        """Trigger of each sequence: off, on, off, on, ..."""
        return np.tile([0.0, 1.0], len(self.counts))

    def held(self, per_step: np.ndarray, axis: int) -> np.ndarray:
        """An array with one entry per step along `axis`, each held for the layout's substeps."""
        return per_step if self.substeps == 1 else np.repeat(per_step, self.substeps, axis=axis)

    def number_targets(self) -> np.ndarray:
        """[S, T, units]: word k at step k-1 for k = 1..n when the trigger is on (one-hot, or word k's
        feature vector), silence (all zero) elsewhere."""
        return _number_targets(self).copy()


@functools.lru_cache(maxsize=32)
def _number_targets(layout: Layout) -> np.ndarray:
    # Fixed by the layout; cached because every batch (the reference trainer's too) asks for it.
    targets = np.zeros((layout.sequences, layout.steps, NUMBER_WORDS))
    for s, (n, trig) in enumerate(zip(layout.objects, layout.trigger)):
        if trig:
            targets[s, np.arange(n), np.arange(n)] = 1.0
    return targets if layout.words is None else targets @ layout.words.vectors


@dataclass
class SubEpochs:
    """A stack of C sub-epochs of one repetition (or [C, P, ...] once stacked over a population)."""

    visual: np.ndarray  # [..., S, L]
    gesture_index: np.ndarray  # [..., S, T] prototype index of the gesture target at each step

    def __getitem__(self, item) -> SubEpochs:
        return SubEpochs(self.visual[item], self.gesture_index[item])

    @staticmethod
    def stack(parts: list[SubEpochs], axis: int = 1) -> SubEpochs:
        return SubEpochs(
            np.stack([p.visual for p in parts], axis=axis),
            np.stack([p.gesture_index for p in parts], axis=axis),
        )


def draw_sub_epochs(rng: np.random.Generator, layout: Layout, count: int,
                    camera_rng: np.random.Generator | None = None) -> SubEpochs:
    """Draw `count` sub-epochs at once: for every n, n distinct random locations, taken left to right.
    A camera that draws (jitter, noise) takes its uniforms from camera_rng (default: the stream's own,
    visual.camera_stream), in the same fixed shape."""
    n_values = len(layout.counts)
    L, T = layout.locations, layout.steps
    # One uniform per (sub-epoch, n, location): the n smallest pick the locations. Consuming the stream
    # in this fixed shape keeps chunked draws identical to one long draw.
    uniforms = rng.random((count, n_values, L))
    n = layout.counts[None, :, None]
    # the n smallest uniforms of each row are the chosen locations (rows of 20 distinct doubles: no ties)
    nth = np.take_along_axis(np.sort(uniforms, axis=-1), np.maximum(n - 1, 0), axis=-1)
    chosen = (uniforms <= nth) & (n > 0)  # [C, N, L]
    # Sequence 2i is trigger-off, 2i+1 trigger-on, both with n = counts[i] and the same locations.
    visual = np.empty((count, n_values, 2, L))
    if layout.camera is None:
        np.divide(chosen, np.maximum(n, 1), out=visual[:, :, 0])
    else:
        extra = None
        if layout.camera.random:
            extra = (camera_rng or camera_stream(rng)).random((count, n_values, L, DRAWS))
        visual[:, :, 0] = layout.camera.compose(chosen, extra)
    visual[:, :, 1] = visual[:, :, 0]
    # The chosen locations left to right: nonzero lists them row by row in order of location, and row i
    # holds exactly counts[i] of them, so the k-th of row i of every sub-epoch sits at a fixed place.
    row = np.repeat(np.arange(n_values), layout.counts)
    kth = np.concatenate([np.arange(k) for k in layout.counts])
    located = (np.flatnonzero(chosen) % L).reshape(count, len(row))
    base, zero = L, L + 1
    gesture_index = np.empty((count, n_values, 2, T), dtype=np.int64)
    if layout.gesture_pad == "stay":  # the last chosen location held; trigger off or no object: zero
        gesture_index[:, :, 0] = zero
        gesture_index[:, :, 1] = zero
        some = np.flatnonzero(layout.counts > 0)
        last = np.cumsum(layout.counts)[some] - 1
        gesture_index[:, some, 1] = located[:, last, None]
    else:
        gesture_index[:] = base
    due = kth < T  # a step beyond the sequence's last takes none
    gesture_index[:, row[due], 1, kth[due]] = located[:, due]
    visual = visual.reshape(count, 2 * n_values, L)
    gesture_index = gesture_index.reshape(count, 2 * n_values, T)
    return SubEpochs(visual, gesture_index)


class SubEpochStream:
    """The training stream of one repetition: a fresh sub-epoch every step, drawn `chunk` at a time."""

    def __init__(self, rng: np.random.Generator, layout: Layout, chunk: int):
        self.rng, self.layout, self.chunk = rng, layout, chunk
        self.camera_rng = camera_stream(rng) if layout.camera is not None and layout.camera.random else None
        self._buffer: SubEpochs | None = None
        self._next = 0

    def skip(self, count: int) -> None:
        """Advance past `count` sub-epochs, leaving the stream exactly where taking them would. Whole chunks
        are skipped by advancing the generator past the uniforms they would draw (one 64-bit output per
        double, draw_sub_epochs' only use of it), so resuming a late state costs no drawing."""
        left = len(self._buffer.visual) - self._next if self._buffer is not None else 0
        if count <= left:
            self._next += count
            return
        count -= left
        whole, rest = divmod(count, self.chunk)
        per_sub_epoch = len(self.layout.counts) * self.layout.locations
        self.rng.bit_generator.advance(whole * self.chunk * per_sub_epoch)
        if self.camera_rng is not None:
            self.camera_rng.bit_generator.advance(whole * self.chunk * per_sub_epoch * DRAWS)
        self._buffer, self._next = None, 0
        if rest:
            self.take(rest)

    def take(self, count: int) -> SubEpochs:
        parts = []
        while count > 0:
            if self._buffer is None or self._next == len(self._buffer.visual):
                self._buffer, self._next = draw_sub_epochs(self.rng, self.layout, self.chunk, self.camera_rng), 0
            k = min(count, len(self._buffer.visual) - self._next)
            parts.append(self._buffer[self._next : self._next + k])
            self._next += k
            count -= k
        if len(parts) == 1:
            return parts[0]
        return SubEpochs(
            np.concatenate([p.visual for p in parts]), np.concatenate([p.gesture_index for p in parts])
        )
