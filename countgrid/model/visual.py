"""The visual input of a sub-epoch from the camera (visual.source: camera): each scene's 20-unit map
composed from what the robot's eye saw of each object alone (countgrid.robot.camera renders them once).

The ideal map puts 1/n at each object's location (docs/model.md#sequences-and-targets); the camera's
puts there the share of the
scene's object pixels in that location's image region, which is near 1/n and varies with perspective,
jitter and noise. Both are L1-normalised; a scene without objects is all zero (plus noise).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtri

# Uniform doubles the camera consumes per (sub-epoch, n, location): which jitter position, and the noise.
DRAWS = 2


@dataclass(frozen=True, eq=False)
class CameraMaps:
    """counts [L, J, L]: the pixels of an object at location l, jitter position j, in each region; noise, the SD
    of the Gaussian noise added to each unit of a normalised map."""

    counts: np.ndarray  # keyed by the checksum (countgrid.runs.keys)
    noise: float
    checksum: str

    @classmethod
    def of(cls, counts: np.ndarray, noise: float) -> CameraMaps:
        return cls(counts, noise, hashlib.sha256(counts.tobytes()).hexdigest()[:16])

    def __hash__(self):  # a Layout holding it stays hashable (its number targets are cached by layout)
        return hash((self.checksum, self.noise))

    def __eq__(self, other):
        return isinstance(other, CameraMaps) and (self.checksum, self.noise) == (other.checksum, other.noise)

    @property
    def random(self) -> bool:
        """Whether a map needs random draws (jitter positions to choose between, or noise)."""
        return self.counts.shape[1] > 1 or self.noise > 0

    def compose(self, chosen: np.ndarray, uniforms: np.ndarray | None) -> np.ndarray:
        """[..., L] which locations hold an object -> [..., L] the normalised maps; uniforms [..., L, DRAWS]
        (needed when `random`): each object's jitter position, and the noise of each unit."""
        J = self.counts.shape[1]
        if J == 1:
            pixels = chosen.astype(float) @ self.counts[:, 0, :]
        else:
            variant = np.minimum((uniforms[..., 0] * J).astype(int), J - 1)  # [..., L]
            per_object = self.counts[np.arange(chosen.shape[-1]), variant]  # [..., L (object), L (region)]
            pixels = (chosen[..., None] * per_object).sum(axis=-2)
        total = pixels.sum(axis=-1, keepdims=True)
        maps = pixels / np.where(total > 0, total, 1.0)
        if self.noise > 0:
            maps = maps + self.noise * ndtri(np.clip(uniforms[..., 1], 1e-12, 1 - 1e-12))
        return maps


def camera_stream(rng: np.random.Generator) -> np.random.Generator:
    """The camera's own generator beside a sub-epoch stream: the first child of the stream's seed sequence
    (written out, not spawned, so that asking twice gives the same), so the ideal map's stream is consumed
    as before and the camera's draws depend only on the stream."""
    seq = rng.bit_generator.seed_seq
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, 0))))
