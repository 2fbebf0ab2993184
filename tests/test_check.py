"""`python -m benchmark check`: every built-in algorithm and the example plugin keep the contract;
toy algorithms that break it (one ignores its seed, one forgets its optimiser and RNG state on
resume, one steps past its budget, one never returns) fail exactly the checks they break, named."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from algorithms.base import Algorithm, AlgorithmConfig, FunctionPolicy, Policy, TrainContext
from algorithms.registry import ALGORITHMS, algorithm_names, get_algorithm, register_algorithm
from benchmark.__main__ import main
from benchmark.check import (
    SMALL_CONFIGS,
    TINY_SKILL_MODELS,
    CheckResult,
    FreshProcess,
    check_algorithm,
    first_difference,
    make_subject,
)
from tests.helpers import SMALL_SAC

BUILTINS = sorted(
    n for n in algorithm_names() if get_algorithm(n).cls.__module__.startswith("algorithms.")
)


@pytest.fixture(scope="module")
def fresh() -> Iterator[FreshProcess]:
    """One fresh process resumes the killed runs of every check in this module."""
    with FreshProcess() as process:
        yield process


def run_check(name: str, tmp_path: Path, artifacts: Path, fresh: FreshProcess, **kw: Any):
    subject = make_subject(name, scratch=tmp_path / "runs", artifacts=artifacts, **kw)
    return {r.name: r for r in check_algorithm(subject, fresh)}


def failed(results: Mapping[str, CheckResult]) -> dict[str, list[str]]:
    return {name: r.problems for name, r in results.items() if not r.passed}


# ---- the built-ins and the example plugin pass -------------------------------------------


@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_algorithm_passes(name, tmp_path, artifacts, fresh):
    results = run_check(name, tmp_path, artifacts, fresh)
    assert not failed(results)
    skill_based = get_algorithm(name).cls.needs_skills
    assert ("skills/named-model" in results) == skill_based
    assert len(results) == 10 + skill_based


def test_the_example_plugin_passes(tmp_path, artifacts, fresh):
    assert "hillclimb" in algorithm_names(), "pip install -e examples/hillclimb"
    assert not failed(run_check("hillclimb", tmp_path, artifacts, fresh))


def test_small_configs_name_only_built_ins_and_each_skill_preset_has_a_tiny_model():
    """The check's small configs (which the tests' tiny hierarchical config is built from, so
    one artifact store builds each tiny model once per session) name built-in algorithms only,
    and every skill preset has a tiny model."""
    from algorithms.skills.config import PRESETS

    assert set(SMALL_CONFIGS) <= set(BUILTINS)
    assert set(TINY_SKILL_MODELS) == set(PRESETS)
    assert SMALL_CONFIGS["sac"] == {**SMALL_SAC, "learning_starts": 100}


# ---- bad input exits 2 ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sca"], "unknown algorithm 'sca'; did you mean 'sac'"),
        (["sac", "--task", "gym/Pendulm-v1"], "did you mean 'gym/Pendulum-v1'"),
        (["spirl", "--preset", "spirl_open_lop"], "did you mean 'spirl_open_loop'"),
        (["sac", "--preset", "spirl"], "'sac' takes no skill model"),
        (["sac", "--set", "batch_sise=64"], "did you mean batch_size"),
        (["sac", "--budget", "0"], "--budget"),
    ],
)
def test_bad_input_exits_2_with_close_names(args, message, tmp_path, capsys):
    assert main(["check", *args, "--scratch", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


# ---- the state diff ---------------------------------------------------------------------


def test_first_difference_names_the_first_differing_key():
    saved = {"net": {"w": torch.ones(2, 3)}, "opt": {"state": {0: {"step": torch.tensor(3.0)}}}}
    same = {"net": {"w": torch.ones(2, 3)}, "opt": {"state": {0: {"step": torch.tensor(3.0)}}}}
    assert first_difference(saved, same) is None
    other = {"net": {"w": torch.ones(2, 3)}, "opt": {"state": {0: {"step": torch.tensor(0.0)}}}}
    found = str(first_difference(saved, other))
    assert found.startswith("state['opt']['state'][0]['step']: values")
    changed = torch.ones(2, 3)
    changed[1, 2] = 5
    found = str(first_difference({"w": torch.ones(2, 3)}, {"w": changed}))
    assert "first at index (1, 2)" in str(found)
    assert (
        first_difference({"a": 1}, {"b": 1}) == "state: keys only saved ['a'], only restored ['b']"
    )
    rng = np.random.default_rng(0).bit_generator.state
    assert first_difference({"rng": rng}, {"rng": np.random.default_rng(1).bit_generator.state})
    assert first_difference([np.nan, (1, 2)], (np.nan, [1, 2])) is None
    assert "dtype" in str(first_difference(np.zeros(2), np.zeros(2, np.float32)))


# ---- broken toys fail the checks they break ---------------------------------------------


class ToyConfig(AlgorithmConfig):
    lr: float = 0.05
    """Adam learning rate of the linear policy."""


class LinearToy(Algorithm):
    """A linear policy trained by Adam on one loss per episode, exploring with numpy noise: it
    keeps the contract (a subclass breaks one promise)."""

    config_class = ToyConfig

    def __init__(self, config, observation_space, action_space, seed, device, skills=None):
        super().__init__(config, observation_space, action_space, seed, device)
        generator = torch.Generator().manual_seed(self.seed_used(seed))
        shape = (action_space.shape[0], observation_space.shape[0])
        self.weight = torch.nn.Parameter(torch.randn(shape, generator=generator) * 0.1)
        self.optimizer = torch.optim.Adam([self.weight], lr=config.lr)
        self.rng = np.random.default_rng(self.seed_used(seed))

    def seed_used(self, seed: int) -> int:
        return seed

    def _act(self, weight: torch.Tensor, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            action = torch.tanh(weight @ torch.as_tensor(obs, dtype=torch.float32)).numpy()
        high = self.action_space.high
        return (action * high).astype(np.float32)

    def train(self, ctx: TrainContext) -> None:
        while not self.finished(ctx):
            obs, _ = ctx.env.reset()
            observations, done = [], False
            while not done and not self.finished(ctx):
                noise = self.rng.normal(size=self.action_space.shape).astype(np.float32)
                action = np.clip(self._act(self.weight, obs) + noise, -2.0, 2.0)
                observations.append(obs)
                obs, _, terminated, truncated, _ = ctx.env.step(action)
                done = terminated or truncated
            batch = torch.as_tensor(np.array(observations), dtype=torch.float32)
            loss = (torch.tanh(batch @ self.weight.T) ** 2).mean()
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            ctx.log({"loss": float(loss.detach())})

    def finished(self, ctx: TrainContext) -> bool:
        return ctx.done

    def eval_policy(self) -> Policy:
        weight = self.weight.detach().clone()
        return FunctionPolicy(lambda obs: self._act(weight, obs))

    def state_dict(self) -> dict[str, Any]:
        return {
            "weight": self.weight.detach(),
            "optimizer": self.optimizer.state_dict(),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        with torch.no_grad():
            self.weight.copy_(state["weight"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]


class IgnoresItsSeed(LinearToy):
    """Seeds its weights and noise with 0 whatever its seed."""

    def seed_used(self, seed: int) -> int:
        return 0


class ForgetsOnResume(LinearToy):
    """Restores its weights but neither its optimiser nor its RNG stream."""

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        with torch.no_grad():
            self.weight.copy_(state["weight"])


class OvershootsItsBudget(LinearToy):
    """Trains for a whole episode more than the budget allows."""

    def finished(self, ctx: TrainContext) -> bool:
        return ctx.steps >= ctx.budget + 200


class NeverReturns(LinearToy):
    """Keeps starting episodes once the budget is spent."""

    def train(self, ctx: TrainContext) -> None:
        super().train(ctx)
        while True:
            ctx.env.reset()


TOYS = {
    "check_toy_ok": LinearToy,
    "check_toy_ignores_seed": IgnoresItsSeed,
    "check_toy_forgets": ForgetsOnResume,
    "check_toy_overshoots": OvershootsItsBudget,
    "check_toy_never_returns": NeverReturns,
}
for _name, _cls in TOYS.items():  # this module is imported again by the check's fresh process
    if _name not in ALGORITHMS:
        register_algorithm(_name)(_cls)


def test_a_toy_that_keeps_the_contract_passes(tmp_path, artifacts, fresh):
    assert not failed(run_check("check_toy_ok", tmp_path, artifacts, fresh))


def test_a_toy_that_ignores_its_seed_fails_the_other_seed_check(tmp_path, artifacts, fresh):
    broken = failed(run_check("check_toy_ignores_seed", tmp_path, artifacts, fresh))
    assert list(broken) == ["seeding/other-seed"]
    [problem] = broken["seeding/other-seed"]
    assert "the same for seeds 0 and 1" in problem


def test_a_toy_that_forgets_its_optimiser_and_rng_fails_the_state_and_resume_checks(
    tmp_path, artifacts, fresh
):
    broken = failed(run_check("check_toy_forgets", tmp_path, artifacts, fresh))
    assert list(broken) == ["resume/stopped", "state/round-trip", "resume/killed"]
    [state] = broken["state/round-trip"]
    assert state.startswith("state['optimizer']['state']: keys only saved [0]")
    assert any("episodes.csv row" in p for p in broken["resume/stopped"])
    assert any("episodes.csv row" in p for p in broken["resume/killed"])


def test_a_toy_that_overshoots_its_budget_fails_with_the_reason(tmp_path, artifacts, fresh):
    broken = failed(run_check("check_toy_overshoots", tmp_path, artifacts, fresh))
    assert "BudgetExhausted" in broken["budget/exact"][0]
    assert set(broken) == {
        "budget/exact",
        "seeding/same-seed",
        "seeding/other-seed",
        "resume/stopped",
        "state/round-trip",
        "resume/killed",
    }


def test_the_command_lists_the_failures_and_exits_1(tmp_path, capsys):
    command = ["check", "check_toy_overshoots", "--scratch", str(tmp_path)]
    assert main(command) == 1
    out = capsys.readouterr().out
    assert out.startswith("check check_toy_overshoots on gym/Pendulum-v1: 400 env steps")
    assert "  passed  config/documented: every config field has a description" in out
    assert "  FAILED  budget/exact: training stops at exactly 400 env steps" in out
    assert "BudgetExhausted: the budget of 400 env steps is spent" in out
    assert out.splitlines()[-1].startswith("6 of 10 checks failed")


def test_a_toy_that_never_returns_is_stopped_at_the_time_limit(tmp_path, artifacts, fresh):
    results = run_check("check_toy_never_returns", tmp_path, artifacts, fresh, timeout_s=5)
    [problem] = failed(results)["budget/exact"]
    assert "RunTimeout: the run took longer than 5 s" in problem
