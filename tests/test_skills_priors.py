"""The skill priors and configs: the flow's inverse undoes its forward pass, and every prior's
log-density equals the change-of-variables formula with a numerically computed Jacobian."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from algorithms.skills.config import PRESETS, SkillConfig, SkillSelection, resolve_skill_config
from algorithms.skills.model import SkillModel
from algorithms.skills.priors import ConditionalRealNVP, GaussianMLPPrior, SkillPrior

OBS = 5


def _random_flow(latent: int = 4, coupling: str = "reskill") -> ConditionalRealNVP:
    cfg = resolve_skill_config(
        "reskill", {"latent_dim": latent, "flow_hidden": 32, "flow_coupling": coupling}
    )
    torch.manual_seed(0)
    flow = ConditionalRealNVP(OBS, cfg).double()
    with torch.no_grad():  # leave the identity init: a non-trivial map
        for p in flow.parameters():
            p.normal_(0.0, 0.15)
    return flow


def _gaussian_prior() -> GaussianMLPPrior:
    cfg = resolve_skill_config("spirl", {"prior_layers": 2, "prior_hidden": 16})
    torch.manual_seed(1)
    return GaussianMLPPrior(OBS, cfg).double().eval()  # SPiRL's BatchNorm: the eval-mode map


def _numerical_log_det(prior: SkillPrior, z: torch.Tensor, s: torch.Tensor, eps: float = 1e-6):
    """log |det ∂n/∂z| from central finite differences, one row at a time."""
    out = []
    for zi, si in zip(z, s, strict=True):
        cols = []
        for j in range(len(zi)):
            step = torch.zeros_like(zi)
            step[j] = eps
            plus = prior(zi[None] + step, si[None])[0][0]
            minus = prior(zi[None] - step, si[None])[0][0]
            cols.append((plus - minus) / (2 * eps))
        jacobian = torch.stack(cols, dim=1)
        out.append(torch.linalg.slogdet(jacobian)[1])
    return torch.stack(out)


@pytest.mark.parametrize("coupling", ["reskill", "shared_net"])
@pytest.mark.parametrize("latent", [4, 3])
def test_flow_inverse_undoes_forward(latent: int, coupling: str) -> None:
    flow = _random_flow(latent, coupling)
    g = torch.Generator().manual_seed(0)
    z = torch.randn(64, latent, generator=g, dtype=torch.float64) * 2
    s = torch.randn(64, OBS, generator=g, dtype=torch.float64)
    with torch.no_grad():
        n, _ = flow(z, s)
        assert not torch.allclose(n, z, atol=1e-3)  # the map is not the identity
        torch.testing.assert_close(flow.inverse(n, s), z, atol=1e-9, rtol=1e-9)
        torch.testing.assert_close(flow(flow.inverse(z, s), s)[0], z, atol=1e-9, rtol=1e-9)


@pytest.mark.parametrize("make", [_random_flow, _gaussian_prior], ids=["flow", "gaussian"])
def test_log_prob_is_change_of_variables(make) -> None:
    prior = make()
    g = torch.Generator().manual_seed(1)
    z = torch.randn(8, prior.latent_dim, generator=g, dtype=torch.float64)
    s = torch.randn(8, OBS, generator=g, dtype=torch.float64)
    with torch.no_grad():
        n, log_det = prior(z, s)
        numeric = _numerical_log_det(prior, z, s)
        torch.testing.assert_close(log_det, numeric, atol=1e-6, rtol=1e-6)
        expected = -0.5 * n.pow(2).sum(-1) - 0.5 * prior.latent_dim * math.log(2 * math.pi)
        torch.testing.assert_close(prior.log_prob(z, s), expected + numeric, atol=1e-6, rtol=1e-6)


def test_gaussian_prior_density_matches_torch() -> None:
    prior = _gaussian_prior()
    s = torch.randn(6, OBS, dtype=torch.float64)
    z = torch.randn(6, prior.latent_dim, dtype=torch.float64)
    with torch.no_grad():
        mean, log_std = prior.distribution(s)
        ref = torch.distributions.Normal(mean, log_std.exp()).log_prob(z).sum(-1)
        torch.testing.assert_close(prior.log_prob(z, s), ref)
        sample = prior.sample(s, torch.Generator().manual_seed(0))
        assert sample.shape == z.shape


def test_presets_match_the_reference() -> None:
    spirl, reskill = resolve_skill_config("spirl"), resolve_skill_config("reskill")
    assert (spirl.latent_dim, spirl.horizon) == (10, 10)
    assert spirl.prior == "gaussian_mlp"
    assert (reskill.latent_dim, reskill.beta, reskill.prior) == (4, 1e-8, "flow")
    assert (reskill.flow_couplings, reskill.flow_hidden) == (4, 512)
    assert reskill.flow_coupling == "reskill" and reskill.kl_reduction == "batch_sum"
    assert (reskill.validation_fraction, reskill.crop_excluded_windows) == (0.01, 2)
    assert reskill.epochs == 151  # the model ReSkill saves last (epoch index 150 of 200)
    # kitchen `hierarchical_cl` (SPiRL's state-based closed-loop config), SPiRL's mean units
    assert (spirl.beta, spirl.loss_reduction) == (5e-4, "mean")
    assert (spirl.epoch_cycles, spirl.batch_norm, spirl.network_style) == (10, True, "spirl")
    assert (spirl.decoder_hidden, spirl.prior_layers) == ([128] * 6, 7)
    assert resolve_skill_config("spirl_open_loop").decoder == "open_loop"
    assert {spirl.batch_size, reskill.batch_size} == {128}
    for values in PRESETS.values():
        assert set(values) <= set(SkillConfig.model_fields)


def test_overrides_are_validated() -> None:
    assert resolve_skill_config("reskill", {"epochs": 3}).epochs == 3
    with pytest.raises(ValidationError):
        resolve_skill_config("reskill", {"epochz": 3})
    with pytest.raises(ValidationError):
        resolve_skill_config("reskill", {"beta": -1.0})
    with pytest.raises(ValueError, match="did you mean reskill"):
        resolve_skill_config("reskil")
    with pytest.raises(ValidationError):  # a suite's selection is checked when it is validated
        SkillSelection(preset="spirl", overrides={"latent": 3})
    assert SkillSelection(preset="spirl", overrides={"epochs": 2}).resolve().epochs == 2
    assert all(f.description for f in SkillConfig.model_fields.values())


def _shared_net_flow() -> ConditionalRealNVP:
    return _random_flow(4, "shared_net")


@pytest.mark.parametrize("make", [_random_flow, _shared_net_flow, _gaussian_prior])
def test_numpy_inverse_matches_torch(make) -> None:
    """The numpy copy the hierarchical algorithms act with computes the same z as `inverse`, for a
    batch and for one row."""
    prior = make().float()
    g = torch.Generator().manual_seed(2)
    n = torch.randn(32, prior.latent_dim, generator=g) * 1.5
    s = torch.randn(32, OBS, generator=g)
    with torch.no_grad():
        expected = prior.inverse(n, s).numpy()
    inverse = prior.numpy_inverse()
    np.testing.assert_allclose(inverse(n.numpy(), s.numpy()), expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(
        inverse(n[3].numpy(), s[3].numpy()), expected[3], rtol=1e-5, atol=1e-5
    )


def test_skill_model_numpy_prior_inverse_normalizes_like_torch() -> None:
    """`SkillModel.numpy_prior_inverse` takes raw observations, as `prior_inverse` does."""
    cfg = resolve_skill_config("reskill", {"flow_hidden": 32})
    torch.manual_seed(3)
    model = SkillModel(OBS, 2, cfg).eval()
    with torch.no_grad():
        for p in model.prior.parameters():
            p.normal_(0.0, 0.15)
        model.obs_mean.copy_(torch.linspace(-1.0, 1.0, OBS))
        model.obs_std.copy_(torch.linspace(0.5, 2.0, OBS))
    g = torch.Generator().manual_seed(4)
    n, obs = torch.randn(8, cfg.latent_dim, generator=g), torch.randn(8, OBS, generator=g) * 3
    with torch.no_grad():
        expected = model.prior_inverse(n, obs).numpy()
    inverse = model.numpy_prior_inverse()
    np.testing.assert_allclose(inverse(n.numpy(), obs.numpy()), expected, rtol=1e-5, atol=1e-5)


def test_reskill_coupling_log_scale_stays_within_one_per_coupling() -> None:
    """ReSkill's scale net ends in tanh: however large the weights and inputs, one coupling
    scales each entry by at most e^±1 (so z can shrink by e^-2 per dimension over the flow's
    two couplings on it, not e^-6 as with the shared net's 3·tanh(raw/3))."""
    flow = _random_flow(4, "reskill")
    with torch.no_grad():
        for p in flow.parameters():
            p.mul_(40.0)  # saturate the tanh
    g = torch.Generator().manual_seed(3)
    z = torch.randn(256, 4, generator=g, dtype=torch.float64) * 10
    s = torch.randn(256, OBS, generator=g, dtype=torch.float64) * 10
    with torch.no_grad():
        for coupling in flow.couplings:
            n, log_det = coupling(z, s)
            kept, _ = coupling._halves(z)
            log_s = coupling.scale_net(torch.cat([kept, s], -1))
            assert log_s.abs().max() <= 1.0
            assert log_s.abs().max() > 0.99  # saturated: the bound is what holds it
            torch.testing.assert_close(log_det, log_s.sum(-1))
            assert log_det.abs().max() <= 2.0  # two entries move per coupling (d = 4)
            z = n
        shared = _random_flow(4, "shared_net")
        for p in shared.parameters():
            p.mul_(40.0)
        z = torch.randn(256, 4, generator=g, dtype=torch.float64)
        _, log_det = shared(z, s)
        assert log_det.abs().max() > 2.0 * 4  # ours scales far further over its four couplings


def test_reskill_coupling_splits_z_in_halves_and_flips_every_other_layer() -> None:
    """As ReSkill's `stacked_NVP`: layer 0 keeps z[:2] and moves z[2:], layer 1 the other way,
    each through its own scale and shift networks."""
    flow = _random_flow(4, "reskill")
    z = torch.randn(16, 4, dtype=torch.float64)
    s = torch.randn(16, OBS, dtype=torch.float64)
    with torch.no_grad():
        for i, coupling in enumerate(flow.couplings):
            n, _ = coupling(z, s)
            kept = slice(2, 4) if i % 2 else slice(0, 2)
            moved = slice(0, 2) if i % 2 else slice(2, 4)
            torch.testing.assert_close(n[:, kept], z[:, kept], atol=0, rtol=0)
            assert not torch.allclose(n[:, moved], z[:, moved])
            assert coupling.scale_net is not coupling.shift_net
            assert isinstance(coupling.scale_net[-1], torch.nn.Tanh)
            assert not isinstance(coupling.shift_net[-1], torch.nn.Tanh)
            assert isinstance(coupling.scale_net[1], torch.nn.LeakyReLU)
