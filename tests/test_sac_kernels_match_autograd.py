"""`SACKernels` (the critics' and the actor's hand-written forward/backward, the fused Adam step)
against the same core with them switched off (everything through the modules, autograd and
`optimizer.step()`): after a few updates the states agree, also for a LeakyReLU critic (SPiRL's).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from torch import nn

from algorithms.common.networks import QEnsemble
from algorithms.common.sac_core import SACCore
from algorithms.common.sac_kernels import SACKernels, make_adam
from tests.helpers import assert_sac_close as _close
from tests.helpers import random_sac_batch as _batch


@pytest.mark.parametrize("activation", ["relu", "leaky_relu"])
def test_hand_written_kernels_match_autograd_through_the_modules(activation: str) -> None:
    cores = []
    for _ in range(2):
        torch.manual_seed(0)
        core = SACCore(4, -np.ones(2), np.ones(2), hidden_sizes=(32, 48), seed=1)
        if activation == "leaky_relu":
            core.critic = QEnsemble(4, 2, (32, 48), 2, lambda: nn.LeakyReLU(0.2, inplace=True))
            core.critic_target = copy.deepcopy(core.critic).requires_grad_(False)
            core.critic_optimizer = make_adam(list(core.critic.parameters()), 1e-3, core.device)
            core._critic_params = list(core.critic.parameters())
            core._target_params = list(core.critic_target.parameters())
        cores.append(core)
    fast, plain = cores
    assert fast.kernels.for_critic(fast.critic) is not None
    assert fast.kernels.for_critic(fast.critic_target) is not None
    assert fast.kernels.for_actor(fast.actor) is not None
    plain.kernels = SACKernels(enabled=False)
    gen = torch.Generator().manual_seed(2)
    for step in range(4):
        batch = _batch(gen, 50, 4, 2)
        info, expected = fast.update(batch, True), plain.update(batch, True)
        assert info is not None and expected is not None
        for key, value in expected.items():
            _close(info[key], value, f"update {step}: {key}")
    for key in ("actor", "critic", "critic_target"):
        a, b = fast.state_dict()[key], plain.state_dict()[key]
        for name in b:
            _close(a[name], b[name], f"{key}.{name}")
