"""An algorithm's random streams from its run seed, and seeded weight initialisation.

Every built-in algorithm splits its seed the same way: `SeedSequence(seed).spawn(3)` gives three
independent streams (initial weights, torch noise, numpy), so that drawing from one never shifts
another. The weights are drawn under `seeded_init`, so building an algorithm neither depends on nor
changes torch's global RNG; during training only the algorithm's own generators are used, and their
states are in its `state_dict`. Spawn-key slots from `STREAMS` on are free for further streams
(SPiRL's evaluation noise).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np
import torch

STREAMS = 3
"""How many streams `seed_streams` spawns (spawn-key slots 0 to STREAMS - 1)."""


class SeedStreams(NamedTuple):
    """The independent streams of a run seed."""

    init: int
    """Seed of torch's global RNG while the networks are built (`seeded_init`)."""
    noise: int
    """Seed of the algorithm's own torch generator (policy samples and other torch noise)."""
    numpy: np.random.SeedSequence
    """The numpy stream, for `np.random.default_rng` (random actions, minibatch order)."""


def seed_streams(seed: int) -> SeedStreams:
    """The streams of `seed`: slots 0, 1, 2 of `SeedSequence(seed).spawn(STREAMS)`."""
    init_seq, noise_seq, numpy_seq = np.random.SeedSequence(seed).spawn(STREAMS)
    return SeedStreams(
        int(init_seq.generate_state(1)[0]), int(noise_seq.generate_state(1)[0]), numpy_seq
    )


@contextmanager
def seeded_init(seed: int) -> Iterator[None]:
    """Torch's global CPU RNG seeded with `seed` inside the block and restored after it: networks
    built inside draw their initial weights from `seed` alone."""
    with torch.random.fork_rng(devices=[]):
        torch.default_generator.manual_seed(seed)
        yield
