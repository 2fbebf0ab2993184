"""SPiRL: the KL estimator, α tuning, the high level's cadence, resume, and end-to-end runs.

The unit tests use an untrained tiny `SkillModel` (no data needed); the runs share one artifact
store per test session, so each family's tiny dataset and skill model are built once.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from algorithms.registry import get_algorithm
from algorithms.skills.config import resolve_skill_config
from algorithms.skills.model import SkillModel
from algorithms.spirl import (
    SPiRL,
    SPiRLConfig,
    gaussian_kl,
    monte_carlo_kl,
)
from benchmark.__main__ import main
from benchmark.context import RunContext
from benchmark.plan import expand
from benchmark.runner import RunOptions, run_cell
from benchmark.spec import load_suite, validate_suite
from benchmark.store import RunFolder
from tests.conftest import stop_after_resets
from tests.test_runner import eval_table

TINY_SKILLS: dict[str, Any] = {
    "dataset_episodes": 12,
    "epochs": 1,
    "batch_size": 16,
    "validation_segments": 50,
    "encoder_hidden": 32,
    "decoder_hidden": [32, 32],
    "prior_hidden": 32,
    "prior_layers": 2,
}
TINY_SPIRL: dict[str, Any] = {
    "skills": {"preset": "spirl", "overrides": TINY_SKILLS},
    "warmup_steps": 30,
    "batch_size": 16,
    "critic_hidden_sizes": [32, 32],
    "log_interval": 2,
}
OBS_DIM, ACT_DIM, H = 6, 3, 10
RESKILL_TASKS = [
    "reskill/table_cleanup",
    "reskill/slippery_push",
    "reskill/pyramid_stack",
    "reskill/complex_hook",
    "reskill/place_multigoal",
    "reskill/hook",
]


def untrained_skills(seed: int = 0) -> SkillModel:
    torch.manual_seed(seed)
    config = resolve_skill_config("spirl", TINY_SKILLS)
    return SkillModel(OBS_DIM, ACT_DIM, config).eval()


class ToyEnv(gym.Env[np.ndarray, np.ndarray]):
    """Reward 1 per step; terminates with probability 0.08 per step, truncates at 23 steps (not a
    multiple of H), and records the global step at which each episode started."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)

    def __init__(self) -> None:
        self.total_steps = 0
        self.t = 0
        self.episode_starts: list[int] = []
        self.episode_lengths: list[int] = []

    def _obs(self) -> np.ndarray:
        return self.np_random.normal(size=OBS_DIM).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if self.episode_starts:
            self.episode_lengths.append(self.t)
        self.episode_starts.append(self.total_steps)
        self.t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        assert self.action_space.contains(np.asarray(action, dtype=np.float32))
        self.total_steps += 1
        self.t += 1
        terminated = bool(self.np_random.random() < 0.08)
        return self._obs(), 1.0, terminated, self.t >= 23, {}


def make_spirl(seed: int = 0, **changes: Any) -> SPiRL:
    config = SPiRLConfig.model_validate({**TINY_SPIRL, **changes})
    env = ToyEnv()
    return SPiRL(
        config,
        env.observation_space,
        env.action_space,
        seed,
        torch.device("cpu"),
        skills=untrained_skills(),
    )


# ---- the KL ------------------------------------------------------------------------------


def test_monte_carlo_kl_matches_the_analytic_gaussian_kl():
    g = torch.Generator().manual_seed(0)
    rows, n_z, repeats = 8, 4, 4000
    mean_q, mean_p = torch.randn(rows, n_z, generator=g), torch.randn(rows, n_z, generator=g)
    log_std_q = 0.5 * torch.randn(rows, n_z, generator=g)
    log_std_p = 0.5 * torch.randn(rows, n_z, generator=g)
    exact = gaussian_kl(mean_q, log_std_q, mean_p, log_std_p)
    # `repeats` independent 10-sample estimates per row: their mean is within sampling error.
    mq, sq, mp, sp = (x.expand(repeats, rows, n_z) for x in (mean_q, log_std_q, mean_p, log_std_p))
    estimates = monte_carlo_kl(mq, sq, mp, sp, samples=10, generator=g)  # [repeats, rows]
    error = estimates.mean(0) - exact
    standard_error = estimates.std(0) / repeats**0.5
    assert (error.abs() < 4 * standard_error + 1e-6).all(), (error, standard_error)
    # The analytic form itself: KL(N(0, 1) ‖ N(1, e²)) = 1/(2e²)·2 − 1/2 + 1 per dim.
    kl = gaussian_kl(torch.zeros(1, 1), torch.zeros(1, 1), torch.ones(1, 1), torch.ones(1, 1))
    assert kl.item() == pytest.approx(np.exp(-2.0) - 0.5 + 1.0, rel=1e-6)


def test_core_kl_estimators_agree_and_the_clamp_applies():
    algo = make_spirl(init_policy_from_prior=False, kl_samples=20000)
    obs = torch.randn(5, OBS_DIM)
    mean, log_std = algo.core.actor(obs)
    algo.core.kl_estimator = "analytic"
    exact = algo.core.kl_to_prior(obs, mean, log_std)
    algo.core.kl_estimator = "monte_carlo"
    estimate = algo.core.kl_to_prior(obs, mean, log_std)
    assert torch.allclose(estimate, exact, rtol=0.05, atol=0.05)
    algo.core.kl_clamp = 1e-3
    assert algo.core.kl_to_prior(obs, mean, log_std).abs().max() <= 1e-3


def test_policy_starts_as_the_prior():
    algo = make_spirl()
    obs = torch.randn(7, OBS_DIM)
    mean, log_std = algo.core.actor(obs)
    prior_mean, prior_log_std = algo.core.prior_distribution(obs)
    assert torch.allclose(mean, prior_mean) and torch.allclose(log_std, prior_log_std)
    algo.core.kl_estimator = "analytic"
    assert algo.core.kl_to_prior(obs, mean, log_std).abs().max() < 1e-5


# ---- α tuning ----------------------------------------------------------------------------


def _alpha_after_updates(algo: SPiRL, updates: int = 30) -> float:
    rng = np.random.default_rng(0)
    n_z = algo.skill_model.latent_dim
    for _ in range(64):
        obs, next_obs = rng.normal(size=(2, OBS_DIM)).astype(np.float32)
        z = rng.uniform(-2, 2, n_z).astype(np.float32)
        algo.replay.add(obs, z, float(rng.normal()), next_obs, False)
    for _ in range(updates):
        algo.core.update(algo.replay.sample(16, algo.rng))
    return float(algo.core.alpha)


def test_alpha_moves_toward_the_target_divergence():
    # Initialised from the prior, KL ≈ 0 < δ: α shrinks (less pull toward the prior).
    assert _alpha_after_updates(make_spirl(target_divergence=5.0)) < 1.0
    # A re-initialised policy is far from the prior, KL > δ = 0.01: α grows.
    far = make_spirl(target_divergence=0.01, init_policy_from_prior=False)
    obs = torch.randn(32, OBS_DIM)
    assert far.core.kl_to_prior(obs, *far.core.actor(obs)).mean() > 0.01
    assert _alpha_after_updates(far) > 1.0
    # Without autotune α stays fixed.
    assert _alpha_after_updates(make_spirl(autotune=False, alpha=0.3)) == pytest.approx(0.3)


# ---- the high level's cadence ------------------------------------------------------------


def test_high_level_acts_every_h_steps_and_at_episode_starts():
    algo = make_spirl(warmup_steps=50)
    env = ToyEnv()
    ctx = RunContext.standalone(env, seed=0, budget=400)
    hl_steps: list[int] = []
    choose = algo.choose_skill

    def recording_choose(obs: np.ndarray, ctx: Any) -> np.ndarray:
        hl_steps.append(ctx.steps)
        return choose(obs, ctx)

    algo.choose_skill = recording_choose  # type: ignore[method-assign]
    algo.train(ctx)
    assert ctx.steps == 400
    lengths = [*env.episode_lengths, env.t]
    assert sum(lengths) == 400 and len(lengths) > 10
    starts = env.episode_starts
    expected = [start + k for start, n in zip(starts, lengths, strict=True) for k in range(0, n, H)]
    assert hl_steps == expected
    # Each HL transition's reward is the undiscounted sum of its skill's rewards (1 per step):
    # H, or fewer where the episode ended first. The last skill ended by the budget is not stored.
    skill_lengths = [min(H, n - k) for n in lengths for k in range(0, n, H)]
    complete = skill_lengths if lengths[-1] % H == 0 else skill_lengths[:-1]
    assert algo.replay.reward[: len(algo.replay)].tolist() == complete
    assert algo.core.num_updates > 0  # updates began after warm-up


def test_eval_policy_acts_every_h_steps_and_after_reset():
    algo = make_spirl()
    policy = algo.eval_policy()
    calls: list[int] = []
    deterministic = policy.actor.deterministic

    def counting(x: torch.Tensor) -> torch.Tensor:
        calls.append(policy.t)
        return deterministic(x)

    policy.actor.deterministic = counting  # type: ignore[method-assign,assignment]
    obs = np.zeros(OBS_DIM, np.float32)
    policy.reset()
    actions = [policy.act(obs) for _ in range(25)]
    policy.reset()
    actions += [policy.act(obs) for _ in range(3)]
    assert calls == [0, 10, 20, 0]
    assert all(np.all(np.abs(a) <= 1.0) for a in actions)


# ---- runs --------------------------------------------------------------------------------


def spirl_suite(tasks: list[str], budget: int, interval: int) -> dict[str, Any]:
    return {
        "name": "spirl-test",
        "tasks": tasks,
        "algorithms": {"spirl": TINY_SPIRL},
        "seeds": [0],
        "budget": budget,
        "eval": {"interval": interval, "episodes": 1},
    }


def test_checkpoint_resume_gives_the_same_evaluation_rows(write_suite, tmp_path, artifacts):
    suite = load_suite(write_suite(spirl_suite(["reskill/place_multigoal"], 200, 50)))
    [cell] = expand(suite)
    options = RunOptions(artifacts=artifacts)
    full = run_cell(cell.resolved, tmp_path / "full" / cell.folder_name, options=options)
    assert full.status == "done", full.reason

    folder = tmp_path / "resumed" / cell.folder_name
    first = run_cell(cell.resolved, folder, should_stop=stop_after_resets(3), options=options)
    assert first.status == "interrupted" and first.steps == 150  # 4th reset
    checkpoint = RunFolder(folder).load_checkpoint()
    assert checkpoint is not None and checkpoint["harness"]["steps"] == 150
    second = run_cell(cell.resolved, folder, options=options)
    assert second.status == "done", second.reason
    assert eval_table(folder) == eval_table(full.folder)
    assert len(eval_table(folder)) == 1 + 5  # steps 0, 50, ..., 200
    # The sparse block reward leaves the tiny run's returns at 0, so also compare the training
    # diagnostics (losses, α, KL, mean Q), which depend on every weight, buffer and RNG state.
    diagnostics = RunFolder(folder).diagnostics.read_text()
    assert diagnostics == RunFolder(full.folder).diagnostics.read_text()
    assert max(json.loads(line)["step"] for line in diagnostics.splitlines()) > 150


def test_end_to_end_on_every_reskill_task(write_suite, tmp_path, artifacts):
    path = write_suite(spirl_suite(RESKILL_TASKS, 60, 60))
    results = tmp_path / "results"
    args = ["--results", str(results), "--artifacts", str(artifacts), "--workers", "1"]
    assert main(["run", str(path), *args]) == 0
    folders = sorted(p for p in results.iterdir() if p.is_dir())
    assert len(folders) == len(RESKILL_TASKS)
    for folder in folders:
        assert RunFolder(folder).is_done(), folder.name
        assert len(eval_table(folder)) == 1 + 2  # steps 0 and 60


def test_registry_defaults_need_nothing_else():
    entry = get_algorithm("spirl")
    config = entry.make_config({}, "reskill/pyramid_stack")
    assert isinstance(config, SPiRLConfig)
    assert config.target_divergence == 5.0 and config.kl_samples == 10 and config.z_scale == 2.0
    assert config.skills.preset == "spirl" and config.skills.resolve().prior == "gaussian_mlp"
    assert entry.cls.needs_skills
    suite = {**spirl_suite(RESKILL_TASKS, 100, 50), "algorithms": {"spirl": {}}}
    validate_suite(suite, "s.yaml")  # `spirl: {}` needs nothing else
