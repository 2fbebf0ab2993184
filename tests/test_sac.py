"""Unit tests of SAC and its building blocks (networks, replay, the update, config, resume)."""

from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pydantic
import pytest
import torch
from torch import nn

from algorithms.common.networks import (
    EnsembleLinear,
    QEnsemble,
    SquashedGaussianActor,
    mlp,
    squash_gaussian,
)
from algorithms.common.replay import Batch, ReplayBuffer
from algorithms.common.sac_core import SACCore
from algorithms.registry import get_algorithm
from algorithms.sac import SAC, SACConfig
from benchmark.context import BudgetEnv, RunContext

# -- networks ----------------------------------------------------------------------------------


def test_squashed_gaussian_log_prob_matches_numerical_change_of_variables() -> None:
    """log p(a) = log N(u) − Σ log|da/du|, with da/du taken by central finite differences."""
    gen = torch.Generator().manual_seed(0)
    dt = torch.float64
    mean = torch.randn(64, 2, generator=gen, dtype=dt)
    log_std = torch.randn(64, 2, generator=gen, dtype=dt) * 0.5
    noise = torch.randn(64, 2, generator=gen, dtype=dt)
    scale = torch.tensor([1.0, 3.0], dtype=dt)
    center = torch.tensor([0.0, -1.0], dtype=dt)

    action, log_prob, u = squash_gaussian(mean, log_std, noise, scale, center)

    def squash(x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(x) * scale + center

    h = 1e-6
    jacobian_diag = (squash(u + h) - squash(u - h)) / (2 * h)
    gaussian = torch.distributions.Normal(mean, log_std.exp())
    expected = gaussian.log_prob(u).sum(-1) - jacobian_diag.log().sum(-1)
    torch.testing.assert_close(action, squash(mean + log_std.exp() * noise))
    torch.testing.assert_close(log_prob, expected, rtol=1e-5, atol=1e-5)

    # Far in the tails, where tanh(u) rounds to ±1 in float32, the log-density stays finite.
    f32 = torch.float32
    _, tail_log_prob, _ = squash_gaussian(
        torch.tensor([[30.0], [-30.0]]),
        torch.zeros(2, 1),
        torch.zeros(2, 1),
        torch.ones(1, dtype=f32),
        torch.zeros(1, dtype=f32),
    )
    assert bool(torch.isfinite(tail_log_prob).all())


def test_squashed_gaussian_density_integrates_to_one() -> None:
    """On a 1-d box the density exp(log p(a)) integrates to 1 over [low, high]."""
    dt = torch.float64
    mean, log_std = torch.tensor([[0.3]], dtype=dt), torch.tensor([[-0.2]], dtype=dt)
    noise = torch.linspace(-9, 9, 20001, dtype=dt)[:, None]
    action, log_prob, _ = squash_gaussian(
        mean.expand_as(noise),
        log_std.expand_as(noise),
        noise,
        torch.tensor([2.0], dtype=dt),
        torch.tensor([0.5], dtype=dt),
    )
    mass = torch.trapezoid(log_prob.exp(), action[:, 0])
    assert abs(mass.item() - 1.0) < 1e-4


def test_actor_sampling_bounds_determinism_and_generator() -> None:
    torch.manual_seed(0)
    low, high = np.array([-2.0, 0.0]), np.array([2.0, 1.0])
    actor = SquashedGaussianActor(5, low, high, hidden=(32, 32))
    obs = torch.randn(1000, 5)
    action, log_prob = actor.sample(obs, torch.Generator().manual_seed(1))
    assert action.shape == (1000, 2) and log_prob.shape == (1000,)
    assert bool((action >= torch.tensor(low)).all() and (action <= torch.tensor(high)).all())
    again, _ = actor.sample(obs, torch.Generator().manual_seed(1))
    assert torch.equal(action, again)
    # The acting shortcut draws the same noise and gives the same action, without the density.
    torch.testing.assert_close(actor.sample_action(obs, torch.Generator().manual_seed(1)), action)
    mean, log_std = actor(obs)
    assert bool((log_std >= -20).all() and (log_std <= 2).all())
    torch.testing.assert_close(
        actor.deterministic(obs), torch.tanh(mean) * actor.scale + actor.center
    )
    # Gradients flow to the parameters through the reparameterised sample.
    action.sum().backward()
    assert all(p.grad is not None for p in actor.parameters())


def test_q_ensemble_equals_independent_mlps_with_the_same_weights() -> None:
    torch.manual_seed(0)
    obs_dim, act_dim, hidden = 6, 3, (32, 16)
    ensemble = QEnsemble(obs_dim, act_dim, hidden, n_members=2)
    members = [mlp(obs_dim + act_dim, hidden, 1, nn.ReLU) for _ in range(2)]
    with torch.no_grad():
        for e, member in enumerate(members):
            linears = [m for m in member if isinstance(m, nn.Linear)]
            assert len(linears) == len(ensemble.layers)
            for linear, layer in zip(linears, ensemble.layers, strict=True):
                assert isinstance(layer, EnsembleLinear)
                linear.weight.copy_(layer.weight[e].T)
                linear.bias.copy_(layer.bias[e, 0])
    obs, action = torch.randn(50, obs_dim), torch.randn(50, act_dim)
    q = ensemble(obs, action)
    assert q.shape == (2, 50)
    for e, member in enumerate(members):
        torch.testing.assert_close(q[e], member(torch.cat([obs, action], -1)).squeeze(-1))

    # The gradients with respect to the action agree as well (the actor loss uses them).
    a = action.clone().requires_grad_(True)
    ensemble(obs, a).sum().backward()
    b = action.clone().requires_grad_(True)
    sum(m(torch.cat([obs, b], -1)).sum() for m in members).backward()
    torch.testing.assert_close(a.grad, b.grad)


# -- replay ------------------------------------------------------------------------------------


def _fill(buffer: ReplayBuffer, start: int, count: int) -> None:
    for i in range(start, start + count):
        buffer.add(np.full(2, i), np.full(1, -i), float(i), np.full(2, i + 1), i % 3 == 0)


def test_replay_wraps_around_and_samples_only_filled_slots() -> None:
    buffer = ReplayBuffer(2, 1, capacity=5, rng=np.random.default_rng(0))
    _fill(buffer, 0, 3)
    assert len(buffer) == 3 and buffer.ptr == 3
    assert set(buffer.sample_indices(200).tolist()) <= {0, 1, 2}
    _fill(buffer, 3, 4)  # 7 transitions into 5 slots: 5 and 6 overwrite slots 0 and 1
    assert len(buffer) == 5 and buffer.ptr == 2
    assert buffer.reward.tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]
    assert buffer.terminated.tolist() == [False, True, False, True, False]
    batch = buffer.sample(64)
    assert batch.obs.shape == (64, 2) and batch.action.shape == (64, 1)
    assert batch.reward.shape == (64,) and batch.terminated.dtype == torch.float32
    torch.testing.assert_close(batch.next_obs, batch.obs + 1)


def test_replay_state_dict_round_trips_exactly_and_holds_only_the_filled_part() -> None:
    buffer = ReplayBuffer(2, 1, capacity=100, rng=np.random.default_rng(0))
    _fill(buffer, 0, 7)
    state = buffer.state_dict()
    assert state["obs"].shape == (7, 2) and state["size"] == 7 and state["ptr"] == 7
    _fill(buffer, 7, 3)  # the state is a copy: later writes do not change it
    assert state["reward"].tolist() == [float(i) for i in range(7)]

    restored = ReplayBuffer(2, 1, capacity=100)
    restored.load_state_dict(state)
    assert (restored.ptr, restored.size) == (7, 7)
    for name in ("obs", "action", "reward", "next_obs", "terminated"):
        original, copied = getattr(buffer, name), getattr(restored, name)
        assert np.array_equal(copied[:7], original[:7]) and not copied[7:].any()
    # Loading into a used buffer clears what it held beyond the restored size.
    buffer.load_state_dict(state)
    assert buffer.size == 7 and buffer.reward[7:10].tolist() == [0.0, 0.0, 0.0]

    full = ReplayBuffer(2, 1, capacity=4)
    _fill(full, 0, 6)
    again = ReplayBuffer(2, 1, capacity=4)
    again.load_state_dict(full.state_dict())
    assert (again.ptr, again.size) == (full.ptr, full.size) == (2, 4)
    assert np.array_equal(again.obs, full.obs)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(2, 1, capacity=5).load_state_dict(full.state_dict())


def test_replay_state_loads_with_torch_weights_only(tmp_path: Any) -> None:
    buffer = ReplayBuffer(2, 1, capacity=10, rng=np.random.default_rng(0))
    _fill(buffer, 0, 4)
    torch.save(buffer.state_dict(), tmp_path / "replay.pt")
    restored = ReplayBuffer(2, 1, capacity=10)
    restored.load_state_dict(torch.load(tmp_path / "replay.pt", weights_only=True))
    assert np.array_equal(restored.obs, buffer.obs)


# -- the update --------------------------------------------------------------------------------


def _core(**kwargs: Any) -> SACCore:
    torch.manual_seed(0)
    return SACCore(3, np.array([-2.0]), np.array([2.0]), hidden_sizes=(16, 16), **kwargs)


def test_target_bootstraps_through_truncation_but_not_termination() -> None:
    """y = r + γ·(1 − terminated)·(min Q̄(s', a') − α log π(a'|s')), a' with the core's noise."""
    core = _core(gamma=0.9, alpha=0.5)
    next_obs = torch.randn(4, 3)
    batch = Batch(
        obs=torch.randn(4, 3),
        action=torch.zeros(4, 1),
        reward=torch.tensor([1.0, 2.0, 3.0, 4.0]),
        next_obs=next_obs,
        # Transitions 0 and 2 are not terminal (2 could be a time-limit truncation: stored the
        # same way); 1 and 3 are terminal.
        terminated=torch.tensor([0.0, 1.0, 0.0, 1.0]),
    )
    state = core.generator.get_state()
    target = core.compute_target(batch)

    core.generator.set_state(state)  # replay the same policy noise by hand
    with torch.no_grad():
        next_action, next_log_prob = core.actor.sample(next_obs, core.generator)
        soft_value = torch.minimum(*core.critic_target(next_obs, next_action)) - 0.5 * next_log_prob
    expected = torch.tensor([1.0, 2.0, 3.0, 4.0]) + 0.9 * torch.tensor([1.0, 0, 1, 0]) * soft_value
    torch.testing.assert_close(target, expected)
    assert target[1].item() == 2.0 and target[3].item() == 4.0
    assert bool((target[[0, 2]] != batch.reward[[0, 2]]).all())


def test_update_changes_what_it_should_and_tunes_alpha() -> None:
    core = _core(alpha=1.0)
    batch = Batch(
        torch.randn(32, 3),
        torch.rand(32, 1) * 4 - 2,
        torch.randn(32),
        torch.randn(32, 3),
        torch.zeros(32),
    )
    before = copy.deepcopy(core.state_dict())
    info = core.update(batch, diagnostics=True)
    assert info is not None and {"q_loss", "actor_loss", "alpha", "entropy"} <= set(info)
    assert core.update(batch) is None and core.num_updates == 2
    for key in ("actor", "critic", "critic_target"):
        for name, value in getattr(core, key).state_dict().items():
            if name in ("center", "scale"):
                continue
            assert not torch.equal(value, before[key][name]), (key, name)
    # Polyak: the target moved only a little toward the critic.
    w, w_target = core.critic.layers[1].weight, core.critic_target.layers[1].weight
    w0 = before["critic_target"]["layers.1.weight"]
    assert (w_target - w0).abs().max() < (w - w0).abs().max()
    assert core.log_alpha.item() != 0.0
    # The critics' weights get no gradient from the actor loss, but get it back on.
    assert all(p.requires_grad for p in core.critic.parameters())

    fixed = _core(alpha=0.2, autotune=False)
    fixed.update(batch)
    assert math.isclose(fixed.alpha.item(), 0.2, rel_tol=1e-6)


# -- config ------------------------------------------------------------------------------------


def test_config_defaults_document_themselves_and_validate() -> None:
    config = SACConfig()
    assert (config.gamma, config.tau, config.batch_size, config.hidden_sizes) == (
        0.99,
        0.005,
        256,
        (256, 256),
    )
    for name, field in SACConfig.model_fields.items():
        assert field.description, f"{name} has no docstring"
    assert get_algorithm("sac").cls is SAC


@pytest.mark.parametrize(
    "overrides",
    [
        {"learning_rate": 1e-3},  # unknown key (SB3's name)
        {"batch_size": "many"},
        {"batch_size": 12.5},
        {"batch_size": 0},
        {"gamma": 1.5},
        {"hidden_sizes": [256, "wide"]},
        {"hidden_sizes": []},
        {"autotune": "sometimes"},
        {"target_entropy": "minus one"},
    ],
)
def test_config_rejects_unknown_keys_and_ill_typed_values(overrides: dict[str, Any]) -> None:
    with pytest.raises(pydantic.ValidationError):
        SACConfig(**overrides)
    with pytest.raises(pydantic.ValidationError):
        get_algorithm("sac").make_config(overrides)


# -- training and resume -----------------------------------------------------------------------

_SMALL = {"learning_starts": 100, "batch_size": 32, "hidden_sizes": (32, 32), "log_interval": 50}


def _make(seed: int = 3, **overrides: Any) -> tuple[SAC, gym.Env]:
    env = gym.make("Pendulum-v1")
    config = SACConfig(**{**_SMALL, **overrides})
    obs_space, action_space = env.observation_space, env.action_space
    assert isinstance(obs_space, gym.spaces.Box) and isinstance(action_space, gym.spaces.Box)
    return SAC(config, obs_space, action_space, seed, torch.device("cpu")), env


def _weights(algo: SAC) -> dict[str, torch.Tensor]:
    core = algo.core
    return {
        **{f"actor.{k}": v for k, v in core.actor.state_dict().items()},
        **{f"critic.{k}": v for k, v in core.critic.state_dict().items()},
        **{f"target.{k}": v for k, v in core.critic_target.state_dict().items()},
        "log_alpha": core.log_alpha.detach(),
    }


def test_training_logs_diagnostics_and_eval_policy_is_deterministic() -> None:
    algo, env = _make()
    logged: list[tuple[int, dict[str, float]]] = []
    ctx = RunContext(
        BudgetEnv(env, budget=300, run_seed=3),
        3,
        torch.device("cpu"),
        log_sink=lambda step, metrics: logged.append((step, dict(metrics))),
    )
    rng_state = torch.get_rng_state()
    algo.train(ctx)
    assert ctx.steps == 300 and algo.core.num_updates == 200 and len(algo.replay) == 300
    assert [step for step, _ in logged] == [150, 200, 250, 300]
    assert {"q_loss", "actor_loss", "alpha", "entropy"} <= set(logged[0][1])
    assert torch.equal(torch.get_rng_state(), rng_state)  # the global torch RNG is left alone

    policy = algo.eval_policy()
    policy.reset()
    obs = np.array([1.0, 0.0, 0.5], dtype=np.float32)
    generator_state = algo.core.generator.get_state()
    first = policy.act(obs)
    assert first.shape == (1,) and np.array_equal(first, policy.act(obs))
    assert torch.equal(algo.core.generator.get_state(), generator_state)


def test_same_seed_same_run_other_seed_other_run() -> None:
    runs = []
    for seed in (3, 3, 4):
        algo, env = _make(seed)
        algo.train(RunContext.standalone(env, seed, 250))
        runs.append(_weights(algo))
    assert all(torch.equal(runs[0][k], runs[1][k]) for k in runs[0])
    assert not torch.equal(runs[0]["actor.head.weight"], runs[2]["actor.head.weight"])


def test_resume_at_a_reset_equals_the_uninterrupted_run_bit_for_bit() -> None:
    """Snapshot `state_dict()` at the reset after step 400 (the hook the harness checkpoints in),
    rebuild SAC and a context whose counters are the snapshot's, load, continue to 600."""
    budget, seed = 600, 3
    algo, env = _make(seed)
    ctx = RunContext.standalone(env, seed, budget)
    snapshot: dict[str, Any] = {}

    def before_reset() -> None:
        if ctx.steps == 400 and not snapshot:
            snapshot.update(
                state=copy.deepcopy(algo.state_dict()),
                steps=ctx.env.steps,
                episodes=ctx.env.episodes,
            )

    ctx.env.before_reset = before_reset
    algo.train(ctx)
    assert snapshot["steps"] == 400 and snapshot["episodes"] == 2

    resumed, env2 = _make(seed)
    ctx2 = RunContext.standalone(env2, seed, budget)
    ctx2.env.restore(snapshot["steps"], snapshot["episodes"])
    resumed.load_state_dict(snapshot["state"])
    resumed.train(ctx2)

    assert ctx2.steps == budget
    assert resumed.core.num_updates == algo.core.num_updates == budget - 100
    final, final_resumed = _weights(algo), _weights(resumed)
    for name, value in final.items():
        assert torch.equal(value, final_resumed[name]), name
    assert torch.equal(algo.core.generator.get_state(), resumed.core.generator.get_state())
    assert algo.rng.bit_generator.state == resumed.rng.bit_generator.state
    assert np.array_equal(algo.replay.obs, resumed.replay.obs)
