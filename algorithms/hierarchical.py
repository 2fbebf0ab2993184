"""The on-policy hierarchical core shared by ReSkill and DSR (and DSR's ablations).

    high level   n ~ π^h(n | s) every H env steps, a Gaussian in the skill prior's base space;
                 the skill is z = prior.inverse(n, s) (ReSkill's high level; DSR's as we build it)
    low level    a_dec = decoder(s_t, z), the frozen skill;
                 a_res ~ π^r(a_res | s_t, z, a_dec), a residual action increment;
                 a_t = a_dec + w_t·a_res, with a refinement weight w_t in [0, 1]

Acting runs the networks as numpy copies (`NumpyGaussian` for the high level, `LowLevel`; see
`algorithms.common.numpy_mlp`), and the prior's inverse too (`SkillModel.numpy_prior_inverse`):
at one row per env step torch's per-op overhead would cost more than the env step.
Data are collected on-policy for an epoch of `hl_steps_per_epoch` high-level steps, always whole
episodes (an epoch ends at the first episode end after that many skills; ReSkill's epochs are 40
whole episodes per worker, so it cuts none either), and then the algorithm updates both levels.
What differs between the algorithms is the weight w_t (`residual_weight`) and the update
(`update`); `HierarchicalPPO` holds the networks, the acting, the rollout and the state.

The rollout lives in the algorithm, not in the loop: the harness checkpoints at episode starts
(see `algorithms.base`), and the episodes collected so far in the current epoch belong to the
state that a resumed run must continue from.
"""

from __future__ import annotations

import copy
from abc import abstractmethod
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from algorithms.base import (
    Algorithm,
    AlgorithmConfig,
    TrainContext,
)
from algorithms.common.numpy_mlp import NumpyMLP
from algorithms.common.ppo import (
    GaussianPolicy,
    ValueFunction,
    gae_over_episodes,
    ppo_policy_update,
    value_update,
)
from algorithms.common.seeding import seed_streams, seeded_init
from algorithms.configs import HierarchicalPPOConfig
from algorithms.skills.model import SkillModel, frozen_closed_loop_model
from algorithms.skills.priors import NumpyInverse
from algorithms.skills.vae import ClosedLoopDecoder

# How a skill's transition ends its episode (the `end` column of the rollout).
RUNNING, TERMINATED, TRUNCATED = 0, 1, 2


class SkillRollout:
    """One epoch's on-policy data: a row per env step and a row per high-level step (skill).

    Steps: `residual_input` [s_t, z, a_dec], `residual_action`, `residual_log_prob`, `reward`,
    `weight` (w_t). Skills: `obs` (the skill's first state), `noise` (the HL action n), `log_prob`,
    `z`, `start` (its first step's row), `length` (env steps, H or fewer at an episode's end),
    `end` (RUNNING / TERMINATED / TRUNCATED) and `next_obs` (the state after it)."""

    STEP_FIELDS = ("residual_input", "residual_action", "residual_log_prob", "reward", "weight")
    SKILL_FIELDS = ("obs", "noise", "log_prob", "z", "start", "length", "end", "next_obs")

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.steps: dict[str, list[Any]] = {name: [] for name in self.STEP_FIELDS}
        self.skills: dict[str, list[Any]] = {name: [] for name in self.SKILL_FIELDS}

    @property
    def num_skills(self) -> int:
        return len(self.skills["obs"])

    @property
    def num_steps(self) -> int:
        return len(self.steps["reward"])

    def add_skill(self, skill: Mapping[str, Any], steps: Mapping[str, list[Any]]) -> None:
        """Append a finished skill and its env steps."""
        self.skills["start"].append(self.num_steps)
        self.skills["length"].append(len(steps["reward"]))
        for name in self.SKILL_FIELDS:
            if name not in ("start", "length"):
                self.skills[name].append(skill[name])
        for name in self.STEP_FIELDS:
            self.steps[name].extend(steps[name])

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column stacked (float32, int64 for start/length/end)."""
        integer = {"start", "length", "end"}
        out: dict[str, np.ndarray] = {}
        for name, values in (*self.steps.items(), *self.skills.items()):
            dtype = np.int64 if name in integer else np.float32
            out[name] = np.asarray(values, dtype=dtype)
        return out

    def state_dict(self) -> dict[str, Any]:
        return {
            "steps": {k: np.asarray(v).copy() for k, v in self.steps.items()},
            "skills": {k: np.asarray(v).copy() for k, v in self.skills.items()},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.steps = {k: list(np.asarray(v)) for k, v in state["steps"].items()}
        self.skills = {k: list(np.asarray(v)) for k, v in state["skills"].items()}


WeightFn = Callable[[np.ndarray, np.ndarray], float]
"""w for a state s and skill z (1-d numpy arrays), at evaluation."""


NumpyFn = Callable[[np.ndarray], np.ndarray]
"""A numpy copy of a network, called on one row (1-d) or a batch (2-d)."""


class NumpyGaussian:
    """A numpy snapshot (`NumpyMLP`) of a `GaussianPolicy`: its mean network and its clipped σ,
    for sampling one row at a time. A mean network that is not a plain MLP provides its own copy
    as a `numpy_copy()` method (DSR's decoder refinement)."""

    def __init__(self, policy: GaussianPolicy) -> None:
        numpy_copy = getattr(policy.mean_net, "numpy_copy", None)
        self.mean: NumpyFn = (
            numpy_copy() if callable(numpy_copy) else NumpyMLP.from_torch(policy.mean_net)
        )
        with torch.no_grad():
            std = policy.log_std.exp().clamp(policy.std_min, policy.std_max)
        self.std = std.cpu().numpy().astype(np.float32)
        # Σ −log σ − d·log(2π)/2, the same for every sample
        self._log_density_offset = float(
            -np.log(self.std.astype(np.float64)).sum() - 0.5 * np.log(2.0 * np.pi) * len(self.std)
        )

    def sample(self, x: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, float]:
        """a = μ(x) + σ·noise for standard-normal `noise`, and log π(a | x)."""
        log_prob = -0.5 * float(np.dot(noise, noise)) + self._log_density_offset
        return self.mean(x) + self.std * noise, log_prob


class LowLevel:
    """Numpy copies (`NumpyMLP`) of the low level: the frozen decoder and the residual policy.
    Acting runs these at every env step; `HierarchicalPPO` rebuilds them after each update,
    so an instance is a snapshot that training never changes."""

    def __init__(self, skills: SkillModel, residual: GaussianPolicy | None) -> None:
        self.obs_mean = skills.obs_mean.detach().cpu().numpy().astype(np.float32)
        self.obs_std = skills.obs_std.detach().cpu().numpy().astype(np.float32)
        decoder = skills.vae.decoder
        assert isinstance(decoder, ClosedLoopDecoder)
        self.decoder = NumpyMLP.from_torch(decoder.net)
        self.residual = NumpyGaussian(residual) if residual is not None else None

    def normalize(self, s: np.ndarray) -> np.ndarray:
        """The observation as the skill model sees it."""
        return (s - self.obs_mean) / self.obs_std

    def decode(self, s: np.ndarray, z: np.ndarray) -> np.ndarray:
        """a_dec = decoder(s, z)."""
        return self.decoder(np.concatenate([self.normalize(s), z]))


class HierarchicalResidualPolicy:
    """The deterministic hierarchical policy: the HL mean n at the episode start and every H
    steps, z = prior.inverse(n, s), then a_dec + w·(residual mean) (or a_dec without a residual).
    `reset()` drops the current skill."""

    def __init__(
        self,
        hl_mean: NumpyFn,
        prior_inverse: NumpyInverse,
        horizon: int,
        low: LowLevel,
        weight: WeightFn,
        action_bounds: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        self.hl_mean, self.prior_inverse, self.horizon = hl_mean, prior_inverse, horizon
        self.low, self.weight, self.bounds = low, weight, action_bounds
        self.z: np.ndarray | None = None
        self.t = 0

    def reset(self) -> None:
        self.z, self.t = None, 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        s = np.asarray(obs, dtype=np.float32)
        if self.z is None or self.t % self.horizon == 0:
            self.z = self.prior_inverse(self.hl_mean(s), s)
        self.t += 1
        action = self.low.decode(s, self.z)
        if self.low.residual is not None:
            increment = self.low.residual.mean(np.concatenate([s, self.z, action]))
            action = action + self.weight(s, self.z) * increment
        return np.clip(action, *self.bounds) if self.bounds is not None else action


class HierarchicalPPO(Algorithm):
    """Base of ReSkill and DSR: networks, acting, the epoch loop and the state. Subclasses set
    `config_class`, decide whether there is a residual (`has_residual`), and implement
    `residual_weight`, `eval_weight` and `update`; they may add networks in `build_networks`
    (called under a seeded RNG) and must then list them in `modules` and `optimizers`."""

    config: HierarchicalPPOConfig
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
        assert isinstance(config, HierarchicalPPOConfig)
        self.skill_model = frozen_closed_loop_model(skills, type(self).__name__, "reskill", device)
        self.obs_dim = int(np.prod(observation_space.shape))
        self.act_dim = int(np.prod(action_space.shape))
        self.n_z = self.skill_model.latent_dim
        self.horizon = self.skill_model.horizon
        self.prior_inverse = self.skill_model.numpy_prior_inverse()  # frozen: built once
        self.bounds = (
            np.asarray(action_space.low, dtype=np.float32),
            np.asarray(action_space.high, dtype=np.float32),
        )

        # The seed's streams (`algorithms.common.seeding`): initial weights, torch noise (policy
        # samples), numpy (minibatch order).
        streams = seed_streams(seed)
        self.modules: dict[str, nn.Module] = {}
        self.optimizers: dict[str, torch.optim.Optimizer] = {}
        with seeded_init(streams.init):
            self.build_networks()
        for module in self.modules.values():
            module.to(device)
        self.make_optimizers()
        self.generator = torch.Generator(device=device)
        self.generator.manual_seed(streams.noise)
        self.rng = np.random.default_rng(streams.numpy)
        self.rollout = SkillRollout()
        self.epochs_done = 0
        self.refresh_numpy_copies()

    # -- structure (subclasses extend) --------------------------------------------------------

    @property
    def has_residual(self) -> bool:
        """Whether a residual policy refines the decoded actions."""
        return True

    @property
    def residual_in_dim(self) -> int:
        return self.obs_dim + self.n_z + self.act_dim

    def build_networks(self) -> None:
        """Create the networks (torch's global RNG is seeded here) into `self.modules`."""
        cfg = self.config
        policy_args = (cfg.hidden_sizes, cfg.init_log_std, cfg.std_bounds)
        self.modules["hl_policy"] = GaussianPolicy(self.obs_dim, self.n_z, *policy_args)
        self.modules["hl_value"] = ValueFunction(self.obs_dim, cfg.hidden_sizes)
        if self.has_residual:
            self.modules["residual"] = self.make_residual()

    def make_residual(self) -> GaussianPolicy:
        """The residual policy π^r over [s, z, a_dec] (built under the seeded RNG): a tanh-MLP
        `GaussianPolicy`; a subclass may build another `GaussianPolicy`."""
        cfg = self.config
        return GaussianPolicy(
            self.residual_in_dim, self.act_dim, cfg.hidden_sizes, cfg.init_log_std, cfg.std_bounds
        )

    def make_optimizers(self) -> None:
        """Adam for each policy (`pi_lr`) and value function (`vf_lr`); a subclass makes the
        optimisers of any other network it added."""
        cfg = self.config
        for name, module in self.modules.items():
            if isinstance(module, GaussianPolicy | ValueFunction):
                lr = cfg.pi_lr if isinstance(module, GaussianPolicy) else cfg.vf_lr
                self.optimizers[name] = torch.optim.Adam(module.parameters(), lr=lr)

    @property
    def hl_policy(self) -> GaussianPolicy:
        module = self.modules["hl_policy"]
        assert isinstance(module, GaussianPolicy)
        return module

    @property
    def hl_value(self) -> ValueFunction:
        module = self.modules["hl_value"]
        assert isinstance(module, ValueFunction)
        return module

    @property
    def residual(self) -> GaussianPolicy | None:
        module = self.modules.get("residual")
        assert module is None or isinstance(module, GaussianPolicy)
        return module

    # -- the algorithm-specific parts ----------------------------------------------------------

    @abstractmethod
    def residual_weight(self, s: np.ndarray, z: np.ndarray, skill_start: int) -> float:
        """w_t in [0, 1] for the step at state s of the skill z that started at env step
        `skill_start` (during training)."""

    @abstractmethod
    def eval_weight(self) -> WeightFn:
        """w for the evaluation policy (a snapshot: later training must not change it)."""

    @abstractmethod
    def update(self, ctx: TrainContext) -> None:
        """Update from `self.rollout` (whole episodes) at the epoch's end."""

    # -- acting --------------------------------------------------------------------------------

    def choose_skill(self, obs: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """(n, log π^h(n|s), z) for the state `obs`: n ~ π^h(·|s), z = prior.inverse(n, s)."""
        s = np.asarray(obs, dtype=np.float32)
        noise = torch.randn(self.n_z, generator=self.generator, device=self.device)
        n, log_prob = self.hl_copy.sample(s, noise.cpu().numpy())
        return n, log_prob, self.prior_inverse(n, s)

    def refresh_numpy_copies(self) -> None:
        """Rebuild the numpy copies that acting uses (after any weight change): the high-level
        policy and the low level."""
        self.hl_copy = NumpyGaussian(self.hl_policy)
        self.low = LowLevel(self.skill_model, self.residual)

    # -- training ------------------------------------------------------------------------------

    def train(self, ctx: TrainContext) -> None:
        cfg = self.config
        while not ctx.done:
            # Checkpoints happen here; every loop local below starts afresh at reset.
            obs, _ = ctx.env.reset()
            end, first_row = RUNNING, self.rollout.num_steps  # the episode's first step's row
            while end == RUNNING and not ctx.done:
                n, log_prob, z = self.choose_skill(obs)
                skill_obs, skill_start = obs, ctx.steps
                steps: dict[str, list[Any]] = {name: [] for name in SkillRollout.STEP_FIELDS}
                low = self.low
                while len(steps["reward"]) < self.horizon and end == RUNNING and not ctx.done:
                    s = np.asarray(obs, dtype=np.float32)
                    a_dec = low.decode(s, z)
                    x = np.concatenate([s, z, a_dec])
                    if low.residual is not None:
                        noise = self.rng.standard_normal(self.act_dim).astype(np.float32)
                        a_res, res_log_prob = low.residual.sample(x, noise)
                        weight = self.residual_weight(s, z, skill_start)
                        action = a_dec + weight * a_res
                    else:
                        a_res, res_log_prob = np.zeros_like(a_dec), 0.0
                        weight, action = 0.0, a_dec
                    if cfg.clip_actions:
                        action = np.clip(action, *self.bounds)
                    obs, reward, terminated, truncated, _ = ctx.env.step(action)
                    end = TERMINATED if terminated else TRUNCATED if truncated else RUNNING
                    steps["residual_input"].append(x)
                    steps["residual_action"].append(a_res)
                    steps["residual_log_prob"].append(res_log_prob)
                    steps["reward"].append(float(reward))
                    steps["weight"].append(float(weight))
                if len(steps["reward"]) < self.horizon and end == RUNNING:
                    break  # the budget ended mid-skill: the run is over
                skill = {
                    "obs": skill_obs,
                    "noise": n,
                    "log_prob": log_prob,
                    "z": z,
                    "end": end,
                    "next_obs": obs,
                }
                self.rollout.add_skill(skill, steps)
            if end != RUNNING:  # the episode's mean refinement weight, for the episode log
                weights = self.rollout.steps["weight"][first_row:]
                ctx.annotate_episode({"mean_weight": float(np.mean(weights))})
            if end != RUNNING and self.rollout.num_skills >= cfg.hl_steps_per_epoch:
                self.update(ctx)
                self.refresh_numpy_copies()
                self.rollout.clear()
                self.epochs_done += 1

    # -- update helpers ------------------------------------------------------------------------

    def tensor(self, array: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(array, dtype=torch.float32, device=self.device)

    @torch.no_grad()
    def values(self, value_fn: nn.Module, x: np.ndarray) -> np.ndarray:
        return value_fn(self.tensor(x)).double().cpu().numpy()

    def high_level_advantages(
        self, data: Mapping[str, np.ndarray], rewards: np.ndarray, discounts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """GAE advantages and value targets of the skill-level transitions with these rewards
        and per-skill discounts, bootstrapped from V^h at time limits."""
        return gae_over_episodes(
            rewards,
            self.values(self.hl_value, data["obs"]),
            discounts,
            data["end"],
            self.values(self.hl_value, data["next_obs"]),
            self.config.lam,
        )

    def update_high_level(
        self, data: Mapping[str, np.ndarray], advantages: torch.Tensor, returns: np.ndarray
    ) -> dict[str, float]:
        """PPO-clip on π^h with the (normalised) `advantages`, then V^h toward `returns`."""
        cfg, obs = self.config, self.tensor(data["obs"])
        info = ppo_policy_update(
            self.hl_policy,
            self.optimizers["hl_policy"],
            obs,
            self.tensor(data["noise"]),
            advantages,
            self.tensor(data["log_prob"]),
            cfg.clip_ratio,
            cfg.train_pi_iters,
            cfg.hl_target_kl,
        )
        out = {f"hl_{key}": value for key, value in info.items()}
        out["hl_value_loss"] = value_update(
            self.hl_value, self.optimizers["hl_value"], obs, self.tensor(returns), cfg.train_v_iters
        )["loss"]
        return out

    def update_residual(
        self, data: Mapping[str, np.ndarray], advantages: torch.Tensor
    ) -> dict[str, float]:
        """PPO-clip on the residual with per-step (normalised) `advantages`."""
        residual, cfg = self.residual, self.config
        assert residual is not None
        info = ppo_policy_update(
            residual,
            self.optimizers["residual"],
            self.tensor(data["residual_input"]),
            self.tensor(data["residual_action"]),
            advantages,
            self.tensor(data["residual_log_prob"]),
            cfg.clip_ratio,
            cfg.train_pi_iters,
            cfg.residual_target_kl,
        )
        out = {f"residual_{key}": value for key, value in info.items()}
        out["residual_weight"] = float(data["weight"].mean())
        return out

    # -- evaluation ----------------------------------------------------------------------------

    def eval_policy(self) -> HierarchicalResidualPolicy:
        return HierarchicalResidualPolicy(
            self.hl_copy.mean,  # snapshots: updates build new ones
            self.prior_inverse,
            self.horizon,
            self.low,
            self.eval_weight(),
            self.bounds if self.config.clip_actions else None,
        )

    # -- state ---------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimisers, the epoch's rollout so far, RNG states, the epoch count (the
        frozen skill model is an artifact, rebuilt from the config)."""
        return {
            "modules": {name: m.state_dict() for name, m in self.modules.items()},
            "optimizers": {name: o.state_dict() for name, o in self.optimizers.items()},
            "rollout": self.rollout.state_dict(),
            "torch_generator": self.generator.get_state(),
            "numpy_rng": copy.deepcopy(self.rng.bit_generator.state),
            "epochs_done": self.epochs_done,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        for name, module in self.modules.items():
            module.load_state_dict(state["modules"][name])
        for name, optimizer in self.optimizers.items():
            optimizer.load_state_dict(state["optimizers"][name])
        self.rollout.load_state_dict(state["rollout"])
        self.generator.set_state(state["torch_generator"])
        self.rng.bit_generator.state = copy.deepcopy(dict(state["numpy_rng"]))
        self.epochs_done = int(state["epochs_done"])
        self.refresh_numpy_copies()
