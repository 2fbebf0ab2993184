"""The skill model's MLPs in the layout of the reference the preset reproduces.

- `network_style: reskill` (ReSkill's `nn.Sequential`s): Linear (with bias) -> [BatchNorm] ->
  LeakyReLU (torch's slope 0.01) for every hidden layer, torch's default init.
- `network_style: spirl` (SPiRL's `BaseProcessingNet`, `spirl/modules/layers.py`): the input layer
  and the head have no BatchNorm; every other hidden layer is Linear without bias (BatchNorm's
  shift replaces it) -> BatchNorm -> LeakyReLU(0.2); every Linear weight is Xavier-normal
  (gain 1) and every bias zero.

    net = skill_mlp(cfg, in_dim, [128] * 6, out_dim)   # SPiRL: input layer + 5 processing layers
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from functools import partial

from torch import nn

from algorithms.common.networks import Activation, mlp
from algorithms.skills.config import SkillConfig

HIDDEN_ACTIVATIONS: dict[str, Activation] = {"leaky_relu": nn.LeakyReLU, "relu": nn.ReLU}
"""The activations a `SkillConfig.activation` names (LeakyReLU with torch's default slope)."""

SPIRL_LEAKY_SLOPE = 0.2
"""SPiRL's `Block` default activation: LeakyReLU(0.2)."""


def spirl_mlp(
    in_dim: int,
    hidden: Sequence[int],
    out_dim: int,
    activation: Activation,
    output_activation: Activation | None = None,
    batch_norm: bool = True,
) -> nn.Sequential:
    """SPiRL's MLP: `in_dim -> hidden[0]` (no BatchNorm, bias), then per further hidden size
    Linear (bias only without BatchNorm) -> [BatchNorm] -> activation, then the head (no
    BatchNorm, bias, `output_activation`); Xavier-normal weights, zero biases."""
    if not hidden:
        raise ValueError("SPiRL's MLP has an input layer: hidden needs at least one size")
    layers: list[nn.Module] = [nn.Linear(in_dim, hidden[0]), activation()]
    for d_in, d_out in itertools.pairwise(hidden):
        layers.append(nn.Linear(d_in, d_out, bias=not batch_norm))
        if batch_norm:
            layers.append(nn.BatchNorm1d(d_out))
        layers.append(activation())
    layers.append(nn.Linear(hidden[-1], out_dim))
    if output_activation is not None:
        layers.append(output_activation())
    net = nn.Sequential(*layers)
    net.apply(init_xavier)
    return net


def init_xavier(module: nn.Module) -> None:
    """SPiRL's `init_weights_xavier`: Linear weights Xavier-normal, biases zero."""
    if isinstance(module, nn.Linear):
        nn.init.xavier_normal_(module.weight)
        if module.bias is not None:
            nn.init.zeros_(module.bias)


def skill_mlp(
    cfg: SkillConfig,
    in_dim: int,
    hidden: Sequence[int],
    out_dim: int,
    output_activation: Activation | None = None,
    batch_norm: bool = True,
) -> nn.Sequential:
    """An MLP of the skill model in `cfg.network_style`'s layout, with `cfg.activation`."""
    if cfg.network_style == "spirl":
        activation: Activation = (
            partial(nn.LeakyReLU, SPIRL_LEAKY_SLOPE) if cfg.activation == "leaky_relu" else nn.ReLU
        )
        return spirl_mlp(in_dim, hidden, out_dim, activation, output_activation, batch_norm)
    return mlp(
        in_dim, hidden, out_dim, HIDDEN_ACTIVATIONS[cfg.activation], output_activation, batch_norm
    )
