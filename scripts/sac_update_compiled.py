"""SAC's update compiled with `torch.compile`, against the same update in plain torch and against
`SACCore.update` (the hand-written kernels every run uses), side by side in one process.

    python scripts/sac_update_compiled.py [--mode default|max-autotune-no-cudagraphs|eager]
                                          [--optimizer] [--rounds 7] [--calls 60]

The plain update is SACCore's, written for the compiler: the same networks (deep copies of one
`SACCore`'s), the policy noise drawn outside the compiled functions (dynamo does not take a
`torch.Generator`), the critic loss with its soft target and the actor-plus-α loss each one
compiled function (inductor compiles their backward too), fused Adam. `--optimizer` also
compiles the three Adam steps and the Polyak average (the learning rates then tensors, so that a
step does not recompile). `--mode eager` compiles nothing: the plain update as it is. One torch
thread, denormals flushed (as every run trains); Pendulum's spaces, batch 256, 256-256 networks.
Prints the compile (first 20 updates) time and the median ms per update of each side from
interleaved rounds. A measurement for `docs/performance.md`, not a target.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from algorithms.common.networks import squash_gaussian
from algorithms.common.replay import Batch
from algorithms.common.sac_core import SACCore

BATCH, OBS, ACT = 256, 3, 1


def batches(n: int) -> list[Batch]:
    """`n` random batches of Pendulum's shapes (fixed seed)."""
    g = torch.Generator().manual_seed(1)
    return [
        Batch(
            obs=torch.randn(BATCH, OBS, generator=g),
            action=torch.rand(BATCH, ACT, generator=g) * 4 - 2,
            reward=torch.randn(BATCH, generator=g),
            next_obs=torch.randn(BATCH, OBS, generator=g),
            terminated=torch.zeros(BATCH),
        )
        for _ in range(n)
    ]


def plain_update(core: SACCore, mode: str, optimizer: bool) -> Callable[[Batch], None]:
    """SACCore's update in plain torch on copies of `core`'s networks, compiled per `mode`."""
    actor, critic = copy.deepcopy(core.actor), copy.deepcopy(core.critic)
    target = copy.deepcopy(core.critic_target)
    log_alpha = torch.tensor(0.0, requires_grad=True)
    lr: Any = torch.tensor(3e-4) if optimizer else 3e-4

    def adam(params: list[torch.Tensor]) -> torch.optim.Adam:
        return torch.optim.Adam(params, lr=lr, fused=True)

    opt_actor, opt_critic = adam(list(actor.parameters())), adam(list(critic.parameters()))
    opt_alpha = adam([log_alpha])
    critic_params: list[torch.Tensor] = list(critic.parameters())
    target_params: list[torch.Tensor] = list(target.parameters())
    gamma, tau, target_entropy = 0.99, 0.005, -float(ACT)

    def critic_loss(b: Batch, noise: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            mean, log_std = actor(b.next_obs)
            action, log_prob, _ = squash_gaussian(mean, log_std, noise, actor.scale, actor.center)
            soft = target(b.next_obs, action).amin(0) - log_alpha.exp() * log_prob
            y = b.reward + gamma * (1 - b.terminated) * soft
        return (critic(b.obs, b.action) - y).square().mean(1).sum()

    def actor_alpha_loss(obs: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        mean, log_std = actor(obs)
        action, log_prob, _ = squash_gaussian(mean, log_std, noise, actor.scale, actor.center)
        actor_loss = (log_alpha.detach().exp() * log_prob - critic(obs, action).amin(0)).mean()
        return actor_loss - (log_alpha * (log_prob.detach() + target_entropy)).mean()

    def critic_step() -> None:
        opt_critic.step()
        with torch.no_grad():
            torch._foreach_lerp_(target_params, critic_params, tau)

    def actor_step() -> None:
        opt_actor.step()
        opt_alpha.step()

    if mode != "eager":
        options: dict[str, Any] = {"dynamic": False, "mode": None if mode == "default" else mode}
        critic_loss = torch.compile(critic_loss, **options)
        actor_alpha_loss = torch.compile(actor_alpha_loss, **options)
        if optimizer:
            critic_step = torch.compile(critic_step, **options)
            actor_step = torch.compile(actor_step, **options)
    noise = torch.Generator().manual_seed(2)

    def update(b: Batch) -> None:
        for p in [*critic_params, *actor.parameters(), log_alpha]:
            p.grad = None
        critic_loss(b, torch.randn(BATCH, ACT, generator=noise)).backward()
        critic_step()
        for p in critic_params:
            p.requires_grad_(False)  # the actor's loss gives the critics no gradient
        actor_alpha_loss(b.obs, torch.randn(BATCH, ACT, generator=noise)).backward()
        for p in critic_params:
            p.requires_grad_(True)
        actor_step()

    return update


def timed(update: Callable[[Batch], Any], data: list[Batch], calls: int) -> float:
    """Milliseconds per update over `calls` updates."""
    start = time.perf_counter()
    for i in range(calls):
        update(data[i % len(data)])
    return (time.perf_counter() - start) / calls * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    modes = ["default", "max-autotune-no-cudagraphs", "eager"]
    parser.add_argument("--mode", default="default", choices=modes)
    parser.add_argument("--optimizer", action="store_true", help="compile the Adam steps too")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--calls", type=int, default=60)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    torch.manual_seed(0)
    core = SACCore(OBS, -2 * np.ones(ACT), 2 * np.ones(ACT), hidden_sizes=(256, 256), seed=0)
    update, data = plain_update(core, args.mode, args.optimizer), batches(64)
    start = time.perf_counter()
    timed(update, data, 20)
    timed(core.update, data, 20)
    print(f"first 20 updates (compile included): {time.perf_counter() - start:.1f} s")
    plain, kernels = [], []
    for _ in range(args.rounds):
        plain.append(timed(update, data, args.calls))
        kernels.append(timed(core.update, data, args.calls))
    label = "plain" if args.mode == "eager" else f"compiled ({args.mode})"
    if args.optimizer:
        label = label.replace(")", ", optimizer)")
    p, k = statistics.median(plain), statistics.median(kernels)
    print(f"{label}: {p:.2f} ms; SACCore.update (kernels): {k:.2f} ms; ratio {p / k:.3f}")


if __name__ == "__main__":
    main()
