"""SAC training throughput against Stable-Baselines3, and SAC's memory with a full replay buffer.

Run with `pytest benchmarks/bench_sac_throughput.py --benchmark-only -q` (about 1.5 minutes).

Throughput: env steps per second of training on Pendulum-v1 with one gradient step per env step,
256-256 networks, batch 256, a 1e6 replay buffer, after a warm-up of `WARMUP` uniform random steps
(learning_starts = `WARMUP` in both, so that every measured step does one update). Ours and SB3's
SAC run in the same process with the same torch thread count (`torch.set_num_threads(1)` for both:
one core each, as a benchmark suite runs one training per core). The rounds alternate between the
two, so that a change of machine load affects both alike; the ratio is of the median round times.

Memory: the peak RSS (VmHWM) of a fresh process holding a SAC with its full 1e6 replay buffer on a
MetaWorld-sized space (39-d observation, 4-d action), once allocated (numpy commits the pages only
when written) and once every slot is written (as after 1e6 env steps).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import textwrap
import time
from typing import Any

import gymnasium as gym
import pytest
import torch

from algorithms.sac import SAC, SACConfig
from benchmark.context import RunContext

WARMUP = 1000
"""Random env steps that fill the buffer before learning (5 Pendulum episodes)."""
MEASURED = 600
"""Env steps per measured round, each with one update (3 Pendulum episodes)."""
ROUNDS = 3
TARGET_RATIO = 2.0
"""The issue's target: ours at least twice SB3's env steps per second."""


class _Ours:
    def __init__(self) -> None:
        env = gym.make("Pendulum-v1")
        config = SACConfig(
            learning_starts=WARMUP,
            batch_size=256,
            buffer_size=1_000_000,
            hidden_sizes=(256, 256),
            updates_per_step=1,
            # SB3's single learning rate, for a like-for-like run (it does not change the speed).
            q_lr=3e-4,
            alpha_lr=3e-4,
        )
        obs_space, action_space = env.observation_space, env.action_space
        assert isinstance(obs_space, gym.spaces.Box) and isinstance(action_space, gym.spaces.Box)
        self.algo = SAC(config, obs_space, action_space, 0, torch.device("cpu"))
        self.ctx = RunContext.standalone(env, seed=0, budget=WARMUP)
        self.algo.train(self.ctx)  # the warm-up fill, no updates yet

    def run(self, steps: int) -> float:
        """Train `steps` more env steps (continuing from the last reset); the seconds taken."""
        self.ctx.env.budget += steps
        start = time.perf_counter()
        self.algo.train(self.ctx)
        return time.perf_counter() - start


class _SB3:
    def __init__(self) -> None:
        from stable_baselines3 import SAC as SB3SAC

        self.model = SB3SAC(
            "MlpPolicy",
            gym.make("Pendulum-v1"),
            learning_starts=WARMUP,
            batch_size=256,
            buffer_size=1_000_000,
            train_freq=1,
            gradient_steps=1,
            policy_kwargs={"net_arch": [256, 256]},
            seed=0,
            device="cpu",
            verbose=0,
        )
        self.model.learn(WARMUP)  # the warm-up fill, no updates yet

    def run(self, steps: int) -> float:
        start = time.perf_counter()
        self.model.learn(steps, reset_num_timesteps=False)
        return time.perf_counter() - start


@pytest.mark.usefixtures("one_torch_thread")
def test_sac_throughput_vs_sb3(benchmark: Any) -> None:
    ours, sb3 = _Ours(), _SB3()
    ours_times: list[float] = []
    sb3_times: list[float] = []

    def sb3_round() -> None:
        # pytest-benchmark times only our SAC; SB3's round runs, untimed by it, just before each
        # of ours (interleaved, so that both see the same machine load).
        sb3_times.append(sb3.run(MEASURED))

    def ours_round() -> None:
        ours_times.append(ours.run(MEASURED))

    benchmark.pedantic(ours_round, setup=sb3_round, rounds=ROUNDS, iterations=1)

    ours_sps = MEASURED / statistics.median(ours_times)
    sb3_sps = MEASURED / statistics.median(sb3_times)
    ratio = ours_sps / sb3_sps
    benchmark.extra_info.update(
        env="Pendulum-v1",
        torch_threads=1,
        measured_steps_per_round=MEASURED,
        warmup_steps=WARMUP,
        ours_steps_per_s=round(ours_sps, 1),
        sb3_steps_per_s=round(sb3_sps, 1),
        ours_round_s=[round(t, 3) for t in ours_times],
        sb3_round_s=[round(t, 3) for t in sb3_times],
        ratio_ours_over_sb3=round(ratio, 3),
        target_ratio=TARGET_RATIO,
    )
    print(
        f"\nSAC throughput on Pendulum-v1, 1 torch thread: ours {ours_sps:.1f} env steps/s, "
        f"SB3 {sb3_sps:.1f} env steps/s, ratio {ratio:.2f} (target {TARGET_RATIO})"
    )
    # Both did exactly one gradient step per measured env step.
    assert ours.algo.core.num_updates == ROUNDS * MEASURED
    assert sb3.model._n_updates == ROUNDS * MEASURED
    assert ratio >= TARGET_RATIO, (
        f"ours/SB3 = {ratio:.2f} < {TARGET_RATIO} ({ours_sps:.1f} vs {sb3_sps:.1f} steps/s)"
    )


_MEMORY_SCRIPT = textwrap.dedent(
    """
    import json, resource, sys
    import gymnasium as gym, numpy as np, torch
    from algorithms.sac import SAC, SACConfig

    def peak_rss_bytes():
        # This process's peak RSS. Not getrusage's ru_maxrss: on Linux a child starts with the
        # parent's (here pytest's) RSS as its ru_maxrss, and keeps it across exec.
        try:
            with open("/proc/self/status") as status:
                for line in status:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) * 1024  # kB
        except OSError:
            pass
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux

    baseline = peak_rss_bytes()
    obs_space = gym.spaces.Box(-np.inf, np.inf, (39,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    algo = SAC(SACConfig(buffer_size=1_000_000), obs_space, action_space, 0, torch.device("cpu"))
    allocated = peak_rss_bytes()
    replay = algo.replay
    for name in ("obs", "action", "reward", "next_obs", "terminated"):
        getattr(replay, name)[...] = 1  # write every slot, as a run of 1e6 env steps does
    replay.size = replay.capacity
    algo.core.update(replay.sample(256))  # and hold optimiser state and one update's tensors
    full = peak_rss_bytes()
    json.dump({"baseline": baseline, "allocated": allocated, "full": full,
               "replay_nbytes": replay.nbytes}, sys.stdout)
    """
)


def test_sac_peak_memory_with_full_replay(benchmark: Any) -> None:
    result: dict[str, int] = {}

    def measure() -> None:
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_SCRIPT], capture_output=True, text=True, check=True
        )
        result.update(json.loads(out.stdout))

    benchmark.pedantic(measure, rounds=1, iterations=1)
    mib = 2**20
    figures = {
        "replay_nbytes_mib": round(result["replay_nbytes"] / mib, 1),
        "peak_rss_process_baseline_mib": round(result["baseline"] / mib, 1),
        "peak_rss_allocated_mib": round(result["allocated"] / mib, 1),
        "peak_rss_full_replay_mib": round(result["full"] / mib, 1),
    }
    benchmark.extra_info.update(obs_dim=39, action_dim=4, buffer_size=1_000_000, **figures)
    print(f"\nSAC memory, 39-d obs / 4-d action, 1e6 replay: {figures}")
    # The buffer is float32 obs/next_obs/action/reward and a bool flag: 333 bytes a transition.
    assert result["replay_nbytes"] == 1_000_000 * (4 * (39 + 39 + 4 + 1) + 1)
    assert result["full"] - result["baseline"] >= result["replay_nbytes"]
