"""SPiRL: skill-prior RL (Pertsch et al., CoRL 2020), on the shared skill stage and the SAC core.

Facts from closed-loop SPiRL's RL code (clvrai/spirl `spirl/rl/train.py`,
`rl/components/sampler.py`, `rl/components/agent.py`, `rl/agents/ac_agent.py`,
`rl/agents/prior_sac_agent.py`, `rl/policies/prior_policies.py`, `configs/hrl/block_stacking/
spirl_cl/conf.py`; `docs/fidelity.md` has the table); every config field names its source, and
"ours" marks a choice the reference does not make. No code is taken from SPiRL's repository.

- The high level (HL) is a SAC over the skill latent z that acts at every episode start and then
  every H env steps; the skill is run by the frozen closed-loop decoder a_t = decoder(s_t, z).
  An HL transition is (s, z, R, s', terminated) with s the state z was chosen in, s' the state the
  next skill is chosen in, and R the undiscounted sum of the (up to) H env rewards; a skill cut
  short by the episode's end is stored with its shorter sum. (SPiRL's sampler stores s and s' one
  env step late, s_{kH+1} and s_{(k+1)H+1}, except at an episode's first skill; we do not.)
- A time-limit end is stored as terminal by default (`timeout_as_terminal`), as SPiRL's sampler
  does; `timeout_as_terminal=False` bootstraps through it (the correct MDP treatment).
- The HL policy is a Gaussian over a pre-tanh u with z = z_scale·tanh(u) (z_scale = 2), whose
  network is a copy of the skill prior's MLP (the same architecture and initial weights). BatchNorm
  layers in that copy stay in eval mode (running statistics frozen), as SPiRL's prior-initialised
  policy runs them (`no_batchnorm_update`: "BN updates harm the initialized policy").
- In place of SAC's entropy term: policy loss −min(Q1, Q2) + α·KL(π(u|s) ‖ p(u|s)), target value
  min Q̄(s', z') − α·KL(π(·|s') ‖ p(·|s')); the KL is a Monte-Carlo estimate over 10 samples of the
  pre-tanh Gaussian (the prior, a Gaussian over z, is evaluated at u: the reference's quirk),
  clamped to ±100. α = exp(log α) starts at 1 and is tuned toward a target divergence δ with the
  loss −log α·(KL − δ) (α grows while KL > δ; SPiRL's α·(δ − KL) has the same gradient sign in
  log α, scaled by α).
- Warm-up: the first `warmup_hl_steps` HL transitions (SPiRL: 5e3, which its hierarchical sampler
  counts in HL transitions, so about 5e4 env steps at H = 10) act with z = z_scale·tanh(u),
  u ~ p(u|s), and no update happens before their end; afterwards `updates_per_hl_step` (1)
  gradient steps follow every stored HL transition. The run's budget counts env steps, warm-up
  included (the harness's rule; SPiRL leaves the warm-up out of its step count).
- Evaluation samples the HL policy (`eval_mode="stochastic"`), as SPiRL's evaluation rollouts do,
  with noise from a generator seeded by the run's seed and the episode's index within the
  evaluation, so reruns and resumed runs give the same evaluation rows.

The update is `algorithms.common.sac_core.SACCore` with `compute_target` and `actor_loss`
overridden (`SPiRLCore`), and its critics rebuilt as SPiRL's (LeakyReLU, Xavier-normal init). The
α loss of the core, −log α·(log π + target_entropy), becomes SPiRL's when `actor_loss` returns the
KL in place of log π and target_entropy = −δ. The training loop follows the harness's
checkpoint-at-reset rule (see `algorithms.base`): its locals (the current observation, skill, its
start state, reward sum and step count) all start afresh at `reset()`; the count of stored HL
transitions (the warm-up's clock) is in `state_dict()`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any, Literal, Self

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from algorithms.base import (
    Algorithm,
    AlgorithmConfig,
    TrainContext,
)
from algorithms.common.networks import (
    EnsembleLinear,
    QEnsemble,
    SquashedGaussianPolicy,
    relu_inplace,
)
from algorithms.common.replay import Batch, ReplayBuffer
from algorithms.common.sac_core import SACCore, make_adam
from algorithms.common.seeding import STREAMS, seed_streams, seeded_init
from algorithms.configs import SPiRLConfig
from algorithms.skills.model import SkillModel, frozen_closed_loop_model
from algorithms.skills.priors import GaussianMLPPrior

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)

_BATCH_NORM = (nn.BatchNorm1d, nn.BatchNorm2d, nn.BatchNorm3d)

_EVAL_NOISE_STREAM = STREAMS
"""Spawn-key slot of the evaluation noise: the training streams (`seed_streams`) are below it."""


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
    `SACCore` uses it as its actor, plus `sample_with_distribution` for the KL.

    BatchNorm layers of the copied MLP (if the prior has any) stay in eval mode whatever `train()`
    says: they normalise with the prior's running statistics, which never change (SPiRL runs its
    prior-initialised policy under `no_batchnorm_update`, prior_policies.py:33-35); their affine
    weights are trained with the rest."""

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
                if isinstance(module, (nn.Linear, *_BATCH_NORM)):
                    module.reset_parameters()  # BatchNorm: also its running statistics
        self.log_std_min, self.log_std_max = log_std_bounds
        n_z = skills.latent_dim
        self.register_buffer("obs_mean", skills.obs_mean.detach().clone())
        self.register_buffer("obs_std", skills.obs_std.detach().clone())
        self.register_buffer("center", torch.zeros(n_z))
        self.register_buffer("scale", torch.full((n_z,), float(z_scale)))
        self.train()

    def train(self, mode: bool = True) -> Self:
        """`nn.Module.train`, except that BatchNorm layers always stay in eval mode."""
        super().train(mode)
        for module in self.modules():
            if isinstance(module, _BATCH_NORM):
                module.eval()
        return self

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


def _leaky_relu() -> nn.Module:
    """LeakyReLU(0.2) in place (SPiRL's MLP blocks; in place is safe after a linear layer)."""
    return nn.LeakyReLU(0.2, inplace=True)


def build_critic(obs_dim: int, n_z: int, config: SPiRLConfig) -> QEnsemble:
    """Twin critics Q(s, z) with the config's widths, activation and init (torch's global RNG)."""
    activation = _leaky_relu if config.critic_activation == "leaky_relu" else relu_inplace
    critic = QEnsemble(obs_dim, n_z, config.critic_hidden_sizes, 2, activation)
    if config.critic_init == "xavier_normal":
        with torch.no_grad():
            for layer in critic.layers:
                assert isinstance(layer, EnsembleLinear)
                std = math.sqrt(2.0 / (layer.in_dim + layer.out_dim))
                layer.weight.normal_(0.0, std)
                layer.bias.zero_()
    return critic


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
        """Weights come from torch's global RNG (build inside `seeded_init`)."""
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
        self.reward_scale = config.reward_scale
        # The prior-shaped policy replaces the core's actor (and its optimiser).
        self.actor = PriorInitPolicy(
            skills, config.z_scale, config.log_std_bounds, config.init_policy_from_prior
        ).to(self.device)
        self.actor_optimizer = make_adam(
            list(self.actor.parameters()), config.policy_lr, self.device
        )
        # SPiRL's critics (LeakyReLU(0.2), Xavier-normal weights) replace the core's.
        self.critic = build_critic(obs_dim, n_z, config).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.critic_optimizer = make_adam(list(self.critic.parameters()), config.q_lr, self.device)
        self._critic_params = list(self.critic.parameters())
        self._target_params = list(self.critic_target.parameters())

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
        """y = c·R + γ·(1 − terminated)·(min Q̄(s', z') − α·KL(π(·|s') ‖ p(·|s'))), z' ~ π(·|s'),
        c the reward scale."""
        next_z, mean, log_std = self.actor.sample_with_distribution(batch.next_obs, self.generator)
        next_q = self.kernels.q(self.critic_target, batch.next_obs, next_z).amin(0)
        value = next_q - self.alpha * self.kl_to_prior(batch.next_obs, mean, log_std)
        reward = batch.reward * self.reward_scale  # ×1.0 (the default) is exact: same numbers
        return reward + self.gamma * (1.0 - batch.terminated) * value

    def actor_loss(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean(α·KL(π(·|s) ‖ p(·|s)) − min Q(s, z̃)), z̃ ~ π(·|s), and the KL per row (which the
        core's α loss uses in place of log π)."""
        z, mean, log_std = self.actor.sample_with_distribution(obs, self.generator)
        kl = self.kl_to_prior(obs, mean, log_std)
        q = self.kernels.q_of_action(self.critic, obs, z).amin(0)
        return (self.alpha * kl - q).mean(), kl

    def update(self, batch: Batch, diagnostics: bool = False) -> dict[str, torch.Tensor] | None:
        """The core's update; its "entropy" diagnostic (−mean of what `actor_loss` returned) is
        reported as "kl"."""
        info = super().update(batch, diagnostics)
        if info is not None:
            info["kl"] = -info.pop("entropy")
        return info


def eval_noise_seed(seed: int, episode: int) -> int:
    """The seed of the HL policy noise in evaluation episode `episode` (0-based, counted by the
    policy's resets) of a run with seed `seed`: independent of every training stream."""
    sequence = np.random.SeedSequence(seed, spawn_key=(_EVAL_NOISE_STREAM, episode))
    return int(sequence.generate_state(1)[0])


class HierarchicalPolicy:
    """The SPiRL policy: an HL skill at the episode start and every H steps, the decoder's action
    in between. The skill is the HL mean (deterministic) or, with `noise_seed`, a policy sample
    whose noise restarts at every `reset()` from `eval_noise_seed(noise_seed, resets so far)`:
    episode i of every evaluation draws the same noise, whatever ran before (as the harness gives
    episode i the same start state). `reset()` also drops the current skill."""

    def __init__(
        self,
        actor: PriorInitPolicy,
        skills: SkillModel,
        action_map: Literal["clip", "tanh", "none"],
        action_low: np.ndarray,
        action_high: np.ndarray,
        device: torch.device,
        noise_seed: int | None = None,
    ) -> None:
        self.actor, self.skills, self.device = actor, skills, device
        self.action_map, self.low, self.high = action_map, action_low, action_high
        self.horizon = skills.horizon
        self.noise_seed = noise_seed
        self.generator: torch.Generator | None = None
        if noise_seed is not None:
            self.generator = torch.Generator(device).manual_seed(eval_noise_seed(noise_seed, 0))
        self.resets = 0
        self.z: torch.Tensor | None = None
        self.t = 0

    def reset(self) -> None:
        self.z, self.t = None, 0
        if self.generator is not None and self.noise_seed is not None:
            self.generator.manual_seed(eval_noise_seed(self.noise_seed, self.resets))
        self.resets += 1

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        if self.z is None or self.t % self.horizon == 0:
            if self.generator is None:
                self.z = self.actor.deterministic(x)
            else:
                self.z = self.actor.sample_action(x, self.generator)
        self.t += 1
        action = self.skills.decode(x, self.z)[0]
        return map_action(action, self.action_map, self.low, self.high)


def map_action(
    action: torch.Tensor, how: Literal["clip", "tanh", "none"], low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """The decoder's output as the env action: clipped to [low, high], tanh-squashed, or as is."""
    if how == "tanh":
        return torch.tanh(action).cpu().numpy()
    out = action.cpu().numpy()
    return np.clip(out, low, high) if how == "clip" else out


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
        skills: SkillModel | None = None,
    ) -> None:
        super().__init__(config, observation_space, action_space, seed, device, skills)
        assert isinstance(config, SPiRLConfig)
        self.skill_model = frozen_closed_loop_model(skills, "SPiRL", "spirl", device)
        obs_dim = int(np.prod(observation_space.shape))
        self.horizon = self.skill_model.horizon
        self.action_low = np.asarray(action_space.low, dtype=np.float32)
        self.action_high = np.asarray(action_space.high, dtype=np.float32)

        # The seed's streams (`algorithms.common.seeding`): initial weights, torch noise (policy
        # and prior samples, KL samples), numpy (minibatch indices).
        streams = seed_streams(seed)
        with seeded_init(streams.init):
            self.core = SPiRLCore(obs_dim, self.skill_model, config, device, streams.noise)
        self.rng = np.random.default_rng(streams.numpy)
        self.replay = ReplayBuffer(
            obs_dim, self.skill_model.latent_dim, config.buffer_size, rng=self.rng
        )
        self.hl_transitions = 0
        """HL transitions stored so far (the warm-up's clock; in `state_dict`)."""

    # -- acting --------------------------------------------------------------------------------

    @property
    def warming_up(self) -> bool:
        """Whether fewer than `warmup_hl_steps` HL transitions are stored yet."""
        return self.hl_transitions < self.config.warmup_hl_steps

    @torch.no_grad()
    def choose_skill(self, obs: np.ndarray, ctx: TrainContext) -> np.ndarray:
        """The HL action z for `obs`: a squashed prior sample while warming up (SPiRL's warm-up
        samples its prior-initialised policy, not yet updated: the same distribution), else a
        policy sample."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        if self.warming_up:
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
        action = self.skill_model.decode(x, zt)[0]
        return map_action(action, self.config.action_squash, self.action_low, self.action_high)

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
                skill_return, skill_steps, terminated, truncated = 0.0, 0, False, False
                while skill_steps < self.horizon and not (episode_over or ctx.done):
                    obs, reward, term, trunc, _ = ctx.env.step(self.decode(obs, z))
                    skill_return += float(reward)  # undiscounted sum of the env rewards
                    skill_steps += 1
                    terminated, truncated = bool(term), bool(trunc)
                    episode_over = terminated or truncated
                if skill_steps < self.horizon and not episode_over:
                    break  # the budget ended mid-skill: no HL transition (the run is over)
                # A time limit (truncation) stops the bootstrap only with `timeout_as_terminal`.
                done = terminated or (truncated and cfg.timeout_as_terminal)
                self.replay.add(skill_obs, z, skill_return, obs, done)
                self.hl_transitions += 1
                # SPiRL: warm-up stores N transitions without updates, then every further
                # transition is followed by an update (train.py:103-104, 134-143).
                if self.hl_transitions > cfg.warmup_hl_steps:
                    for _ in range(cfg.updates_per_hl_step):
                        self._update(ctx)

    def _update(self, ctx: TrainContext) -> None:
        batch = self.replay.sample(self.config.batch_size, self.rng, self.core.device)
        log_now = (self.core.num_updates + 1) % self.config.log_interval == 0
        info = self.core.update(batch, diagnostics=log_now)
        if info is not None:
            ctx.log({key: value.item() for key, value in info.items()})

    def eval_policy(self) -> HierarchicalPolicy:
        """The hierarchical policy on a snapshot of the current HL policy: HL samples seeded from
        the run's seed and the episode index (`eval_mode="stochastic"`, SPiRL's), or the mean.
        It reads no training RNG, so evaluating does not change training."""
        actor = copy.deepcopy(self.core.actor).eval()
        stochastic = self.config.eval_mode == "stochastic"
        return HierarchicalPolicy(
            actor,
            self.skill_model,
            self.config.action_squash,
            self.action_low,
            self.action_high,
            self.device,
            noise_seed=self.seed if stochastic else None,
        )

    # -- state ---------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """HL networks, targets, optimisers, log α, replay, RNG states, update and HL-transition
        counts (a snapshot; the frozen skill model is an artifact, rebuilt from the config)."""
        return {
            "core": self.core.state_dict(),
            "replay": self.replay.state_dict(),
            "numpy_rng": copy.deepcopy(self.rng.bit_generator.state),
            "hl_transitions": self.hl_transitions,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.core.load_state_dict(state["core"])
        self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = copy.deepcopy(dict(state["numpy_rng"]))
        self.hl_transitions = int(state["hl_transitions"])
