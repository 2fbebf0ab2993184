"""The SPiRL preset's networks and losses as SPiRL's code builds them (clvrai/spirl
`spirl/modules/layers.py` BaseProcessingNet, `spirl/modules/losses.py` Loss), and the ReSkill
preset's layout and artifact address unchanged by the fields that made them configurable."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from algorithms.skills.config import resolve_skill_config
from algorithms.skills.priors import GaussianMLPPrior
from algorithms.skills.vae import SkillVAE
from benchmark.artifacts.skills import skill_key
from benchmark.files import content_hash

OBS, ACT, H = 6, 4, 10


def _linears(net: nn.Module) -> list[nn.Linear]:
    return [m for m in net.modules() if isinstance(m, nn.Linear)]


def _decoder_net(vae: SkillVAE) -> nn.Sequential:
    net = vae.decoder.net
    assert isinstance(net, nn.Sequential)
    return net


def _slopes(net: nn.Module) -> set[float]:
    return {m.negative_slope for m in net.modules() if isinstance(m, nn.LeakyReLU)}


def _check_spirl_layout(net: nn.Sequential, hidden_layers: int) -> None:
    """Input layer (bias, no BatchNorm), hidden_layers - 1 processing layers (no bias, BatchNorm),
    a head (bias, no BatchNorm, nothing after it); LeakyReLU(0.2) after every hidden layer."""
    kinds = [type(m) for m in net]
    block = [nn.Linear, nn.BatchNorm1d, nn.LeakyReLU]
    assert kinds == [nn.Linear, nn.LeakyReLU, *block * (hidden_layers - 1), nn.Linear]
    linears = _linears(net)
    assert [lin.out_features for lin in linears[:-1]] == [128] * hidden_layers
    has_bias = [lin.bias is not None for lin in linears]
    assert has_bias == [True, *[False] * (hidden_layers - 1), True]
    assert _slopes(net) == {0.2}


def test_spirl_decoder_and_prior_have_spirls_builder_layout() -> None:
    cfg = resolve_skill_config("spirl")
    torch.manual_seed(0)
    vae, prior = SkillVAE(OBS, ACT, cfg), GaussianMLPPrior(OBS, cfg)
    _check_spirl_layout(_decoder_net(vae), 6)  # input + n_processing_layers 5
    _check_spirl_layout(prior.net, 7)  # input + num_prior_net_layers 6


def test_spirl_linear_layers_are_xavier_normal_with_zero_biases() -> None:
    torch.manual_seed(0)
    prior = GaussianMLPPrior(OBS, resolve_skill_config("spirl"))
    linears = _linears(prior.net)
    assert all(torch.count_nonzero(lin.bias) == 0 for lin in linears if lin.bias is not None)
    # The 128 x 128 processing layers: Xavier-normal std sqrt(2 / 256) = 0.088 and a normal's
    # kurtosis 3 (torch's default, uniform in ±1/sqrt(128): std 0.051, kurtosis 1.8).
    w = torch.cat([lin.weight.flatten() for lin in linears[1:-1]]).double()
    std = w.std().item()
    kurtosis = ((w - w.mean()) ** 4).mean().item() / std**4
    assert abs(std / np.sqrt(2 / 256) - 1) < 0.02
    assert abs(kurtosis - 3) < 0.15


def test_reskill_preset_keeps_reskills_layout() -> None:
    """ReSkill's nn.Sequential: BatchNorm after every hidden layer, biases, LeakyReLU 0.01."""
    torch.manual_seed(0)
    net = _decoder_net(SkillVAE(OBS, ACT, resolve_skill_config("reskill")))
    kinds = [type(m) for m in net]
    block = [nn.Linear, nn.BatchNorm1d, nn.LeakyReLU]
    assert kinds == [*block * 2, nn.Linear, nn.Tanh]
    assert all(lin.bias is not None for lin in _linears(net))
    assert _slopes(net) == {0.01}


def test_mean_reduction_is_the_sum_over_the_entry_counts() -> None:
    """SPiRL's losses average over entries: the NLL is the summed one / (H·A), the KL term the
    summed one / n_z (same weights, batch and noise)."""
    losses = {}
    for reduction in ("sum", "mean"):
        cfg = resolve_skill_config("spirl", {"loss_reduction": reduction, "beta": 0.5})
        torch.manual_seed(0)
        vae = SkillVAE(OBS, ACT, cfg).eval()
        g = torch.Generator().manual_seed(1)
        states, actions = torch.randn(32, H, OBS, generator=g), torch.randn(32, H, ACT, generator=g)
        losses[reduction], _ = vae.loss(states, actions, torch.Generator().manual_seed(2))
    total, mean = losses["sum"], losses["mean"]
    torch.testing.assert_close(mean.reconstruction, total.reconstruction / (H * ACT))
    torch.testing.assert_close(mean.reconstruction, 0.5 * mean.mse)  # SPiRL: 0.5·MSE + const
    torch.testing.assert_close(mean.kl, total.kl)  # the logged KL stays summed over n_z
    kl_term = {r: loss.total - loss.reconstruction for r, loss in losses.items()}
    torch.testing.assert_close(kl_term["mean"], kl_term["sum"] / 10)  # SPiRL's n_z = 10


def test_reskill_preset_artifact_address_is_unchanged() -> None:
    """The new fields at their defaults stay out of the key: the ReSkill preset's address is the
    one computed before they existed (at commit 3a37a21); SPiRL's preset sets them, so its key
    carries them."""
    reskill = skill_key("datasets/0123abcd", resolve_skill_config("reskill"))
    assert "loss_reduction" not in reskill["config"]
    assert "network_style" not in reskill["config"]
    assert content_hash(reskill) == "fb365754f0ab4107"
    spirl = skill_key("datasets/0123abcd", resolve_skill_config("spirl"))["config"]
    assert (spirl["loss_reduction"], spirl["network_style"]) == ("mean", "spirl")
