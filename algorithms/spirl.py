"""SPiRL: skill-prior RL (Pertsch et al., CoRL 2020), on the shared skill stage and the SAC core.

Facts from `shared/reference/algorithms.md`, "SPiRL" (clvrai/spirl `spirl/rl/agents/
prior_sac_agent.py`, `rl/policies/prior_policies.py`); every config field names its source, and
"ours" marks a choice the reference does not make. No code is taken from SPiRL's repository.

- The high level (HL) is a SAC over the skill latent z that acts at every episode start and then
  every H env steps; the skill is run by the frozen closed-loop decoder a_t = decoder(s_t, z).
  An HL transition is (s, z, R, s', terminated) with R the undiscounted sum of the (up to) H env
  rewards; a skill cut short by the episode's end is stored with its shorter sum.
- The HL policy is a Gaussian over a pre-tanh u with z = z_scale·tanh(u) (z_scale = 2), whose
  network is a copy of the skill prior's MLP (the same architecture and initial weights).
- In place of SAC's entropy term: policy loss −min(Q1, Q2) + α·KL(π(u|s) ‖ p(u|s)), target value
  min Q̄(s', z') − α·KL(π(·|s') ‖ p(·|s')); the KL is a Monte-Carlo estimate over 10 samples of the
  pre-tanh Gaussian (the prior, a Gaussian over z, is evaluated at u: the reference's quirk),
  clamped to ±100. α = exp(log α) starts at 1 and is tuned toward a target divergence δ with the
  loss −log α·(KL − δ) (α grows while KL > δ).
- Warm-up: the first `warmup_steps` env steps act with z = z_scale·tanh(u), u ~ p(u|s), and do not
  update; afterwards `updates_per_hl_step` (1) gradient steps follow every stored HL transition.
  All budgets (warm-up included) count env steps, as the harness does.

The update is `algorithms.common.sac_core.SACCore` with `compute_target` and `actor_loss`
overridden (`SPiRLCore`). The α loss of the core, −log α·(log π + target_entropy), becomes SPiRL's
when `actor_loss` returns the KL in place of log π and target_entropy = −δ. The training loop
follows the harness's checkpoint-at-reset rule (see `algorithms.base`): its locals (the current
observation, skill, its start state, reward sum and step count) all start afresh at `reset()`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import gymnasium as gym
import numpy as np
import torch
from pydantic import Field
from torch import nn

from algorithms.base import Algorithm, AlgorithmConfig, PositiveFloat, PositiveInt, TrainContext
from algorithms.common.networks import SquashedGaussianPolicy
from algorithms.common.replay import Batch, ReplayBuffer
from algorithms.common.sac_core import SACCore, _adam
from algorithms.registry import register_algorithm
from algorithms.skills.config import SkillSelection
from algorithms.skills.model import SkillModel, frozen_closed_loop_model
from algorithms.skills.priors import GaussianMLPPrior

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class SPiRLConfig(AlgorithmConfig):
    """Hyper-parameters of SPiRL (the high-level SAC with a KL to the skill prior)."""

    skills: SkillSelection = Field(default_factory=lambda: SkillSelection(preset="spirl"))
    """The skill model: preset + overrides (SPiRL: its closed-loop model, preset `spirl`)."""
    gamma: Annotated[float, Field(gt=0, le=1)] = 0.99
    """Discount per high-level step, not γ^H (SPiRL: 0.99)."""
    tau: Annotated[float, Field(gt=0, le=1)] = 5e-3
    """Polyak coefficient of the target critics, per update (SPiRL: 5e-3)."""
    batch_size: PositiveInt = 256
    """HL transitions per minibatch (SPiRL: 256)."""
    buffer_size: PositiveInt = 1_000_000
    """Replay capacity in HL transitions (ours: SAC's 1e6; the reference lists none)."""
    warmup_steps: Annotated[int, Field(ge=0)] = 5000
    """Env steps at the start that act with prior samples and do not update (SPiRL: 5e3)."""
    policy_lr: PositiveFloat = 3e-4
    """Adam learning rate of the HL policy (SPiRL: 3e-4)."""
    q_lr: PositiveFloat = 3e-4
    """Adam learning rate of the critics (SPiRL: 3e-4)."""
    alpha_lr: PositiveFloat = 3e-4
    """Adam learning rate of log α (SPiRL: 3e-4, its one lr)."""
    critic_hidden_sizes: Annotated[tuple[PositiveInt, ...], Field(min_length=1)] = (256, 256)
    """Hidden widths of each critic, ReLU (SPiRL: 2×256; 5×256 for kitchen)."""
    alpha: PositiveFloat = 1.0
    """KL coefficient α: initial value, or fixed value without autotune (SPiRL: starts at 1)."""
    autotune: bool = True
    """Tune α toward `target_divergence` (SPiRL: on)."""
    target_divergence: PositiveFloat = 5.0
    """δ, the KL that α is tuned toward (SPiRL: 5 for kitchen and block stacking, 1 for maze)."""
    kl_estimator: Literal["monte_carlo", "analytic"] = "monte_carlo"
    """KL(π ‖ p) estimate: Monte-Carlo on the pre-tanh Gaussian (SPiRL) or the closed form."""
    kl_samples: PositiveInt = 10
    """Samples of the Monte-Carlo KL estimate (SPiRL: 10)."""
    kl_clamp: PositiveFloat = 100.0
    """The KL estimate of each state is clamped to ±this (SPiRL: 100)."""
    z_scale: PositiveFloat = 2.0
    """z = z_scale·tanh(u): the HL action box is ±z_scale (SPiRL: 2)."""
    init_policy_from_prior: bool = True
    """Start the HL policy network from the prior's weights (SPiRL: yes); else re-initialise it."""
    log_std_bounds: tuple[float, float] = (-10.0, 2.0)
    """Clamp of the HL policy's pre-tanh log-std (ours: the same as the skill prior's)."""
    updates_per_hl_step: PositiveInt = 1
    """Gradient steps per stored HL transition after warm-up (SPiRL: 1, our reading of it)."""
    clip_actions: bool = True
    """Clip the decoder's actions to the action box (ours; the envs clip to it too)."""
    log_interval: PositiveInt = 100
    """Log training diagnostics every this many updates (ours)."""


def gaussian_log_prob(x: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(x; mean, exp(log_std)²) summed over the last axis (broadcasting)."""
    return (-0.5 * ((x - mean) * torch.exp(-log_std)).square() - log_std - _HALF_LOG_2PI).sum(-1)


def gaussian_kl(
    mean_q: torch.Tensor, log_std_q: torch.Tensor, mean_p: torch.Tensor, log_std_p: torch.Tensor
) -> torch.Tensor:
    """The closed-form KL(N_q ‖ N_p) of diagonal Gaussians, summed over the last axis."""
    var_ratio = torch.exp(2.0 * (log_std_q - log_std_p))
    mahalanobis = ((mean_q - mean_p) * torch.exp(-log_std_p)).square()
    return (0.5 * (var_ratio + mahalanobis - 1.0) - (log_std_q - log_std_p)).sum(-1)


def monte_carlo_kl(
    mean_q: torch.Tensor,
    log_std_q: torch.Tensor,
    mean_p: torch.Tensor,
    log_std_p: torch.Tensor,
    samples: int,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """mean over `samples` reparameterised u ~ N_q of log N_q(u) − log N_p(u), per row
    (differentiable in the q parameters; SPiRL's estimator)."""
    noise = torch.randn(
        (samples, *mean_q.shape), generator=generator, device=mean_q.device, dtype=mean_q.dtype
    )
    u = mean_q + torch.exp(log_std_q) * noise
    return (gaussian_log_prob(u, mean_q, log_std_q) - gaussian_log_prob(u, mean_p, log_std_p)).mean(
        0
    )


class PriorInitPolicy(SquashedGaussianPolicy):
    """The HL policy π(u|s) = N(μ(s), σ(s)), z = z_scale·tanh(u): a copy of the skill prior's MLP
    (raw observations in, normalised with the skill model's statistics as the prior's are).

    A `SquashedGaussianPolicy` (as SAC's actor: `sample`, `sample_action`, `deterministic`), so
    `SACCore` uses it as its actor, plus `sample_with_distribution` for the KL."""

    obs_mean: torch.Tensor
    obs_std: torch.Tensor

    def __init__(
        self,
        skills: SkillModel,
        z_scale: float,
        log_std_bounds: tuple[float, float],
        from_prior: bool = True,
    ) -> None:
        super().__init__()
        prior = skills.prior
        if not isinstance(prior, GaussianMLPPrior):
            raise ValueError("SPiRL needs the Gaussian MLP skill prior (skills preset 'spirl')")
        self.net = copy.deepcopy(prior.net).requires_grad_(True)
        if not from_prior:
            for module in self.net.modules():
                if isinstance(module, nn.Linear):
                    module.reset_parameters()
        self.log_std_min, self.log_std_max = log_std_bounds
        n_z = skills.latent_dim
        self.register_buffer("obs_mean", skills.obs_mean.detach().clone())
        self.register_buffer("obs_std", skills.obs_std.detach().clone())
        self.register_buffer("center", torch.zeros(n_z))
        self.register_buffer("scale", torch.full((n_z,), float(z_scale)))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The pre-tanh Gaussian's mean and clamped log-std."""
        mean, log_std = self.net((obs - self.obs_mean) / self.obs_std).chunk(2, dim=-1)
        return mean, log_std.clamp(self.log_std_min, self.log_std_max)

    def sample_with_distribution(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """A reparameterised z and the (mean, log-std) of the pre-tanh Gaussian it came from."""
        mean, log_std = self(obs)
        noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        z = torch.tanh(torch.addcmul(mean, log_std.exp(), noise)) * self.scale
        return z, mean, log_std


class SPiRLCore(SACCore):
    """`SACCore` with the prior-initialised HL policy and the KL to the skill prior in place of
    the entropy term (in the target, the policy loss and the α loss)."""

    actor: PriorInitPolicy  # type: ignore[assignment]

    def __init__(
        self,
        obs_dim: int,
        skills: SkillModel,
        config: SPiRLConfig,
        device: torch.device,
        seed: int,
    ) -> None:
        """Weights come from torch's global RNG (build inside `torch.random.fork_rng`)."""
        n_z = skills.latent_dim
        bound = np.full(n_z, config.z_scale, dtype=np.float32)
        super().__init__(
            obs_dim,
            -bound,
            bound,
            hidden_sizes=config.critic_hidden_sizes,
            gamma=config.gamma,
            tau=config.tau,
            policy_lr=config.policy_lr,
            q_lr=config.q_lr,
            alpha_lr=config.alpha_lr,
            alpha=config.alpha,
            autotune=config.autotune,
            # The core's α loss −log α·(x + target_entropy) with x = KL is SPiRL's −log α·(KL − δ).
            target_entropy=-config.target_divergence,
            device=device,
            seed=seed,
        )
        self.skills = skills
        self.kl_estimator, self.kl_samples = config.kl_estimator, config.kl_samples
        self.kl_clamp = config.kl_clamp
        # The prior-shaped policy replaces the core's actor (and its optimiser).
        self.actor = PriorInitPolicy(
            skills, config.z_scale, config.log_std_bounds, config.init_policy_from_prior
        ).to(self.device)
        self.actor_optimizer = _adam(list(self.actor.parameters()), config.policy_lr, self.device)

    def prior_distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(μ, log σ) of the frozen skill prior p(·|s)."""
        prior = self.skills.prior
        assert isinstance(prior, GaussianMLPPrior)
        with torch.no_grad():
            return prior.distribution(self.skills.normalize(obs))

    def kl_to_prior(
        self, obs: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
    ) -> torch.Tensor:
        """KL(π(u|s) ‖ p(u|s)) per row, clamped to ±kl_clamp (differentiable in π)."""
        prior_mean, prior_log_std = self.prior_distribution(obs)
        if self.kl_estimator == "analytic":
            kl = gaussian_kl(mean, log_std, prior_mean, prior_log_std)
        else:
            kl = monte_carlo_kl(
                mean, log_std, prior_mean, prior_log_std, self.kl_samples, self.generator
            )
        return kl.clamp(-self.kl_clamp, self.kl_clamp)

    @torch.no_grad()
    def compute_target(self, batch: Batch) -> torch.Tensor:
        """y = R + γ·(1 − terminated)·(min Q̄(s', z') − α·KL(π(·|s') ‖ p(·|s'))), z' ~ π(·|s')."""
        next_z, mean, log_std = self.actor.sample_with_distribution(batch.next_obs, self.generator)
        next_q = self.critic_target(batch.next_obs, next_z).amin(0)
        value = next_q - self.alpha * self.kl_to_prior(batch.next_obs, mean, log_std)
        return batch.reward + self.gamma * (1.0 - batch.terminated) * value

    def actor_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean(α·KL(π(·|s) ‖ p(·|s)) − min Q(s, z̃)), z̃ ~ π(·|s), and the KL per row (which the
        core's α loss uses in place of log π)."""
        z, mean, log_std = self.actor.sample_with_distribution(obs, self.generator)
        kl = self.kl_to_prior(obs, mean, log_std)
        q = self.critic(obs, z).amin(0)
        return (self.alpha * kl - q).mean(), kl

    def update(self, batch: Batch, diagnostics: bool = False) -> dict[str, torch.Tensor] | None:
        """The core's update; its "entropy" diagnostic (−mean of what `actor_loss` returned) is
        reported as "kl"."""
        info = super().update(batch, diagnostics)
        if info is not None:
            info["kl"] = -info.pop("entropy")
        return info


class HierarchicalPolicy:
    """Deterministic SPiRL policy: the HL mean skill at the episode start and every H steps, the
    decoder's action in between. `reset()` drops the current skill."""

    def __init__(
        self,
        actor: PriorInitPolicy,
        skills: SkillModel,
        action_low: np.ndarray | None,
        action_high: np.ndarray | None,
        device: torch.device,
    ) -> None:
        self.actor, self.skills, self.device = actor, skills, device
        self.low, self.high = action_low, action_high
        self.horizon = skills.horizon
        self.z: torch.Tensor | None = None
        self.t = 0

    def reset(self) -> None:
        self.z, self.t = None, 0

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        if self.z is None or self.t % self.horizon == 0:
            self.z = self.actor.deterministic(x)
        self.t += 1
        action = self.skills.decode(x, self.z)[0].cpu().numpy()
        if self.low is not None and self.high is not None:
            action = np.clip(action, self.low, self.high)
        return action


_BLOCK_TASKS = ("table_cleanup", "slippery_push", "pyramid_stack", "place_multigoal")


@register_algorithm(
    "spirl",
    # SPiRL: δ = 5 for block stacking (the block family's tasks). The reference gives no δ for the
    # hook family, which keeps the field's default.
    task_defaults={f"reskill/{name}": {"target_divergence": 5.0} for name in _BLOCK_TASKS},
)
class SPiRL(Algorithm):
    """SPiRL: high-level SAC over skills regularised toward the learned skill prior (KL)."""

    config_class = SPiRLConfig
    config: SPiRLConfig
    needs_skills = True

    def __init__(
        self,
        config: AlgorithmConfig,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        seed: int,
        device: torch.device,
        skills: Any | None = None,
    ) -> None:
        super().__init__(config, observation_space, action_space, seed, device, skills)
        assert isinstance(config, SPiRLConfig)
        self.skill_model = frozen_closed_loop_model(skills, "SPiRL", "spirl", device)
        obs_dim = int(np.prod(observation_space.shape))
        self.horizon = self.skill_model.horizon
        self.action_low = np.asarray(action_space.low, dtype=np.float32)
        self.action_high = np.asarray(action_space.high, dtype=np.float32)

        # Independent streams from the seed: initial weights, torch noise (policy and prior
        # samples, KL samples), numpy (minibatch indices). See `algorithms.sac`.
        init_seq, noise_seq, numpy_seq = np.random.SeedSequence(seed).spawn(3)
        with torch.random.fork_rng(devices=[]):
            torch.default_generator.manual_seed(int(init_seq.generate_state(1)[0]))
            self.core = SPiRLCore(
                obs_dim, self.skill_model, config, device, int(noise_seq.generate_state(1)[0])
            )
        self.rng = np.random.default_rng(numpy_seq)
        self.replay = ReplayBuffer(
            obs_dim, self.skill_model.latent_dim, config.buffer_size, rng=self.rng
        )

    # -- acting --------------------------------------------------------------------------------

    @torch.no_grad()
    def choose_skill(self, obs: np.ndarray, ctx: TrainContext) -> np.ndarray:
        """The HL action z for `obs`: squashed prior sample during warm-up, else a policy sample."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        if ctx.steps < self.config.warmup_steps:
            u = self.skill_model.prior_sample(x, self.core.generator)
            z = torch.tanh(u) * self.config.z_scale
        else:
            z = self.core.actor.sample_action(x, self.core.generator)
        return z[0].cpu().numpy()

    @torch.no_grad()
    def decode(self, obs: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The frozen decoder's env action for (s, z)."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        zt = torch.as_tensor(z, dtype=torch.float32, device=self.device).unsqueeze(0)
        action = self.skill_model.decode(x, zt)[0].cpu().numpy()
        if self.config.clip_actions:
            action = np.clip(action, self.action_low, self.action_high)
        return action

    # -- training ------------------------------------------------------------------------------

    def train(self, ctx: TrainContext) -> None:
        cfg = self.config
        while not ctx.done:
            # Checkpoints happen here; every loop local below starts afresh at reset.
            obs, _ = ctx.env.reset()
            episode_over = False
            while not (episode_over or ctx.done):
                # The high level acts: at the episode start and after every H env steps.
                skill_obs, z = obs, self.choose_skill(obs, ctx)
                skill_return, skill_steps, terminated = 0.0, 0, False
                while skill_steps < self.horizon and not (episode_over or ctx.done):
                    obs, reward, term, trunc, _ = ctx.env.step(self.decode(obs, z))
                    skill_return += float(reward)  # undiscounted sum of the env rewards
                    skill_steps += 1
                    terminated = bool(term)
                    episode_over = bool(term or trunc)
                if skill_steps < self.horizon and not episode_over:
                    break  # the budget ended mid-skill: no HL transition (the run is over)
                # Only `terminated` stops the bootstrap (a time limit is a truncation).
                self.replay.add(skill_obs, z, skill_return, obs, terminated)
                if ctx.steps >= cfg.warmup_steps:
                    for _ in range(cfg.updates_per_hl_step):
                        self._update(ctx)

    def _update(self, ctx: TrainContext) -> None:
        batch = self.replay.sample(self.config.batch_size, self.rng, self.core.device)
        log_now = (self.core.num_updates + 1) % self.config.log_interval == 0
        info = self.core.update(batch, diagnostics=log_now)
        if info is not None:
            ctx.log({key: value.item() for key, value in info.items()})

    def eval_policy(self) -> HierarchicalPolicy:
        """The hierarchical deterministic policy on a snapshot of the current HL policy."""
        actor = copy.deepcopy(self.core.actor).eval()
        clip = self.config.clip_actions
        return HierarchicalPolicy(
            actor,
            self.skill_model,
            self.action_low if clip else None,
            self.action_high if clip else None,
            self.device,
        )

    # -- state ---------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """HL networks, targets, optimisers, log α, replay, RNG states, update count (a snapshot;
        the frozen skill model is an artifact, rebuilt from the config)."""
        return {
            "core": self.core.state_dict(),
            "replay": self.replay.state_dict(),
            "numpy_rng": copy.deepcopy(self.rng.bit_generator.state),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.core.load_state_dict(state["core"])
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = copy.deepcopy(dict(state["numpy_rng"]))
