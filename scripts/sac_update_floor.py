"""How far is one SAC update from its matmul floor? Times on one torch thread, printed in ms.

    python scripts/sac_update_floor.py

Prints the time of one 256×256×256 matmul (an update does 16 of that size: see
`algorithms/common/sac_core.py`), of our `SACCore.update` at batch 256 with 256-256 networks on
Pendulum's spaces, and of Stable-Baselines3's `train(gradient_steps=1)` with the same settings.
The gap between the update and 16 matmuls is what per-op overhead costs; the issue's target (2×
SB3's training throughput) needs most of it gone. A diagnostic, not a benchmark: run it on an idle
machine and read the ratios (`benchmarks/bench_sac_throughput.py` is the measured target).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from algorithms.common.replay import Batch
from algorithms.common.sac_core import SACCore

BATCH, WIDTH = 256, 256


def ms_per_call(fn: Callable[[], object], calls: int) -> float:
    for _ in range(20):
        fn()
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e3


def main() -> int:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    a, w = torch.randn(BATCH, WIDTH), torch.randn(WIDTH, WIDTH)
    matmul = ms_per_call(lambda: a @ w, 2000)
    core = SACCore(3, np.array([-2.0]), np.array([2.0]), hidden_sizes=(WIDTH, WIDTH))
    batch = Batch(
        obs=torch.randn(BATCH, 3),
        action=torch.rand(BATCH, 1) * 4 - 2,
        reward=torch.randn(BATCH),
        next_obs=torch.randn(BATCH, 3),
        terminated=torch.zeros(BATCH),
    )
    ours = ms_per_call(lambda: core.update(batch), 300)
    from stable_baselines3 import SAC

    sb3 = SAC(
        "MlpPolicy",
        gym.make("Pendulum-v1"),
        batch_size=BATCH,
        learning_starts=0,
        policy_kwargs={"net_arch": [WIDTH, WIDTH]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    sb3.learn(300)  # fill its buffer (and do its first updates)
    theirs = ms_per_call(lambda: sb3.train(gradient_steps=1, batch_size=BATCH), 300)
    print(f"one {BATCH}x{WIDTH}x{WIDTH} matmul {matmul:.3f} ms; 16 of them {16 * matmul:.2f} ms")
    print(f"our update {ours:.2f} ms ({ours / (16 * matmul):.2f}x the 16 matmuls)")
    print(f"SB3 train(1) {theirs:.2f} ms; SB3 / ours = {theirs / ours:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
