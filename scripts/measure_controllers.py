"""Success rates of ReSkill's scripted controllers on their data-collection tasks, with and without
noise.

    python scripts/measure_controllers.py [--episodes 200] [--seed 0]

"Solved" is reported two ways: the controller's own success test fired before the horizon (what
ends a data-collection episode), and the task's success condition (`info["success"]`) held at some
step. Episode i uses the same per-episode seeding as the dataset collector
(`benchmark.datasets.collection.episode_rng(seed, i)`); the blocks-family row runs the collector's
own episodes (`collect.run_episode`), whose controller is drawn per episode.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from benchmark.datasets.collection import episode_rng
from benchmark.tasks.reskill import controllers as ctl
from benchmark.tasks.reskill.collect import run_episode
from benchmark.tasks.reskill.envs import HookEnv, PlaceMultiGoalEnv


def measure(env, controller, episodes: int, seed: int, noise: bool) -> dict[str, float]:
    ctrl_ok = task_ok = 0
    for i in range(episodes):
        rng = episode_rng(seed, i)
        env_seed = int(rng.integers(2**31 - 1))
        added = ctl.action_noise(rng, env.horizon) if noise else np.zeros((env.horizon, 4))
        obs, _ = env.reset(seed=env_seed)
        done = hit = False
        for t in range(env.horizon):
            action, done = controller(obs)
            obs, _, _, _, info = env.step(action + added[t])
            hit = hit or bool(info["success"])
            if done:
                break
        ctrl_ok += done
        task_ok += hit
    return {
        "controller_success": ctrl_ok / episodes,
        "task_success": task_ok / episodes,
        "episodes": episodes,
        "seed": seed,
        "noise": noise,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    place, hook_env = PlaceMultiGoalEnv(), HookEnv()
    rows = []
    for noise in (False, True):
        for name, env in (("pick_and_place", place), ("push", place), ("hook", hook_env)):
            row = measure(env, ctl.CONTROLLERS[name], args.episodes, args.seed, noise)
            rows.append({"controller": name, **row})
            print(json.dumps(rows[-1]), flush=True)
        # the blocks family as the collector runs it: per episode, pick-and-place or push at random
        eps = [run_episode(place, "blocks", args.seed, i, noise) for i in range(args.episodes)]
        n_push = sum(ep.controller == 1 for ep in eps)
        row = {
            "controller": "blocks family (collector)",
            "controller_success": sum(ep.success for ep in eps) / args.episodes,
            "push_episodes": n_push,
            "episodes": args.episodes,
            "seed": args.seed,
            "noise": noise,
        }
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
