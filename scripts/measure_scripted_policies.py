"""Success rates of the scripted policies of the robosuite and MetaWorld tasks, without noise.

    python scripts/measure_scripted_policies.py robosuite [--episodes 100] [--out FILE.json]
    python scripts/measure_scripted_policies.py metaworld [--episodes 10] [--tasks a-v3 b-v3 ...]

robosuite: the project's controllers (`benchmark.tasks.robosuite.controllers`) on their tasks;
MetaWorld: MetaWorld's own expert policies (`metaworld.policies`) on their own tasks (every MT1 task
by default). Episode i is `reset(seed=i)`; an episode counts as solved if the task's
`info["success"]` held at some step before the horizon (the episode stops when the robosuite
controller says it is done, or at MetaWorld's first success). Prints one JSON row per task.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.tasks import get_task

Policy = Callable[[np.ndarray], tuple[np.ndarray, bool]]


def success_rate(task: str, policy: Policy, episodes: int) -> dict[str, Any]:
    """Run `episodes` seeded episodes of `policy` on `task` and count the solved ones."""
    spec = get_task(task)
    env = spec.make_env()
    solved, steps, start = 0, 0, time.perf_counter()
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        for _ in range(spec.horizon):
            action, done = policy(obs)
            obs, _, _, truncated, info = env.step(np.asarray(action, dtype=np.float32))
            steps += 1
            if info["success"]:
                solved += 1
                break
            if done or truncated:
                break
    return {
        "task": task,
        "episodes": episodes,
        "success_rate": solved / episodes,
        "mean_steps": steps / episodes,
        "seconds": round(time.perf_counter() - start, 1),
    }


def metaworld_policy(task: str) -> Policy:
    """MetaWorld's expert for `task` as a policy that never says it is done."""
    from benchmark.tasks.metaworld_tasks import expert_policy

    expert = expert_policy(task)
    return lambda obs: (expert.get_action(obs), False)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("family", choices=["robosuite", "metaworld"])
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--tasks", nargs="*", default=None, help="task names without the family")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    jobs: list[tuple[str, Policy]]
    if args.family == "robosuite":
        from benchmark.tasks.robosuite.controllers import CONTROLLERS

        names = args.tasks or list(CONTROLLERS)
        jobs = [(f"robosuite/{name}", CONTROLLERS[name]) for name in names]
        episodes = args.episodes or 100
    else:
        from benchmark.tasks.metaworld_tasks import metaworld_task_names

        names = args.tasks or metaworld_task_names()
        jobs = [(f"metaworld/{name}", metaworld_policy(name)) for name in names]
        episodes = args.episodes or 10
    rows = []
    for task, policy in jobs:
        rows.append(success_rate(task, policy, episodes))
        print(json.dumps(rows[-1]), flush=True)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
