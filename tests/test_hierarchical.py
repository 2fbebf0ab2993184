"""The on-policy hierarchical family: ReSkill, DSR, DirectRefinement, NoRefinement.

Unit tests use an untrained tiny `SkillModel` with ReSkill's flow prior (no data needed) on a toy
env (both from `tests/helpers.py`); the runs share one artifact store per test session (tiny
datasets and skill models).
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from pydantic import ValidationError
from torch import nn

from algorithms.common.numpy_mlp import NumpyMLP
from algorithms.common.ppo import gae, gae_over_episodes
from algorithms.common.rnd import RND, NumpyRND, refinement_weight
from algorithms.dsr import DSR, DSRConfig
from algorithms.registry import get_algorithm
from algorithms.reskill import ReSkillConfig, residual_gate
from benchmark.__main__ import main
from benchmark.context import RunContext
from benchmark.plan import expand
from benchmark.runner import RunOptions, run_cell
from benchmark.spec import load_suite, validate_suite
from benchmark.store import RunFolder
from tests.helpers import (
    ACT_DIM,
    OBS_DIM,
    TINY_HIERARCHICAL,
    ToyEnv,
    eval_table,
    hierarchical_suite,
    make_hierarchical,
    run_folders,
    train_on_toy,
    untrained_reskill_skills,
)

H = 10
FAMILY = ["reskill", "dsr", "direct_refinement", "direct_refinement_decoder", "no_refinement"]
RESKILL_TASKS = [
    "reskill/table_cleanup",
    "reskill/slippery_push",
    "reskill/pyramid_stack",
    "reskill/complex_hook",
]


class ActionRecorder(gym.Wrapper[Any, Any, Any, Any]):
    """Records every observation an action was taken in and the action."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.log: list[tuple[np.ndarray, np.ndarray]] = []
        self.obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> Any:
        self.obs, info = self.env.reset(**kwargs)
        return self.obs, info

    def step(self, action: Any) -> Any:
        assert self.obs is not None
        self.log.append((self.obs, np.asarray(action)))
        result = self.env.step(action)
        self.obs = result[0]
        return result


# ---- GAE over skill-level transitions ----------------------------------------------------


def test_ta_mdp_gae_with_gamma_h_matches_a_hand_computation():
    """Three skills of one episode: two of H = 10 steps and a last one of 4, cut by the time
    limit (bootstrapped). DSR's TA-MDP transition returns (the discounted option; the default sum
    is in tests/test_dsr.py), discounts γ^h and GAE by hand."""
    gamma, lam = 0.9, 0.8
    algo = make_hierarchical("dsr", gamma=gamma, lam=lam, ta_reward="discounted")
    lengths = np.array([10, 10, 4])
    rewards = np.zeros(24)
    rewards[[0, 9, 12, 23]] = [1.0, 2.0, 3.0, 4.0]
    data = {
        "reward": rewards,
        "start": np.array([0, 10, 20]),
        "length": lengths,
    }
    returns, discounts = algo.ta_transitions(data)
    # R_i = Σ_j γ^j r_{t_i + j} within each skill.
    expected_returns = [1.0 + 2.0 * 0.9**9, 3.0 * 0.9**2, 4.0 * 0.9**3]
    assert returns == pytest.approx(expected_returns)
    assert discounts == pytest.approx([0.9**10, 0.9**10, 0.9**4])

    values = np.array([0.5, -0.2, 0.3])
    last = 0.7  # V(s_T) of the truncating state
    adv, ret = gae_over_episodes(
        returns, values, discounts, np.array([0, 0, 2]), np.array([0, 0, last]), lam
    )
    r0, r1, r2 = expected_returns
    g10, g4 = 0.9**10, 0.9**4
    d2 = r2 + g4 * last - 0.3
    d1 = r1 + g10 * 0.3 - (-0.2)
    d0 = r0 + g10 * (-0.2) - 0.5
    a2 = d2
    a1 = d1 + g10 * lam * a2
    a0 = d0 + g10 * lam * a1
    assert adv == pytest.approx([a0, a1, a2])
    assert ret == pytest.approx(
        [r0 + g10 * (r1 + g10 * (r2 + g4 * last)), r1 + g10 * (r2 + g4 * last), r2 + g4 * last]
    )

    # The ablation's γ̃ = γ per skill step, and a termination (no bootstrap).
    ablation = make_hierarchical("dsr", gamma=gamma, ta_discount="gamma", ta_reward="discounted")
    assert ablation.ta_transitions(data)[1] == pytest.approx([0.9, 0.9, 0.9])
    adv_t, _ = gae(returns, values, discounts, 0.0, lam)
    adv_e, _ = gae_over_episodes(returns, values, discounts, np.array([0, 0, 1]), np.zeros(3), lam)
    assert adv_e == pytest.approx(adv_t)


def test_gae_splits_at_episode_ends_and_refuses_an_open_end():
    rewards, values = np.ones(4), np.zeros(4)
    discounts = np.full(4, 0.5)
    adv, _ = gae_over_episodes(rewards, values, discounts, np.array([0, 1, 0, 1]), np.zeros(4), 1.0)
    # Two episodes of two transitions: A = r + 0.5·r, then r, each.
    assert adv == pytest.approx([1.5, 1.0, 1.5, 1.0])
    with pytest.raises(ValueError, match="must end an episode"):
        gae_over_episodes(rewards, values, discounts, np.zeros(4, dtype=int), np.zeros(4), 1.0)


# ---- the refinement weight ---------------------------------------------------------------


def test_rnd_weight_falls_with_the_error_and_stays_in_the_unit_interval():
    errors = np.linspace(0.0, 2.0, 401)
    for c, k in [(0.2, -400.0), (0.4, -300.0), (0.6, -200.0)]:
        w = refinement_weight(errors, c, k)
        assert np.all((w >= 0.0) & (w <= 1.0))
        assert np.all(np.diff(w) <= 0.0)  # smaller error, larger weight (the paper's direction)
        assert w[0] > 0.99 and w[-1] < 0.01
        assert refinement_weight(c, c, k) == pytest.approx(0.5)
    # Extreme errors neither overflow nor leave [0, 1].
    assert refinement_weight(1e6, 0.4, -300.0) == 0.0
    assert refinement_weight(-1e6, 0.4, -300.0) == 1.0


def test_rnd_error_is_small_on_trained_inputs_and_large_on_new_ones():
    torch.manual_seed(0)
    rnd = RND(5, (32, 32), 8, target_scale=10.0)
    seen = torch.randn(512, 5)
    novel = torch.randn(512, 5) + 4.0
    before = float(rnd.error(seen).mean().detach())
    optimizer = torch.optim.Adam(rnd.predictor.parameters(), lr=1e-2)
    rnd.fit(seen, optimizer, epochs=60, batch_size=64, rng=np.random.default_rng(0))
    after = float(rnd.error(seen).mean().detach())
    assert after < 0.2 * before
    assert float(rnd.error(novel).mean().detach()) > 5 * after
    # The numpy copy the algorithm acts with computes the same error.
    copy = NumpyRND(rnd)
    x = seen[:3]
    expected = rnd.error(x).detach().tolist()
    assert [copy.error(row.numpy()) for row in x] == pytest.approx(expected, rel=1e-4)
    # Its fused pass (both networks at once) agrees with running the two copies one by one.
    rows = torch.cat([seen[:20], novel[:20]]).numpy()
    separate = [float(np.mean(np.square(copy.predictor(r) - copy.target(r)))) for r in rows]
    assert [copy.error(r) for r in rows] == pytest.approx(separate, rel=1e-6)


def test_dsr_weights_come_from_the_rnd_error():
    algo = make_hierarchical("dsr", hl_steps_per_epoch=1000)  # no update: one RND throughout
    train_on_toy(algo, 45)
    assert isinstance(algo, DSR) and algo.rnd_copy is not None
    x = np.stack(algo.rollout.steps["residual_input"])
    s, z = x[:, :OBS_DIM], x[:, OBS_DIM : OBS_DIM + algo.n_z]
    expected = [
        refinement_weight(algo.rnd_copy.error(algo.rnd_input(a, b)), 0.4, -300)
        for a, b in zip(s, z, strict=True)
    ]
    assert algo.rollout.steps["weight"] == pytest.approx(expected)


def test_rnd_calibrate_sets_the_mean_error_and_the_numpy_copy_keeps_it():
    torch.manual_seed(0)
    rnd = RND(5, (32, 32), 8, target_scale=10.0)
    x = torch.randn(256, 5)
    scale = rnd.calibrate(x)
    assert scale == pytest.approx(float(rnd.error(x).mean()))
    assert float(rnd.error_scale) == pytest.approx(scale) and scale != 1.0
    assert NumpyRND(rnd).error_scale == pytest.approx(scale)
    assert "error_scale" in rnd.state_dict()  # checkpointed with the networks


def test_dsr_epoch_mean_scale_divides_the_error_by_the_last_epochs_mean():
    # A gentle mapping (k = −1), so that the weights are not all saturated at 0 or 1.
    algo = make_hierarchical("dsr", rnd_error_scale="epoch_mean", rnd_k=-1.0, hl_steps_per_epoch=6)
    train_on_toy(algo, 150)  # three epochs of 6 skills (60 env steps), and part of a fourth
    assert isinstance(algo, DSR) and algo.epochs_done >= 2 and algo.rnd_copy is not None
    rnd = algo.modules["rnd"]
    assert isinstance(rnd, RND)
    scale = float(rnd.error_scale)
    assert scale != 1.0 and algo.rnd_copy.error_scale == pytest.approx(scale)
    x = np.stack(algo.rollout.steps["residual_input"])  # this epoch's steps, acted with that scale
    s, z = x[:, :OBS_DIM], x[:, OBS_DIM : OBS_DIM + algo.n_z]
    errors = [algo.rnd_copy.error(algo.rnd_input(a, b)) for a, b in zip(s, z, strict=True)]
    expected = [refinement_weight(e / scale, 0.4, -1.0) for e in errors]
    assert algo.rollout.steps["weight"] == pytest.approx(expected)
    raw = [refinement_weight(e, 0.4, -1.0) for e in errors]
    assert raw != pytest.approx(expected)  # the scale changed the weights


def test_direct_refinement_weight_is_one_and_no_refinement_keeps_the_decoded_action():
    direct = make_hierarchical("direct_refinement", hl_steps_per_epoch=1000)
    train_on_toy(direct, 45)
    assert direct.rollout.num_steps > 0 and set(direct.rollout.steps["weight"]) == {1.0}
    assert "rnd" not in direct.modules and direct.residual is not None
    policy = direct.eval_policy()
    assert policy.weight(np.zeros(OBS_DIM, np.float32), np.zeros(direct.n_z, np.float32)) == 1.0

    # NoRefinement: no residual at all, and every executed action is the decoder's (clipped) for
    # the skill active at that step. No update within the run, so the rollout keeps every skill.
    frozen = make_hierarchical("no_refinement", hl_steps_per_epoch=1000)
    assert frozen.residual is None and "rnd" not in frozen.modules
    recorder = ActionRecorder(ToyEnv())
    frozen.train(RunContext.standalone(recorder, seed=0, budget=125))
    skills = frozen.rollout.skills
    assert frozen.rollout.num_steps > 100
    for z, start, length in zip(skills["z"], skills["start"], skills["length"], strict=True):
        for obs, action in recorder.log[start : start + length]:
            decoded = frozen.low.decode(np.asarray(obs, np.float32), z)
            assert np.array_equal(action, np.clip(decoded, -1.0, 1.0))
    assert set(frozen.rollout.steps["weight"]) == {0.0}
    policy = frozen.eval_policy()
    obs = np.ones(OBS_DIM, np.float32)
    policy.reset()
    action = policy.act(obs)
    assert policy.z is not None
    assert np.array_equal(action, np.clip(policy.low.decode(obs, policy.z), -1.0, 1.0))


# ---- ReSkill's gate ----------------------------------------------------------------------


def test_reskill_gate_follows_its_schedule():
    c, k = 18_000.0, 1e-3
    assert residual_gate(18_000, c, k) == pytest.approx(0.5)
    assert residual_gate(0, c, k) == pytest.approx(1.0 / (1.0 + np.exp(18.0)))
    assert residual_gate(10**9, c, k) == 1.0 and residual_gate(-(10**9), c, k) == 0.0
    steps = np.arange(0, 40_000, 500)
    assert np.all(np.diff([residual_gate(int(t), c, k) for t in steps]) >= 0)

    # In training, every step of a skill uses the gate at the env-step count of the skill's start,
    # divided by ReSkill's worker count (C and k count one worker's steps): with 2 workers and
    # C = 20 per worker the gate is ½ at the run's 40th env step.
    algo = make_hierarchical(
        "reskill", gate_c=20.0, gate_k=0.1, gate_workers=2, hl_steps_per_epoch=1000
    )
    train_on_toy(algo, 150)
    skills, weights = algo.rollout.skills, algo.rollout.steps["weight"]
    # The toy env's episodes start at known global steps; skills start every H steps within them.
    starts = []
    env_steps = 0
    for length in skills["length"]:
        starts.append(env_steps)
        env_steps += length
    expected = [
        residual_gate(start / 2, 20.0, 0.1)
        for start, length in zip(starts, skills["length"], strict=True)
        for _ in range(length)
    ]
    assert weights == pytest.approx(expected)
    assert weights[0] < 0.2 < 0.8 < weights[-1]  # it rose from ~0 to ~1 over the run
    assert algo.eval_policy().weight(np.zeros(OBS_DIM), np.zeros(algo.n_z)) == 1.0  # test time


def test_reskill_logs_the_residual_mean_action_it_acted_with():
    """Each update logs the RMS of the residual's mean action over the epoch's inputs, measured
    before the update (the residual that acted): the bias the gate lets through."""
    algo = make_hierarchical("reskill", hl_steps_per_epoch=6)
    logged: list[dict[str, float]] = []
    residual_before: list[dict[str, torch.Tensor]] = []
    update = algo.update_residual

    def recording_update(data: Any, advantages: torch.Tensor) -> dict[str, float]:
        assert algo.residual is not None
        residual_before.append({k: v.clone() for k, v in algo.residual.state_dict().items()})
        inputs = torch.as_tensor(data["residual_input"], dtype=torch.float32)
        residual_before[-1]["_inputs"] = inputs
        return update(data, advantages)

    algo.update_residual = recording_update  # type: ignore[method-assign]
    ctx = RunContext.standalone(ToyEnv(), seed=0, budget=200)
    ctx.log = logged.append  # type: ignore[method-assign,assignment]
    algo.train(ctx)
    assert logged and all("residual_mean_rms" in info for info in logged)
    assert algo.residual is not None
    for info, state in zip(logged, residual_before, strict=True):
        inputs = state.pop("_inputs")
        algo.residual.load_state_dict(state)
        with torch.no_grad():
            mean = algo.residual.mean_net(inputs)
        per_dimension = mean.square().mean(0).sqrt()  # RMS over the inputs, per dimension
        assert info["residual_mean_rms"] == pytest.approx(float(per_dimension.mean()), rel=1e-6)
        assert info["residual_mean_rms"] > 0


# ---- cadence, budget, updates ------------------------------------------------------------


@pytest.mark.parametrize("name", FAMILY)
def test_budget_counts_env_steps_and_the_high_level_acts_every_h_steps(name):
    algo = make_hierarchical(name)
    hl_steps: list[int] = []
    choose = algo.choose_skill
    env = ToyEnv()
    ctx = RunContext.standalone(env, seed=0, budget=437)  # not a multiple of H

    def recording_choose(obs: np.ndarray) -> Any:
        hl_steps.append(ctx.steps)
        return choose(obs)

    algo.choose_skill = recording_choose  # type: ignore[method-assign]
    algo.train(ctx)
    assert ctx.steps == 437 and env.total_steps == 437
    lengths = [*env.episode_lengths, env.t]
    expected = [
        s + k for s, n in zip(env.episode_starts, lengths, strict=True) for k in range(0, n, H)
    ]
    assert hl_steps == expected
    assert algo.epochs_done > 0  # both levels were updated at epoch ends
    # An epoch ends at an episode end: the rollout left over holds whole episodes only, or the
    # skills of the episode the budget cut.
    assert algo.rollout.num_skills < 6 + 3


def test_updates_change_both_levels_and_the_weights_stay_finite():
    for name in ("reskill", "dsr"):
        algo = make_hierarchical(name)
        before = {k: [p.clone() for p in m.parameters()] for k, m in algo.modules.items()}
        train_on_toy(algo, 200)
        for key in ("hl_policy", "hl_value", "residual"):
            after = list(algo.modules[key].parameters())
            assert any(not torch.equal(a, b) for a, b in zip(after, before[key], strict=True)), key
        assert all(torch.isfinite(p).all() for m in algo.modules.values() for p in m.parameters())


def test_numpy_copies_compute_what_the_torch_networks_do():
    torch.manual_seed(0)
    net = nn.Sequential(
        nn.Linear(7, 16),
        nn.BatchNorm1d(16),
        nn.LeakyReLU(0.2),
        nn.Linear(16, 8),
        nn.Tanh(),
        nn.Linear(8, 3),
        nn.ReLU(),
    )
    net.train()
    net(torch.randn(64, 7) * 3 + 1)  # give BatchNorm running statistics
    net.eval()
    x = torch.randn(5, 7)
    copy = NumpyMLP.from_torch(net)
    assert np.allclose(copy(x.numpy()), net(x).detach().numpy(), atol=1e-5)
    assert np.allclose(copy(x[0].numpy()), net(x[:1]).detach().numpy()[0], atol=1e-5)
    with pytest.raises(TypeError, match="cannot copy"):
        NumpyMLP.from_torch(nn.Sequential(nn.Linear(2, 2), nn.Dropout()))


def test_eval_policy_is_deterministic_and_a_snapshot():
    algo = make_hierarchical("dsr")
    policy = algo.eval_policy()
    obs = np.linspace(-1, 1, OBS_DIM).astype(np.float32)
    policy.reset()
    first = np.stack([policy.act(obs) for _ in range(12)])
    policy.reset()
    assert np.array_equal(first, np.stack([policy.act(obs) for _ in range(12)]))
    train_on_toy(algo, 200)  # training updates the algorithm, not the snapshot
    policy.reset()
    assert np.array_equal(first, np.stack([policy.act(obs) for _ in range(12)]))


# ---- registry ----------------------------------------------------------------------------


def test_registry_entries_defaults_and_presets():
    reskill = get_algorithm("reskill")
    config = reskill.make_config({}, "reskill/pyramid_stack")
    assert isinstance(config, ReSkillConfig)
    assert (config.gate_c, config.gate_k, config.hl_steps_per_epoch) == (45_000, 1.25e-4, 2000)
    config = reskill.make_config({}, "reskill/slippery_push")
    assert (config.gate_c, config.gate_k, config.hl_steps_per_epoch) == (18_000, 1e-3, 3000)
    assert config.gate_workers == 15  # ReSkill's MPI workers: C counts one worker's steps
    assert (config.clip_ratio, config.pi_lr, config.vf_lr, config.lam) == (0.3, 1e-4, 1e-3, 0.97)
    assert (config.hl_target_kl, config.residual_target_kl) == (0.3, 0.9)
    assert config.skills.resolve().prior == "flow"

    for name, refinement in [
        ("dsr", "rnd"),
        ("direct_refinement", "direct"),
        ("direct_refinement_decoder", "decoder"),
        ("no_refinement", "none"),
    ]:
        entry = get_algorithm(name)
        assert entry.cls is DSR and entry.cls.needs_skills
        dsr_config = entry.make_config({})
        assert isinstance(dsr_config, DSRConfig) and dsr_config.refinement == refinement
        assert dsr_config.ta_discount == "gamma_h"
    assert get_algorithm("direct_refinement").description.startswith("DirectRefinement")
    with pytest.raises(ValueError, match="fixed by the 'no_refinement' entry"):
        get_algorithm("no_refinement").make_config({"refinement": "rnd"})
    with pytest.raises(ValidationError):
        get_algorithm("dsr").make_config({"rnd_k": 5.0})  # k must be negative
    suite = {
        "name": "s",
        "tasks": RESKILL_TASKS,
        "algorithms": {name: {} for name in FAMILY},
        "seeds": [0],
        "budget": 100,
        "eval": {"interval": 50, "episodes": 1},
    }
    validate_suite(suite, "s.yaml")  # `{}` needs nothing else for any of the four


# ---- runs --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "changes"),
    # `python -m benchmark check` resumes every algorithm of the family with its defaults
    # (tests/test_check.py); these are the DSR options it does not run.
    [
        ("dsr", {"rnd_error_scale": "epoch_mean", "rnd_input_norm": "skill_model"}),
        ("dsr", {"rnd_error_scale": "fixed"}),
    ],
)
def test_checkpoint_resume_gives_the_same_evaluation_rows(
    name, changes, write_suite, tmp_path, artifacts, stop_after_resets
):
    raw = hierarchical_suite([name], ["reskill/place_multigoal"], 400, 100)
    raw["algorithms"][name] = {**TINY_HIERARCHICAL, **changes}
    suite = load_suite(write_suite(raw))
    [cell] = expand(suite)
    options = RunOptions(artifacts=artifacts)
    full = run_cell(cell, tmp_path / "full" / cell.folder_name, options=options)
    assert full.status == "done", full.reason

    folder = tmp_path / "resumed" / cell.folder_name
    first = run_cell(cell, folder, should_stop=stop_after_resets(5), options=options)
    assert first.status == "interrupted" and first.steps == 250  # the 6th reset
    checkpoint = RunFolder(folder).load_checkpoint()
    assert checkpoint is not None
    # The checkpoint falls inside an epoch (6 skills = 1.2 episodes): its rollout is not empty.
    assert len(checkpoint["algorithm"]["rollout"]["skills"]["obs"]) > 0
    second = run_cell(cell, folder, options=options)
    assert second.status == "done", second.reason
    assert eval_table(folder) == eval_table(full.folder)
    assert len(eval_table(folder)) == 1 + 5  # header, steps 0, 100, ..., 400
    diagnostics = RunFolder(folder).diagnostics.read_text()
    assert diagnostics == RunFolder(full.folder).diagnostics.read_text()
    assert max(json.loads(line)["step"] for line in diagnostics.splitlines()) > 250


def test_end_to_end_each_algorithm_on_each_reskill_task(write_suite, tmp_path, artifacts):
    path = write_suite(hierarchical_suite(FAMILY, RESKILL_TASKS, 120, 120))
    results = tmp_path / "results"
    args = ["--results", str(results), "--artifacts", str(artifacts), "--workers", "2"]
    assert main(["run", str(path), *args]) == 0
    folders = run_folders(results)
    assert len(folders) == len(FAMILY) * len(RESKILL_TASKS)
    for folder in folders:
        assert RunFolder(folder).is_done(), folder.name
        assert len(eval_table(folder)) == 1 + 2  # header, steps 0 and 120


def test_gaussian_policy_density_matches_torch_distributions():
    from algorithms.common.ppo import GaussianPolicy

    torch.manual_seed(0)
    policy = GaussianPolicy(5, 3, (8,), init_log_std=-0.5, std_bounds=(0.2, 1.0))
    x, actions = torch.randn(10, 5), torch.randn(10, 3)
    mean, std = policy.distribution(x)
    normal = torch.distributions.Normal(mean, std)
    assert torch.allclose(policy.log_prob(x, actions), normal.log_prob(actions).sum(-1), atol=1e-5)
    sampled, log_prob = policy.sample(x, torch.Generator().manual_seed(0))
    assert torch.allclose(log_prob, normal.log_prob(sampled).sum(-1), atol=1e-5)
    # The std is clipped: a log-std far outside the bounds gives the bound.
    with torch.no_grad():
        policy.log_std.fill_(-5.0)
    assert torch.allclose(policy.distribution(x)[1], torch.full((3,), 0.2))


@pytest.mark.parametrize("name", FAMILY)
def test_high_level_samples_carry_their_policy_log_density(name):
    algo = make_hierarchical(name)
    obs = np.random.default_rng(0).normal(size=OBS_DIM).astype(np.float32)
    n, log_prob, z = algo.choose_skill(obs)
    expected = algo.hl_policy.log_prob(torch.as_tensor(obs)[None], torch.as_tensor(n)[None])
    assert log_prob == pytest.approx(float(expected.detach()), abs=1e-4)
    assert np.allclose(z, algo.prior_inverse(n, obs))


def test_low_level_numpy_sampling_has_the_policy_density():
    from algorithms.common.ppo import GaussianPolicy
    from algorithms.hierarchical import LowLevel

    torch.manual_seed(0)
    policy = GaussianPolicy(OBS_DIM + 4 + ACT_DIM, ACT_DIM, (8,), -0.5, (0.2, 1.0))
    low = LowLevel(untrained_reskill_skills(), policy)
    rng = np.random.default_rng(0)
    x = rng.normal(size=OBS_DIM + 4 + ACT_DIM).astype(np.float32)
    noise = rng.normal(size=ACT_DIM).astype(np.float32)
    assert low.residual is not None
    action, log_prob = low.residual.sample(x, noise)
    expected = policy.log_prob(torch.as_tensor(x)[None], torch.as_tensor(action)[None])
    assert log_prob == pytest.approx(float(expected.detach()), abs=1e-5)
    assert np.allclose(
        action,
        policy.deterministic(torch.as_tensor(x)).numpy() + low.residual.std * noise,
        atol=1e-6,
    )
