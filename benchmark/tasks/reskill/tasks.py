"""The ReSkill tasks as registered `TaskSpec`s (`reskill/<task>`)."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym

from benchmark.tasks import Reference, Score, TaskSpec, register_task
from benchmark.tasks.reskill import envs

VERSION = "1"
"""The version of every ReSkill task unless its spec gives its own (the data-collection tasks'
version enters the dataset keys)."""
_SOURCE = "reward bound × horizon (the reward is paid every step its condition holds)"
_RESKILL = "ReSkill (Rana et al., CoRL 2022)"
RESKILL_WORKERS = 15
"""ReSkill trains with 15 MPI workers, each with its own env (as `algorithms.reskill`'s
`gate_workers`); its learning curves show one worker's training episodes against its own steps."""


def _factory(cls: type[envs.FetchEnv]) -> Callable[[], gym.Env]:
    def make_env() -> gym.Env:
        return cls()

    make_env.__name__ = f"make_{cls.__name__}"
    return make_env


def _spec(
    name: str,
    cls: type[envs.FetchEnv],
    family: str,
    score: Score,
    references: tuple[Reference, ...] = (),
    version: str = VERSION,
) -> TaskSpec:
    doc = (cls.__doc__ or "").strip()
    return TaskSpec(
        name=f"reskill/{name}",
        make_env=_factory(cls),
        horizon=cls.horizon,
        score=score,
        description=doc,
        data_family=family,
        references=references,
        version=version,
    )


TASK_CLASSES: dict[str, type[envs.FetchEnv]] = {
    "reskill/table_cleanup": envs.TableCleanupEnv,
    "reskill/slippery_push": envs.SlipperyPushEnv,
    "reskill/pyramid_stack": envs.PyramidStackEnv,
    "reskill/complex_hook": envs.ComplexHookEnv,
    "reskill/place_multigoal": envs.PlaceMultiGoalEnv,
    "reskill/hook": envs.HookEnv,
}
"""Every ReSkill task's env class (the last two are the data-collection tasks)."""

DATA_TASKS = {"blocks": "reskill/place_multigoal", "hook": "reskill/hook"}
"""The data-collection task of each demonstration family."""

register_task(
    _spec(
        "table_cleanup", envs.TableCleanupEnv, "blocks", Score("return", 0.0, 50.0, source=_SOURCE)
    )
)
register_task(
    _spec(
        "slippery_push", envs.SlipperyPushEnv, "blocks", Score("return", 0.0, 50.0, source=_SOURCE)
    )
)
register_task(
    _spec(
        "pyramid_stack",
        envs.PyramidStackEnv,
        "blocks",
        Score("return", 0.0, 50.0, source=_SOURCE),
        references=(
            Reference(
                f"{_RESKILL}, as reported by DSR (Fig. 6)",
                "reskill",
                "return",
                10.0,
                note="about 10 average return; whether DSR's figure shows training or "
                "evaluation episodes, and at which env steps, is not recorded here",
                measure="unspecified",
                read_from="figure",
            ),
            Reference(
                _RESKILL,
                "reskill",
                "return",
                15.0,
                note="'over 15' average return (a lower bound); ReSkill's curves are the "
                "training episodes of one of its 15 MPI workers; the env steps it was read at "
                "are not recorded here",
                measure="training",
                read_from="text",
                workers=RESKILL_WORKERS,
            ),
        ),
    )
)
register_task(
    _spec(
        "complex_hook",
        envs.ComplexHookEnv,
        "hook",
        Score("return", 0.0, 100.0, source=_SOURCE),
        # 2: the object keeps its settled orientation (yaw 0) as in the original; version 1 drew
        # a random yaw per episode (now `ComplexHookEnv(random_yaw=True)`, not registered)
        version="2",
    )
)
register_task(
    _spec(
        "place_multigoal",
        envs.PlaceMultiGoalEnv,
        "blocks",
        Score("return", 0.0, 50.0, source=_SOURCE),
    )
)
register_task(
    _spec(
        "hook",
        envs.HookEnv,
        "hook",
        Score(
            "return",
            -100.0,
            0.0,
            source="gym's sparse reward: -1 per step away from the goal, 0 at it; "
            "bounds -horizon and 0",
        ),
    )
)
