"""SAC's training speed with denormal floats flushed to zero (as every run trains:
`benchmark.seeding.flushed_denormals`) against IEEE arithmetic, in the same process.

Run with `pytest benchmarks/bench_denormals.py --benchmark-only -q -s` (about 4 minutes on one
free core).

One SAC (Pendulum-v1, batch 256, 256-256 networks, one update per env step) trains `WARMUP` env
steps in IEEE mode, long enough for Adam's moments of dead units to decay into the denormal range;
then two copies of it train on, one flushed and one not, in interleaved rounds of `MEASURED` env
steps, so that a change of machine load affects both alike. Reported: the share of denormal values
in the state after the warm-up and the ratio of the median round times (IEEE / flushed: above 1,
flushing is faster). Not a target, a measurement: docs/performance.md records it per CPU.
"""

from __future__ import annotations

import copy
import statistics
import time
from typing import Any

import gymnasium as gym
import pytest
import torch

from algorithms.sac import SAC, SACConfig
from benchmark.context import RunContext
from benchmark.seeding import flushed_denormals

WARMUP = 4000
"""Env steps before the measured rounds (1,000 random, then 3,000 with an update each)."""
MEASURED = 600
"""Env steps per measured round (3 Pendulum episodes)."""
ROUNDS = 6


def _tensors(value: Any) -> list[torch.Tensor]:
    """Every float tensor in a nested state dict."""
    if isinstance(value, torch.Tensor):
        return [value] if value.is_floating_point() else []
    if isinstance(value, dict):
        return [t for v in value.values() for t in _tensors(v)]
    if isinstance(value, (list, tuple)):
        return [t for v in value for t in _tensors(v)]
    return []


def denormal_share(algo: SAC) -> tuple[int, int]:
    """(denormal values, float values) in the networks' and optimisers' state."""
    tensors = _tensors(algo.core.state_dict())
    tiny = torch.finfo(torch.float32).tiny
    denormal = sum(int(((t != 0) & (t.abs() < tiny)).sum()) for t in tensors)
    return denormal, sum(t.numel() for t in tensors)


class _Training:
    def __init__(self, algo: SAC, ctx: RunContext) -> None:
        self.algo, self.ctx = algo, ctx

    def run(self, steps: int, flush: bool) -> float:
        """Train `steps` more env steps; the seconds taken."""
        self.ctx.env.budget += steps
        start = time.perf_counter()
        if flush:
            with flushed_denormals():
                self.algo.train(self.ctx)
        else:
            self.algo.train(self.ctx)
        return time.perf_counter() - start


@pytest.mark.usefixtures("one_torch_thread")
def test_sac_flushed_vs_ieee(benchmark: Any) -> None:
    env = gym.make("Pendulum-v1")
    config = SACConfig(learning_starts=1000, batch_size=256, hidden_sizes=(256, 256))
    obs_space, action_space = env.observation_space, env.action_space
    assert isinstance(obs_space, gym.spaces.Box) and isinstance(action_space, gym.spaces.Box)
    algo = SAC(config, obs_space, action_space, 0, torch.device("cpu"))
    ctx = RunContext.standalone(env, seed=0, budget=WARMUP)
    algo.train(ctx)
    denormal, total = denormal_share(algo)
    ieee = _Training(algo, ctx)
    flushed = _Training(copy.deepcopy(algo), copy.deepcopy(ctx))
    ieee_times: list[float] = []
    flushed_times: list[float] = []

    def ieee_round() -> None:  # untimed by pytest-benchmark; interleaved with the flushed one
        ieee_times.append(ieee.run(MEASURED, flush=False))

    def flushed_round() -> None:
        flushed_times.append(flushed.run(MEASURED, flush=True))

    benchmark.pedantic(flushed_round, setup=ieee_round, rounds=ROUNDS, iterations=1)
    ratio = statistics.median(ieee_times) / statistics.median(flushed_times)
    benchmark.extra_info.update(
        warmup_steps=WARMUP,
        denormal_values=denormal,
        float_values=total,
        ieee_steps_per_s=round(MEASURED / statistics.median(ieee_times), 1),
        flushed_steps_per_s=round(MEASURED / statistics.median(flushed_times), 1),
        speedup=round(ratio, 3),
    )
    print(
        f"\nafter {WARMUP} env steps {denormal} of {total} state values are denormal; "
        f"IEEE {MEASURED / statistics.median(ieee_times):.1f} env steps/s, flushed "
        f"{MEASURED / statistics.median(flushed_times):.1f}: flushing x{ratio:.2f}"
    )
    assert len(ieee_times) == len(flushed_times) == ROUNDS
