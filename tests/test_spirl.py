"""SPiRL: the KL estimator, α tuning, the high level's cadence, warm-up, time limits, seeded
stochastic evaluation, BatchNorm in the prior and end-to-end runs (resume: `benchmark check`,
tests/test_check.py).

The unit tests use an untrained tiny `SkillModel` (no data needed); the runs share one artifact
store per test session, so each family's tiny dataset and skill model are built once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch
from torch import nn

from algorithms.common.networks import mlp
from algorithms.common.sac_kernels import SACKernels
from algorithms.registry import get_algorithm
from algorithms.skills.config import resolve_skill_config
from algorithms.skills.model import SkillModel
from algorithms.skills.priors import GaussianMLPPrior
from algorithms.spirl import (
    SPiRL,
    SPiRLConfig,
    gaussian_kl,
    monte_carlo_kl,
)
from benchmark.__main__ import main
from benchmark.check.settings import TINY_SKILL_MODELS
from benchmark.context import RunContext
from benchmark.evaluation import evaluate
from benchmark.spec import validate_suite
from benchmark.store import RunFolder
from tests.helpers import (
    ACT_DIM,
    OBS_DIM,
    ToyEnv,
    assert_sac_close,
    eval_table,
    random_sac_batch,
    run_folders,
)

TINY_SKILLS: dict[str, Any] = dict(TINY_SKILL_MODELS["spirl"])  # the check's own tiny model
TINY_SPIRL: dict[str, Any] = {
    "skills": {"preset": "spirl", "overrides": TINY_SKILLS},
    "warmup_hl_steps": 3,
    "batch_size": 16,
    "critic_hidden_sizes": [32, 32],
    "log_interval": 2,
}
H = 10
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


class TimeLimitEnv(ToyEnv):
    """ToyEnv that never terminates: every episode is truncated at its 23rd step."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, _, truncated, info = super().step(action)
        return obs, reward, False, truncated, info


class ActionRewardEnv(ToyEnv):
    """Reward = the action's first entry (so returns depend on the policy's skills); episodes
    last 25 steps, never terminated."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, _, _, _, info = super().step(action)
        return obs, float(action[0]), False, self.t >= 25, info


def make_spirl(seed: int = 0, skills: SkillModel | None = None, **changes: Any) -> SPiRL:
    config = SPiRLConfig.model_validate({**TINY_SPIRL, **changes})
    env = ToyEnv()
    return SPiRL(
        config,
        env.observation_space,
        env.action_space,
        seed,
        torch.device("cpu"),
        skills=untrained_skills() if skills is None else skills,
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


def test_reward_scale_multiplies_the_reward_in_the_critics_target():
    n_z = untrained_skills().latent_dim
    batch = random_sac_batch(torch.Generator().manual_seed(0), 32, OBS_DIM, n_z)
    # Two cores built alike (the same seed: the same weights and target noise) but for the scale.
    unscaled = make_spirl().core.compute_target(batch)
    scaled = make_spirl(reward_scale=0.1).core.compute_target(batch)
    torch.testing.assert_close(unscaled - scaled, 0.9 * batch.reward)


# ---- the high level's cadence ------------------------------------------------------------


def test_high_level_acts_every_h_steps_and_at_episode_starts():
    algo = make_spirl(warmup_hl_steps=5)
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


@pytest.mark.parametrize("mode", ["stochastic", "deterministic"])
def test_eval_policy_acts_every_h_steps_and_after_reset(mode: str):
    # Both evaluation modes: the HL acts through `sample_action` (stochastic, the default since
    # SPiRL samples at evaluation) or `deterministic`.
    algo = make_spirl(eval_mode=mode)
    policy = algo.eval_policy()
    calls: list[int] = []
    name = "sample_action" if mode == "stochastic" else "deterministic"
    hl_act = getattr(policy.actor, name)

    def counting(*args: Any) -> torch.Tensor:
        calls.append(policy.t)
        return hl_act(*args)

    setattr(policy.actor, name, counting)
    obs = np.zeros(OBS_DIM, np.float32)
    policy.reset()
    actions = [policy.act(obs) for _ in range(25)]
    policy.reset()
    actions += [policy.act(obs) for _ in range(3)]
    assert calls == [0, 10, 20, 0]
    assert all(np.all(np.abs(a) <= 1.0) for a in actions)


# ---- warm-up, time limits, evaluation ----------------------------------------------------


def test_warmup_lasts_warmup_hl_steps_hl_transitions():
    warmup = 7
    algo = make_spirl(warmup_hl_steps=warmup)
    ctx = RunContext.standalone(ToyEnv(), seed=0, budget=300)
    updates_at_add: list[int] = []
    warming: list[bool] = []
    add, choose = algo.replay.add, algo.choose_skill

    def recording_add(*args: Any) -> None:
        updates_at_add.append(algo.core.num_updates)
        add(*args)

    def recording_choose(obs: np.ndarray, ctx: Any) -> np.ndarray:
        warming.append(algo.warming_up)
        return choose(obs, ctx)

    algo.replay.add = recording_add  # type: ignore[method-assign,assignment]
    algo.choose_skill = recording_choose  # type: ignore[method-assign]
    prior_draws: list[int] = []
    prior_sample = algo.skill_model.prior_sample

    def counting_prior(*args: Any) -> torch.Tensor:
        prior_draws.append(len(updates_at_add))
        return prior_sample(*args)

    algo.skill_model.prior_sample = counting_prior  # type: ignore[method-assign,assignment]
    algo.train(ctx)
    n = len(updates_at_add)
    assert n == algo.hl_transitions and n > warmup + 5
    # No update before the warm-up's `warmup` HL transitions are stored (whatever their env
    # steps: ToyEnv's episodes end at random), then one update after each further transition.
    assert updates_at_add == [max(0, i - warmup) for i in range(n)]
    assert algo.core.num_updates == n - warmup
    # The first `warmup` skills are prior samples, the rest policy samples.
    assert warming[: warmup + 1] == [True] * warmup + [False]
    assert not any(warming[warmup:])
    assert prior_draws == list(range(warmup))
    # The clock is saved with the state (a resumed run continues the same warm-up).
    assert algo.state_dict()["hl_transitions"] == n
    fresh = make_spirl(warmup_hl_steps=warmup)
    fresh.load_state_dict(algo.state_dict())
    assert fresh.hl_transitions == n and not fresh.warming_up


@pytest.mark.parametrize("timeout_as_terminal", [True, False])
def test_timeout_as_terminal_stores_a_truncated_skill_as_terminal(timeout_as_terminal: bool):
    algo = make_spirl(timeout_as_terminal=timeout_as_terminal)
    ctx = RunContext.standalone(TimeLimitEnv(), seed=0, budget=23 * 4)
    algo.train(ctx)
    # Each 23-step episode stores skills of 10, 10 and 3 steps; the third ends at the time limit.
    n = len(algo.replay)
    assert n == 12
    assert algo.replay.reward[:n].tolist() == [10.0, 10.0, 3.0] * 4
    terminal = algo.replay.terminated[:n].astype(bool).tolist()
    assert terminal == [False, False, timeout_as_terminal] * 4


def test_terminations_are_terminal_with_either_timeout_setting():
    for timeout_as_terminal in (True, False):
        algo = make_spirl(timeout_as_terminal=timeout_as_terminal)
        env = ToyEnv()
        ended_by: list[str] = []
        step = env.step

        def recording_step(action: np.ndarray, ended_by: list[str] = ended_by, step: Any = step):
            out = step(action)
            if out[2] or out[3]:
                ended_by.append("terminated" if out[2] else "truncated")
            return out

        env.step = recording_step  # type: ignore[method-assign]
        algo.train(RunContext.standalone(env, seed=0, budget=400))
        terminal = int(algo.replay.terminated[: len(algo.replay)].sum())
        expected = len(ended_by) if timeout_as_terminal else ended_by.count("terminated")
        assert ended_by.count("terminated") > 0 and ended_by.count("truncated") > 0
        assert terminal == expected


def _evaluation(algo: SPiRL, episodes: int = 3) -> dict[str, float]:
    return evaluate(algo.eval_policy(), ActionRewardEnv(), episodes, run_seed=0)


def test_stochastic_evaluation_is_reproducible_and_differs_from_deterministic():
    rows = _evaluation(make_spirl(seed=0))
    assert make_spirl(seed=0).config.eval_mode == "stochastic"  # the default (SPiRL's)
    # A rerun with the same seed (a fresh algorithm) gives the same row, and so does a second
    # evaluation of the same weights (its noise restarts with each episode's index).
    algo = make_spirl(seed=0)
    training_noise = algo.core.generator.get_state()
    assert _evaluation(algo) == rows
    assert _evaluation(algo) == rows
    assert torch.equal(algo.core.generator.get_state(), training_noise)  # training untouched
    # The deterministic policy (the HL mean) gives another row; its episodes differ only in their
    # start states, the stochastic ones also in their skills.
    deterministic = _evaluation(make_spirl(seed=0, eval_mode="deterministic"))
    assert deterministic["return"] != rows["return"]
    assert deterministic == _evaluation(make_spirl(seed=0, eval_mode="deterministic"))


def test_stochastic_evaluation_noise_depends_on_seed_and_episode_index():
    def first_skill_actions(seed: int) -> list[np.ndarray]:
        policy = make_spirl(seed=seed).eval_policy()
        obs = np.zeros(OBS_DIM, np.float32)
        actions = []
        for _ in range(2):
            policy.reset()
            actions.append(policy.act(obs))
        return actions

    first, second = first_skill_actions(0)
    assert not np.allclose(first, second)  # episode 0 and episode 1 draw different skills
    again = first_skill_actions(0)
    assert np.array_equal(first, again[0]) and np.array_equal(second, again[1])
    # Another run seed: other noise (the weights are the same, from the same skill model's prior).
    assert not np.allclose(first_skill_actions(1)[0], first)


# ---- the prior's BatchNorm, the critics, the action map ----------------------------------


def batch_norm_skills() -> SkillModel:
    """An untrained skill model whose Gaussian prior MLP has BatchNorm layers with non-trivial
    running statistics (as a preset with BatchNorm in the prior would build it)."""
    skills = untrained_skills()
    prior = skills.prior
    assert isinstance(prior, GaussianMLPPrior)
    torch.manual_seed(1)
    prior.net = mlp(OBS_DIM, [32, 32], 2 * skills.latent_dim, nn.LeakyReLU, batch_norm=True)
    for module in prior.net.modules():
        if isinstance(module, nn.BatchNorm1d):
            assert module.running_mean is not None and module.running_var is not None
            module.running_mean.normal_()
            module.running_var.uniform_(0.5, 2.0)
    return skills.eval()


def _batch_norm_state(module: nn.Module) -> list[torch.Tensor]:
    return [
        t.clone()
        for m in module.modules()
        if isinstance(m, nn.BatchNorm1d)
        for t in (m.running_mean, m.running_var)
        if t is not None
    ]


def test_a_prior_with_batch_norm_is_copied_with_batch_norm_frozen_in_eval_mode():
    algo = make_spirl(skills=batch_norm_skills(), warmup_hl_steps=2)
    actor = algo.core.actor
    norms = [m for m in actor.modules() if isinstance(m, nn.BatchNorm1d)]
    assert len(norms) == 2
    assert all(not m.training for m in norms)
    actor.train()  # as a caller might: BatchNorm stays in eval mode
    assert actor.training and all(not m.training for m in norms)
    # The copy starts as the prior (with the prior's running statistics).
    obs = torch.randn(5, OBS_DIM)
    mean, log_std = actor(obs)
    prior_mean, prior_log_std = algo.core.prior_distribution(obs)
    assert torch.allclose(mean, prior_mean) and torch.allclose(log_std, prior_log_std)
    # Training acts on single observations and updates on batches; the running statistics stay
    # the prior's while the BatchNorm affine weights learn with the rest.
    stats = _batch_norm_state(actor)
    affine = [m.weight.detach().clone() for m in norms]
    algo.train(RunContext.standalone(ToyEnv(), seed=0, budget=200))
    assert algo.core.num_updates > 0
    assert all(torch.equal(a, b) for a, b in zip(_batch_norm_state(actor), stats, strict=True))
    assert any(not torch.equal(m.weight, w) for m, w in zip(norms, affine, strict=True))
    # The evaluation policy acts on one observation at a time.
    policy = algo.eval_policy()
    policy.reset()
    assert policy.act(np.zeros(OBS_DIM, np.float32)).shape == (ACT_DIM,)
    # Re-initialised instead of copied: BatchNorm is reset (identity statistics), still frozen.
    fresh = make_spirl(skills=batch_norm_skills(), init_policy_from_prior=False).core.actor
    for m in fresh.modules():
        if isinstance(m, nn.BatchNorm1d):
            assert not m.training
            assert m.running_mean is not None and torch.equal(m.running_mean, torch.zeros(32))


def test_critics_are_spirls_leaky_relu_xavier_mlps():
    algo = make_spirl(critic_hidden_sizes=[32, 32, 32])
    critic = algo.core.critic
    assert [layer.out_dim for layer in critic.layers] == [32, 32, 32, 1]
    assert isinstance(critic.activation, nn.LeakyReLU) and critic.activation.negative_slope == 0.2
    assert all(torch.count_nonzero(_bias(layer)) == 0 for layer in critic.layers)
    # The target starts equal; the update trains these critics and averages the target toward
    # them (the core's parameter lists are the new networks').
    params, target = list(critic.parameters()), list(algo.core.critic_target.parameters())
    assert all(torch.equal(p, q) for p, q in zip(params, target, strict=True))
    assert algo.core._critic_params[0] is params[0] and algo.core._target_params[0] is target[0]
    before = [p.detach().clone() for p in params]
    _alpha_after_updates(algo, updates=3)
    assert not torch.equal(params[0], before[0]) and not torch.equal(target[0], before[0])
    assert not torch.equal(target[0], params[0])
    relu = make_spirl(critic_activation="relu", critic_init="uniform").core.critic
    assert isinstance(relu.activation, nn.ReLU)
    assert all(torch.count_nonzero(_bias(layer)) > 0 for layer in relu.layers)


def test_the_high_level_update_through_the_kernels_matches_the_modules():
    """The target's and the policy loss's critic passes go through `SACKernels` (oneDNN on
    AVX-512 for critics of 64+ units); the states agree with autograd through the modules."""
    fast, plain = (make_spirl(critic_hidden_sizes=[64, 96], batch_size=64) for _ in range(2))
    assert fast.core.kernels.for_critic(fast.core.critic) is not None
    plain.core.kernels = SACKernels(enabled=False)
    gen = torch.Generator().manual_seed(3)
    n_z = fast.core.skills.latent_dim
    for step in range(3):
        batch = random_sac_batch(gen, 64, OBS_DIM, n_z)
        info, expected = fast.core.update(batch, True), plain.core.update(batch, True)
        assert info is not None and expected is not None
        for key, value in expected.items():
            assert_sac_close(info[key], value, f"update {step}: {key}")
    for key in ("actor", "critic", "critic_target"):
        a, b = fast.core.state_dict()[key], plain.core.state_dict()[key]
        for name in b:
            assert_sac_close(a[name], b[name], f"{key}.{name}")


def _bias(layer: nn.Module) -> torch.Tensor:
    bias = layer.bias
    assert isinstance(bias, torch.Tensor)
    return bias


def test_action_squash_maps_the_decoder_output():
    obs = np.random.default_rng(0).normal(size=OBS_DIM).astype(np.float32) * 50
    z = np.full(10, 2.0, np.float32)
    raw = make_spirl(action_squash="none").decode(obs, z)
    clipped = make_spirl(action_squash="clip").decode(obs, z)
    squashed = make_spirl(action_squash="tanh").decode(obs, z)
    assert np.allclose(clipped, np.clip(raw, -1.0, 1.0))
    assert np.allclose(squashed, np.tanh(raw), atol=1e-6)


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


def test_end_to_end_on_every_reskill_task(write_suite, tmp_path, artifacts):
    path = write_suite(spirl_suite(RESKILL_TASKS, 60, 60))
    results = tmp_path / "results"
    args = ["--results", str(results), "--artifacts", str(artifacts), "--workers", "1"]
    assert main(["run", str(path), *args]) == 0
    folders = run_folders(results)
    assert len(folders) == len(RESKILL_TASKS)
    for folder in folders:
        assert RunFolder(folder).is_done(), folder.name
        assert len(eval_table(folder)) == 1 + 2  # steps 0 and 60


def test_registry_defaults_need_nothing_else():
    entry = get_algorithm("spirl")
    config = entry.make_config({}, "reskill/pyramid_stack")
    assert isinstance(config, SPiRLConfig)
    assert config.target_divergence == 5.0 and config.kl_samples == 10 and config.z_scale == 2.0
    # SPiRL's RL side (clvrai/spirl; see the config's field docs).
    assert config.warmup_hl_steps == 5000 and config.buffer_size == 100_000
    assert config.timeout_as_terminal and config.eval_mode == "stochastic"
    assert config.critic_hidden_sizes == (256, 256, 256)
    assert config.skills.preset == "spirl" and config.skills.resolve().prior == "gaussian_mlp"
    assert entry.cls.needs_skills
    suite = {**spirl_suite(RESKILL_TASKS, 100, 50), "algorithms": {"spirl": {}}}
    validate_suite(suite, "s.yaml")  # `spirl: {}` needs nothing else
