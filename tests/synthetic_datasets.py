"""A synthetic demonstration dataset for the tests: a toy process with hidden 2-d skills, written
in the dataset format like a collected family's."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmark.artifacts.datasets import DATASETS_KIND
from benchmark.artifacts.store import ArtifactStore
from benchmark.datasets.format import Demonstrations, Episode, write_dataset


def write_synthetic_dataset(
    folder: Path | str,
    episodes: int,
    seed: int = 0,
    length: tuple[int, int] = (20, 31),
    obs_dim: int = 8,
) -> None:
    """A dataset folder from a toy process: each episode draws a hidden 2-d skill c; a_t =
    0.8·tanh(W [x_t, c]), x_{t+1} = x_t + 0.1·a_t[:3]; the observation is [x_t, sin 3x_t, 0, 0]
    (two constant entries). Every episode is stored as episode i of controller 0, successful.

    Args:
        folder: the dataset folder.
        episodes: how many episodes.
        seed: seeds the lengths, skills and start states.
        length: episode lengths are drawn uniformly from [low, high).
        obs_dim: observation size (entries past the sixth are 0).
    """
    weights = np.random.default_rng(12345).normal(0.0, 1.5, size=(5, 4))
    rng = np.random.default_rng(seed)
    lengths = rng.integers(length[0], length[1], size=episodes)
    kept = []
    for index, n in enumerate(lengths):
        obs = np.zeros((n, obs_dim), np.float32)
        act = np.zeros((n, 4), np.float32)
        c = rng.uniform(-1.0, 1.0, size=2)
        x = rng.uniform(-1.0, 1.0, size=3)
        for t in range(n):
            a = 0.8 * np.tanh(np.concatenate([x, c[:1]]) @ weights[:4] + c[1] * weights[4])
            obs[t, :6] = np.concatenate([x, np.sin(3 * x)])
            act[t] = a
            x = np.clip(x + 0.1 * a[:3], -2.0, 2.0)
        kept.append(Episode(index, 0, True, obs, act))
    meta = {"kind": "synthetic", "episodes": episodes, "seed": seed, "steps": int(lengths.sum())}
    write_dataset(folder, Demonstrations(kept, obs_dim, 4, meta), indent=None)


def synthetic_dataset(store: ArtifactStore, episodes: int, seed: int = 0) -> Path:
    """`write_synthetic_dataset` as a dataset artifact of `store`."""
    key = {"kind": "synthetic-skills", "episodes": episodes, "seed": seed, "version": "1"}
    return store.get_or_build(
        DATASETS_KIND, key, lambda tmp: write_synthetic_dataset(tmp, episodes, seed)
    )
