"""Seeds and RNG states: independent streams derived from a run seed; global RNG save/restore;
the float mode a run's numbers depend on (denormals flushed to zero)."""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

# Seed streams derived from the run seed: train resets, eval resets and the algorithm never share.
TRAIN_RESET_STREAM = 1
EVAL_RESET_STREAM = 2


def derive_seed(*keys: int) -> int:
    """A 32-bit seed derived from integer keys (run seed, stream, index) by numpy's SeedSequence."""
    return int(np.random.SeedSequence(list(keys)).generate_state(1)[0])


def seed_everything(seed: int) -> None:
    """Seed Python's, NumPy's and torch's global generators (algorithms should own theirs too)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def get_rng_states() -> dict[str, Any]:
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
    }


def set_rng_states(states: dict[str, Any]) -> None:
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])
    if states.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


@contextmanager
def preserved_rng() -> Iterator[None]:
    """Run a block (an evaluation) without disturbing any global generator the training uses."""
    states = get_rng_states()
    try:
        yield
    finally:
        set_rng_states(states)


_denormals_flushed = False


@contextmanager
def flushed_denormals() -> Iterator[bool]:
    """Train with denormal floats flushed to zero, as XLA does on CPU; restore IEEE mode after.

    Adam's first moment of a unit whose gradient is exactly zero (a dead ReLU) decays by 0.9 a
    step into the denormal range, where CPU arithmetic is many times slower: after 4,000 SAC
    steps about 5% of its state is denormal (docs/performance.md). Only training is flushed:
    skill-model builds keep IEEE arithmetic, so their bytes do not depend on what ran before them
    in the same process.

    Yields:
        Whether this CPU supports flushing (False: the block runs in IEEE mode).
    """
    global _denormals_flushed
    previous = _denormals_flushed
    _denormals_flushed = torch.set_flush_denormal(True)
    try:
        yield _denormals_flushed
    finally:
        _denormals_flushed = previous
        torch.set_flush_denormal(previous)


def denormals_flushed() -> bool:
    """Whether this process now flushes denormal floats to zero (`flushed_denormals`)."""
    return _denormals_flushed
