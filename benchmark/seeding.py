"""Seeds and RNG states: independent streams derived from a run seed; global RNG save/restore."""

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
