"""How far is one SAC update from its matmul floor? Times on one torch thread, printed in ms.

    python scripts/sac_update_floor.py [--profile]

Prints, as medians of rounds that interleave the three (so that a change of machine load affects
all alike), the time of 16 matmuls of 256×256×256 (what one update does: see
`algorithms/common/sac_kernels.py`), of our `SACCore.update` at batch 256 with 256-256 networks on
Pendulum's spaces, and of Stable-Baselines3's `train(gradient_steps=1)` with the same settings;
then update / floor (the target is ≤ 2.0) and SB3 / ours. With `--profile`, also a torch profiler
table of where an update's time goes. A diagnostic: `benchmarks/bench_sac_throughput.py` is the
measured target.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from algorithms.common.gemm import Gemm
from algorithms.common.replay import Batch
from algorithms.common.sac_core import SACCore

BATCH, WIDTH, ROUNDS, CALLS = 256, 256, 7, 60


def ms_per_call(fn: Callable[[], object], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e3


def main() -> int:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    a, w = torch.randn(BATCH, WIDTH), torch.randn(WIDTH, WIDTH)
    out, gemm = torch.empty(BATCH, WIDTH), Gemm()  # the library the update's products use

    def floor() -> None:
        for _ in range(16):
            gemm.matmul(a, w, out)

    core = SACCore(3, np.array([-2.0]), np.array([2.0]), hidden_sizes=(WIDTH, WIDTH))
    batch = Batch(
        obs=torch.randn(BATCH, 3),
        action=torch.rand(BATCH, 1) * 4 - 2,
        reward=torch.randn(BATCH),
        next_obs=torch.randn(BATCH, 3),
        terminated=torch.zeros(BATCH),
    )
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
    fns: dict[str, Callable[[], object]] = {
        "floor": floor,
        "ours": lambda: core.update(batch),
        "sb3": lambda: sb3.train(gradient_steps=1, batch_size=BATCH),
    }
    for fn in fns.values():
        ms_per_call(fn, 20)
    times: dict[str, list[float]] = {key: [] for key in fns}
    for _ in range(ROUNDS):
        for key, fn in fns.items():
            times[key].append(ms_per_call(fn, CALLS))
    floor_ms, ours, theirs = (statistics.median(times[key]) for key in fns)
    print(f"16 matmuls of {BATCH}x{WIDTH}x{WIDTH}: {floor_ms:.2f} ms")
    print(f"our update {ours:.2f} ms: update / floor = {ours / floor_ms:.2f} (target <= 2.0)")
    print(f"SB3 train(1) {theirs:.2f} ms: SB3 / ours = {theirs / ours:.2f}")
    if "--profile" in sys.argv:
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
            for _ in range(50):
                core.update(batch)
        table = prof.key_averages(group_by_input_shape=True).table(
            sort_by="self_cpu_time_total", row_limit=30
        )
        print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
