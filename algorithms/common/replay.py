"""A circular replay buffer of preallocated numpy arrays.

The arrays are allocated once, at full capacity, with `np.zeros`, so the operating system commits
their memory page by page as transitions are written (a 1e6 buffer of a 39-d task costs its full
~330 MB only once it has been filled). `state_dict` holds only the filled part, so the checkpoint of
a short run is small, and `load_state_dict` restores the buffer exactly (contents, pointer, size).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
import torch

_FIELDS = ("obs", "action", "reward", "next_obs", "terminated")


class Batch(NamedTuple):
    """A sampled minibatch as float32 tensors (`terminated` as 0./1.)."""

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor


class ReplayBuffer:
    """Transitions (obs, action, reward, next_obs, terminated) in a ring of `capacity` slots.

    `terminated` is the env's `terminated` flag only: a time-limit truncation is stored as
    not terminated, so that the learner bootstraps through it.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        capacity: int = 1_000_000,
        rng: np.random.Generator | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.rng = rng if rng is not None else np.random.default_rng()
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.action = np.zeros((capacity, action_dim), dtype=np.float32)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.bool_)
        self.ptr = 0
        """The slot the next transition goes to."""
        self.size = 0
        """How many slots hold a transition."""

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        """Bytes of the preallocated arrays (at full capacity)."""
        return sum(getattr(self, name).nbytes for name in _FIELDS)

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
    ) -> None:
        """Store one transition, overwriting the oldest once the buffer is full."""
        i = self.ptr
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.terminated[i] = terminated
        self.ptr = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample_indices(self, batch_size: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """`batch_size` slot indices, uniform with replacement, from `rng` (or the buffer's)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return (rng if rng is not None else self.rng).integers(0, self.size, size=batch_size)

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator | None = None,
        device: torch.device | str = "cpu",
    ) -> Batch:
        """A uniform minibatch (with replacement) as tensors on `device`."""
        idx = self.sample_indices(batch_size, rng)
        # Fancy indexing copies into fresh arrays; `from_numpy` then wraps them without a copy.
        fields = [self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx]]
        tensors = [torch.from_numpy(x) for x in fields]
        terminated = torch.from_numpy(self.terminated[idx]).float()
        device = torch.device(device)
        if device.type != "cpu":
            tensors = [x.to(device) for x in tensors]
            terminated = terminated.to(device)
        obs, action, reward, next_obs = tensors
        return Batch(obs, action, reward, next_obs, terminated)

    def state_dict(self) -> dict[str, Any]:
        """The filled part of every array (copied, as CPU tensors, so that `torch.load` can read
        a checkpoint with `weights_only=True`), the pointer and the size."""
        state: dict[str, Any] = {
            name: torch.from_numpy(getattr(self, name)[: self.size].copy()) for name in _FIELDS
        }
        state.update(capacity=self.capacity, ptr=self.ptr, size=self.size)
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what `state_dict` returned (into a buffer of the same capacity and shapes)."""
        size, ptr = int(state["size"]), int(state["ptr"])
        if int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"replay capacity mismatch: state has {state['capacity']}, buffer {self.capacity}"
            )
        if not (0 <= size <= self.capacity and 0 <= ptr < self.capacity):
            raise ValueError(f"invalid replay state: size {size}, ptr {ptr}")
        old_size = self.size
        for name in _FIELDS:
            array = getattr(self, name)
            value = np.asarray(state[name])
            if value.shape != (size, *array.shape[1:]):
                raise ValueError(
                    f"replay field {name!r} has shape {value.shape}, "
                    f"expected {(size, *array.shape[1:])}"
                )
            array[:size] = value
            # Clear what this buffer held beyond `size` (a fresh buffer is all zeros already;
            # writing there would commit its untouched pages for nothing).
            array[size:old_size] = 0
        self.ptr, self.size = ptr, size
