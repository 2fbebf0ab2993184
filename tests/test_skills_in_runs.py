"""A run of an algorithm that needs skills gets the trained skill model of its task's data family,
built on demand into the artifact store (dataset, then skills) and reused by later runs."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from algorithms.base import AlgorithmConfig, TrainContext
from algorithms.registry import ALGORITHMS, register_algorithm
from algorithms.skills.config import SkillSelection
from algorithms.skills.model import SkillModel
from benchmark.__main__ import main
from benchmark.spec import SuiteError, validate_suite
from tests.helpers import RandomActingAlgorithm

TINY_SKILLS = {
    "dataset_episodes": 12,
    "epochs": 1,
    "batch_size": 16,
    "flow_hidden": 32,
    "validation_segments": 50,
}


class SkillUserConfig(AlgorithmConfig):
    skills: SkillSelection = Field(
        default_factory=lambda: SkillSelection(preset="reskill", overrides=TINY_SKILLS)
    )
    """The skill model to use (a tiny one: this is a wiring test)."""


if "test_skill_user" not in ALGORITHMS:

    @register_algorithm("test_skill_user")
    class SkillUser(RandomActingAlgorithm):
        """Acts at random once it has checked that the harness handed over a SkillModel."""

        config_class = SkillUserConfig
        needs_skills = True

        def train(self, ctx: TrainContext) -> None:
            assert isinstance(self.skills, SkillModel), "the harness must pass the skill model"
            super().train(ctx)


def suite(task: str = "reskill/place_multigoal") -> dict[str, Any]:
    return {
        "name": "skills-wiring",
        "tasks": [task],
        "algorithms": {"test_skill_user": {}},
        "seeds": [0],
        "budget": 100,
        "eval": {"interval": 100, "episodes": 1},
    }


def test_run_builds_and_reuses_the_skill_model(write_suite, tmp_path):
    artifacts = tmp_path / "artifacts"
    args = ["--artifacts", str(artifacts), "--workers", "1"]
    path = write_suite(suite())
    assert main(["run", str(path), "--results", str(tmp_path / "a"), *args]) == 0
    [skills] = [
        p for p in (artifacts / "skills").iterdir() if p.is_dir() and not p.name.startswith(".")
    ]
    assert (skills / "manifest.json").exists()
    before = skills.stat().st_mtime_ns
    other = write_suite({**suite(), "seeds": [1]}, "other.yaml")
    assert main(["run", str(other), "--results", str(tmp_path / "b"), *args]) == 0
    assert skills.stat().st_mtime_ns == before  # a cache hit, not a rebuild


def test_skill_algorithm_on_a_task_without_data_family_is_refused():
    try:
        validate_suite(suite("gym/Pendulum-v1"), "s.yaml")
    except SuiteError as error:
        [(path, message)] = error.problems
        assert path == "tasks[0]" and "no demonstration-data family" in message
    else:
        raise AssertionError("a skill-based algorithm on gym/Pendulum-v1 validated")
