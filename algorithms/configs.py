"""The typed configs of the built-in algorithms: pydantic only, no torch.

Each class is the `config_class` of its algorithm (`algorithms.sac.SAC`, `algorithms.spirl.SPiRL`,
`algorithms.reskill.ReSkill`, `algorithms.dsr.DSR`, which import torch) and is imported from those
modules too. They live here so that validating a suite, which checks every override against its
algorithm's config, imports no torch: the registry's built-in entries (`algorithms.builtin`) name
these classes and name the algorithm classes only by "module:Class", imported on first use.
Each field's source is the algorithm's paper or code, as its doc says; the algorithm's module
docstring says how the fields are used.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from algorithms.base import (
    AlgorithmConfig,
    HiddenSizes,
    NonNegativeInt,
    PositiveFloat,
    PositiveFraction,
    PositiveInt,
)
from algorithms.skills.config import SkillSelection

__all__ = ["DSRConfig", "HierarchicalPPOConfig", "ReSkillConfig", "SACConfig", "SPiRLConfig"]


class SACConfig(AlgorithmConfig):
    """Hyper-parameters of SAC."""

    gamma: PositiveFraction = 0.99
    """Discount factor (CleanRL and SB3: 0.99)."""
    tau: PositiveFraction = 0.005
    """Polyak coefficient of the target critics, per update (CleanRL and SB3: 0.005)."""
    batch_size: PositiveInt = 256
    """Minibatch size of each update (CleanRL and SB3: 256)."""
    buffer_size: PositiveInt = 1_000_000
    """Replay capacity in transitions (CleanRL and SB3: 1e6)."""
    learning_starts: NonNegativeInt = 5000
    """Env steps of uniform random actions before the first update (CleanRL: 5e3; SB3: 100)."""
    policy_lr: PositiveFloat = 3e-4
    """Adam learning rate of the actor (CleanRL and SB3: 3e-4)."""
    q_lr: PositiveFloat = 1e-3
    """Adam learning rate of the critics (CleanRL: 1e-3; SB3: 3e-4)."""
    alpha_lr: PositiveFloat = 1e-3
    """Adam learning rate of log α (CleanRL: q_lr, 1e-3; SB3: 3e-4)."""
    hidden_sizes: HiddenSizes = (256, 256)
    """Hidden layer widths of the actor and of each critic, ReLU (CleanRL and SB3: 256-256)."""
    alpha: PositiveFloat = 1.0
    """Entropy coefficient α: its initial value, or its fixed value without autotune (CleanRL and
    SB3: 1.0)."""
    autotune: bool = True
    """Tune α toward the target entropy (CleanRL `autotune`, SB3 `ent_coef="auto"`: on)."""
    target_entropy: float | None = None
    """Target policy entropy for α tuning; None means −dim(A) (CleanRL and SB3)."""
    log_std_bounds: tuple[float, float] = (-20.0, 2.0)
    """Clamp of the pre-tanh Gaussian's log-std (SB3: [-20, 2]; CleanRL squashes to [-5, 2])."""
    updates_per_step: PositiveInt = 1
    """Gradient steps per env step once learning (CleanRL and SB3: 1)."""
    log_interval: PositiveInt = 1000
    """Log training diagnostics every this many updates (ours; CleanRL logs every 100 steps)."""


class SPiRLConfig(AlgorithmConfig):
    """Hyper-parameters of SPiRL (the high-level SAC with a KL to the skill prior). Citations are
    clvrai/spirl files; "cl conf" is `configs/hrl/block_stacking/spirl_cl/conf.py`, the closed-loop
    block-stacking run our block tasks follow."""

    skills: SkillSelection = Field(default_factory=lambda: SkillSelection(preset="spirl"))
    """The skill model: preset + overrides (SPiRL: its closed-loop model, preset `spirl`)."""
    gamma: PositiveFraction = 0.99
    """Discount per high-level step, not γ^H (SPiRL: 0.99, rl/components/agent.py:32)."""
    reward_scale: PositiveFloat = 1.0
    """Factor on the HL reward in the critics' target (SPiRL: 1, rl/agents/ac_agent.py:104,134)."""
    tau: PositiveFraction = 5e-3
    """Polyak coefficient of the target critics, every update (SPiRL: 5e-3, agent.py:38)."""
    batch_size: PositiveInt = 256
    """HL transitions per minibatch (SPiRL: 256, cl conf:51)."""
    buffer_size: PositiveInt = 100_000
    """Replay capacity in HL transitions (SPiRL: 1e5, cl conf:38; kitchen: the 1e6 default)."""
    warmup_hl_steps: NonNegativeInt = 5000
    """HL transitions of prior samples before any update (SPiRL: 5e3 HL, cl conf:31, sampler.py)."""
    timeout_as_terminal: bool = True
    """Time limits stored as terminal (SPiRL, sampler.py:197-201); False: bootstrap (true MDP)."""
    eval_mode: Literal["stochastic", "deterministic"] = "stochastic"
    """Evaluation skills: seeded HL samples (SPiRL: ac_agent.py:28-36) or the mean (ours, SAC's)."""
    policy_lr: PositiveFloat = 3e-4
    """Adam learning rate of the HL policy (SPiRL: 3e-4, ac_agent.py:24)."""
    q_lr: PositiveFloat = 3e-4
    """Adam learning rate of the critics (SPiRL: 3e-4, ac_agent.py:101)."""
    alpha_lr: PositiveFloat = 3e-4
    """Adam learning rate of log α (SPiRL: 3e-4, ac_agent.py:102)."""
    critic_hidden_sizes: HiddenSizes = (256, 256, 256)
    """Critic hidden widths (SPiRL: n_layers 2, i.e. 3 × 256, cl conf:114-115; kitchen 6 × 256)."""
    critic_activation: Literal["leaky_relu", "relu"] = "leaky_relu"
    """Critic activation (SPiRL: LeakyReLU(0.2), modules/layers.py:47); relu: our SAC's."""
    critic_init: Literal["xavier_normal", "uniform"] = "xavier_normal"
    """Critic init (SPiRL: Xavier-normal, zero bias, layers.py:10-14); uniform: our SAC's."""
    alpha: PositiveFloat = 1.0
    """KL coefficient α: initial value, or fixed without autotune (SPiRL: 1, ac_agent.py:85)."""
    autotune: bool = True
    """Tune α toward `target_divergence` (SPiRL: on, fixed_alpha None, ac_agent.py:103)."""
    target_divergence: PositiveFloat = 5.0
    """δ, the constant KL target of α (SPiRL: td_schedule_params p=5, cl conf:127; 1 for maze)."""
    kl_estimator: Literal["monte_carlo", "analytic"] = "monte_carlo"
    """KL(π ‖ p): Monte-Carlo on the pre-tanh Gaussian (SPiRL, prior_policies.py:107) or exact."""
    kl_samples: PositiveInt = 10
    """Samples of the Monte-Carlo KL estimate (SPiRL: 10, prior_policies.py:108)."""
    kl_clamp: PositiveFloat = 100.0
    """The KL estimate of each state is clamped to ±this (SPiRL: 100, prior_policies.py:70)."""
    z_scale: PositiveFloat = 2.0
    """z = z_scale·tanh(u), the HL action box ±z_scale (SPiRL: max_action_range 2, cl conf:103)."""
    init_policy_from_prior: bool = True
    """Init the HL policy as the prior (SPiRL, prior_policies.py:37-47); else re-initialise it."""
    log_std_bounds: tuple[float, float] = (-10.0, 2.0)
    """Clamp of the HL policy's pre-tanh log-std (ours: the same as the skill prior's)."""
    updates_per_hl_step: PositiveInt = 1
    """Gradient steps per HL transition after warm-up (SPiRL: 1, train.py:134, agent.py:37)."""
    action_squash: Literal["clip", "tanh", "none"] = "tanh"
    """Decoder output -> env action: tanh (SPiRL: its low-level policy squashes the decoder's
    output, `rl/components/policy.py:28-29,42`; saturated actions ±1 execute as ±0.76), clip to
    the box (ours, what the skill model was trained on) or none."""
    log_interval: PositiveInt = 100
    """Log training diagnostics every this many updates (ours)."""


class HierarchicalPPOConfig(AlgorithmConfig):
    """Fields shared by the on-policy hierarchical algorithms. Defaults are ReSkill's
    (krishanrana/reskill `configs/rl/*/config.yaml`, `rl/agents/ppo_core.py`), which DSR's paper
    does not replace: we use them for DSR too (ours)."""

    skills: SkillSelection = Field(default_factory=lambda: SkillSelection(preset="reskill"))
    """The skill model: preset + overrides (ReSkill: its VAE and Real-NVP prior, preset reskill)."""
    hl_steps_per_epoch: PositiveInt = 3000
    """High-level steps collected per epoch before each update (ReSkill: 3000, summed over its 15
    MPI workers, 200 each); the epoch runs on to its episode's end."""
    gamma: PositiveFraction = 0.99
    """Discount per env step γ (ReSkill: 0.99)."""
    lam: Annotated[float, Field(ge=0, le=1)] = 0.97
    """GAE λ (ReSkill: 0.97)."""
    hidden_sizes: HiddenSizes = (64, 64)
    """Hidden widths of every policy and value MLP, tanh (ReSkill: hid 64, l 2)."""
    init_log_std: float = -0.5
    """Initial log-std of the Gaussian policies (ReSkill: −0.5)."""
    std_bounds: tuple[PositiveFloat, PositiveFloat] = (0.2, 1.0)
    """The policies' std is clipped to this range (ReSkill: [0.2, 1])."""
    clip_ratio: PositiveFloat = 0.3
    """PPO's clip ε, both levels (ReSkill: 0.3)."""
    pi_lr: PositiveFloat = 1e-4
    """Adam learning rate of the policies (ReSkill: 1e-4)."""
    vf_lr: PositiveFloat = 1e-3
    """Adam learning rate of the value functions (ReSkill: 1e-3)."""
    train_pi_iters: PositiveInt = 180
    """Most full-batch policy steps per epoch (ReSkill: 180)."""
    train_v_iters: PositiveInt = 180
    """Full-batch value steps per epoch (ReSkill: 180)."""
    hl_target_kl: PositiveFloat = 0.3
    """High-level PPO stops early past 1.5× this approximate KL (ReSkill: 0.3)."""
    residual_target_kl: PositiveFloat = 0.9
    """Residual PPO stops early past 1.5× this approximate KL (ReSkill: 0.9)."""
    clip_actions: bool = True
    """Clip the executed action to the action box (ours; the Fetch envs clip to it as well)."""


class ReSkillConfig(HierarchicalPPOConfig):
    """Hyper-parameters of ReSkill (defaults: its TableCleanup / SlippeyPush / Hook configs)."""

    gate_c: Annotated[float, Field(ge=0)] = 18_000
    """C, the env step at which the residual gate is ½ (ReSkill: 18000; PyramidStack 45000)."""
    gate_k: Annotated[float, Field(gt=0)] = 1e-3
    """k, the gate's steepness per env step (ReSkill: 1e-3; PyramidStack 1.25e-4)."""
    gate_workers: PositiveInt = 15
    """ReSkill's MPI workers: C and k count one worker's env steps, so the gate reads our run's
    env-step count divided by this (ReSkill: 15 workers; 1: C and k on the run's own count)."""
    test_weight: Annotated[float, Field(ge=0, le=1)] = 1.0
    """The residual weight of the evaluation policy (ReSkill: 1)."""


class DSRConfig(HierarchicalPPOConfig):
    """Hyper-parameters of DSR (the on-policy core's defaults are ReSkill's; see the docstring of
    `algorithms.dsr`, whose numbered points the fields name)."""

    refinement: Literal["rnd", "direct", "decoder", "none"] = "rnd"
    """rnd: w from the RND error (DSR); direct: w ≡ 1 on the residual (DirectRefinement); decoder:
    a fine-tuned copy of the decoder (DirectRefinement, second reading; ours: point 7); none: no
    residual (NoRefinement, the frozen skills)."""
    ta_discount: Literal["gamma_h", "gamma"] = "gamma_h"
    """The TA-MDP discount per skill: γ^h for a skill of h steps (DSR: γ̃ = γ^H), or γ (ablation)."""
    ta_reward: Literal["sum", "discounted"] = "sum"
    """A skill's TA-MDP reward: Σ_{j<h} r_{t+j} (SPiRL, ReSkill; DSR changes only the discount, our
    reading: point 2), or Σ_{j<h} γ^j r_{t+j} (ours)."""
    rnd_c: float = 0.4
    """c, the RND error at which w = ½ (DSR's Fig. 9 sweeps 0.2 to 0.6, unconfirmed; ours: the
    middle)."""
    rnd_k: Annotated[float, Field(lt=0)] = -300.0
    """k < 0, the mapping's steepness (DSR's Fig. 9 sweeps −400 to −200, unconfirmed; ours: the
    middle)."""
    rnd_hidden_sizes: HiddenSizes = (64, 64)
    """Hidden widths of the RND target and predictor, ReLU (ours)."""
    rnd_out_dim: PositiveInt = 16
    """Output size of the RND networks (ours)."""
    rnd_target_scale: PositiveFloat = 10.0
    """Multiplier of the target's outputs (ours): an untrained predictor's error on standard-normal
    inputs is then 0.9 to 1.7 (seeds 0-4), above c, so new pairs start unrefined (with 1: 0.02)."""
    rnd_error_scale: Literal["first_epoch", "epoch_mean", "fixed"] = "first_epoch"
    """first_epoch: e over the predictor's mean error on the first epoch's pairs after its update,
    then frozen (DSR: set "using a small number of online experiences"); epoch_mean: recalibrated
    after every update (ours); fixed: the raw error (ours). See the docstring, point 6."""
    rnd_input_norm: Literal["running", "skill_model"] = "running"
    """running: s whitened by running statistics of the RND's inputs, clipped to ±`rnd_input_clip`,
    z as it is (RND, Burda et al.: the observation only); skill_model: s normalised as the skill
    model does (ours, earlier: the raw observation under the presets)."""
    rnd_input_clip: PositiveFloat = 5.0
    """The normalised observation is clipped to ±this (RND, Burda et al.: 5)."""
    rnd_lr: PositiveFloat = 1e-3
    """Adam learning rate of the RND predictor (ours)."""
    rnd_epochs: PositiveInt = 1
    """Shuffled passes over each epoch's (s, z) pairs to train the predictor (ours)."""
    rnd_batch_size: PositiveInt = 256
    """Minibatch size of the predictor's training (ours)."""
