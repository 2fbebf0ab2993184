"""A demonstration dataset's steps cut into H-step segments: the skill model's training data.

The step arrays may be memory-mapped (the harness maps a dataset's files read-only, so parallel
workers share the page cache instead of holding a copy each); a segment is the index of its
first step, and a minibatch gathers its H rows per segment from the arrays. Segments are every
H-step window (stride `segment_stride`) inside an episode; the validation split is by episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class SegmentData:
    """Step arrays and the episodes' [start, end) rows in them, cut into H-step segments."""

    def __init__(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        bounds: np.ndarray,
        source: str = "segments",
    ) -> None:
        """
        Args:
            observations: (steps, obs_dim), the observation before each action.
            actions: (steps, act_dim).
            bounds: (episodes, 2) int64, each episode's [start, end) rows.
            source: where the data comes from, for error messages (e.g. its folder).
        """
        self.observations = observations
        self.actions = actions
        self.bounds = bounds
        self.source = source
        self.obs_dim = int(self.observations.shape[1])
        self.act_dim = int(self.actions.shape[1])

    @property
    def episodes(self) -> int:
        return len(self.bounds)

    def split(self, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(training, validation) episode indices, sorted; at least one validation episode when
        the fraction is positive and there are two or more episodes."""
        order = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,))).permutation(
            self.episodes
        )
        n_val = round(fraction * self.episodes)
        if fraction > 0 and self.episodes > 1:
            n_val = min(max(n_val, 1), self.episodes - 1)
        return np.sort(order[n_val:]), np.sort(order[:n_val])

    def segment_starts(self, episodes: np.ndarray, horizon: int, stride: int = 1) -> np.ndarray:
        """The first step of every H-step window inside the given episodes (int64)."""
        parts = [
            np.arange(start, end - horizon + 1, stride, dtype=np.int64)
            for start, end in self.bounds[episodes]
        ]
        return np.concatenate(parts) if parts else np.zeros(0, np.int64)

    def window_counts(self, episodes: np.ndarray, horizon: int, stride: int = 1) -> np.ndarray:
        """How many H-step windows (starts `stride` apart) each episode has; 0 if shorter."""
        lengths = self.bounds[episodes, 1] - self.bounds[episodes, 0]
        return np.maximum((lengths - horizon) // stride + 1, 0)

    def random_window_per_episode(
        self,
        episodes: np.ndarray,
        horizon: int,
        stride: int,
        rng: np.random.Generator,
        excluded: int = 0,
    ) -> np.ndarray:
        """One window start drawn uniformly from each episode's windows but its last `excluded`
        ones (an episode with no more windows than that gives its first; episodes shorter than
        `horizon` give none), in the order of `episodes`."""
        count = self.window_counts(episodes, horizon, stride)
        keep = count > 0
        first, count = self.bounds[episodes, 0][keep], count[keep]
        count = np.maximum(count - excluded, 1)
        return first + stride * (rng.random(len(first)) * count).astype(np.int64)

    def gather(self, starts: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """States (B, H, obs_dim) and actions (B, H, act_dim) of the segments (copies of only
        those rows)."""
        rows = starts[:, None] + np.arange(horizon)
        return self.observations[rows], self.actions[rows]

    def observation_stats(self, episodes: np.ndarray, chunk: int = 1 << 16) -> tuple[Any, Any]:
        """Mean and std (float64) of the observations of the given episodes, read in chunks."""
        member = np.zeros(len(self.observations), dtype=bool)
        for start, end in self.bounds[episodes]:
            member[start:end] = True
        total = np.zeros(self.obs_dim)
        total_sq = np.zeros(self.obs_dim)
        count = 0
        for lo in range(0, len(member), chunk):
            rows = np.asarray(self.observations[lo : lo + chunk], dtype=np.float64)
            rows = rows[member[lo : lo + chunk]]
            total += rows.sum(axis=0)
            total_sq += (rows * rows).sum(axis=0)
            count += len(rows)
        mean = total / max(count, 1)
        std = np.sqrt(np.maximum(total_sq / max(count, 1) - mean * mean, 0.0))
        return mean, np.where(std < 1e-6, 1.0, std)
