"""Skill model on a data family's dataset: held-out reconstruction, prior NLL, closed-loop replay.

    python scripts/skills_block_check.py --episodes 4000 --workers 2 --set validation_segments=2000
    python scripts/skills_block_check.py --family metaworld --episodes 10000 --workers 2
    # the earlier model that met the 70% replay target (docs/findings/skills-block-data.md):
    python scripts/skills_block_check.py --episodes 40000 --preset spirl \
        --set validation_segments=2000 --set lr_schedule=cosine --set beta=0.001

Any family that can put an env back at a demonstration's start (`DataFamily.replay_start`) works;
the default is ReSkill's block family, whose env below is PlaceMultiGoal (MetaWorld's: each
demonstration's own source task).

1. Builds (or finds) the family's dataset (with its action noise) and the skill model of the
   preset (default reskill) in the artifact store, and reads the held-out metrics of its last
   epoch (reconstruction MSE per action entry, prior NLL in nats per segment).
2. Collects a separate noise-free block dataset (another seed, so held out from training) and
   keeps its successful demonstrations.
3. Replays each one in the data-collection env (PlaceMultiGoal) from the demonstration's own
   start state (the reset seed the collector drew for it): for k = 0, 1, ..., the demonstration's
   H-step window starting at k·H (the last window is the final H steps) is encoded to its
   posterior mean z, and the closed-loop decoder acts with it from the env's actual states, from
   the window's start to the next window's (so the last skill starts where its window does, and
   the one before it is cut short). A replay succeeds if `info["success"]` holds at any step
   within the demonstration's length. The demonstrations stop where their controller reported
   success, so their windows often end before the env's 50-step limit; a second count lets the
   last skill go on to that limit ("last skill held"). The demonstrations'
   own actions are replayed too, as a check that the env reproduces them, and so are the decoded
   actions computed on the demonstration's own states (teacher forcing) executed open loop: the
   gap between that and the closed-loop rate is what feeding the decoder its own states costs.

4. Where the model has BatchNorm layers, checks that its saved statistics are sound: the
   held-out MSE of the saved model against the same weights with their statistics re-estimated
   over two other draws of training windows (`recompute_batch_norm_statistics`, seeds + 1 and
   + 2), and the epochs of the curve's second half whose held-out MSE is over twice that half's
   median (spikes: the running averages moved by an outlying minibatch; docs/fidelity.md).

Prints a JSON report (and writes it with --out).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from algorithms.skills.config import preset_names, resolve_skill_config
from algorithms.skills.model import SkillModel
from algorithms.skills.training import (
    batch_norms,
    evaluate,
    recompute_batch_norm_statistics,
    split_segments,
)
from benchmark.artifacts.cli import parse_overrides
from benchmark.artifacts.datasets import dataset_artifact
from benchmark.artifacts.skill_curves import read_curves
from benchmark.artifacts.skill_training import open_segments
from benchmark.artifacts.skills import skill_artifact
from benchmark.artifacts.store import ArtifactStore
from benchmark.datasets.families import get_data_family
from benchmark.datasets.format import read_dataset


def encode_windows(
    model: SkillModel, states: np.ndarray, actions: np.ndarray
) -> tuple[list[int], np.ndarray, torch.Tensor]:
    """A demonstration's H-step windows starting at k·H (the last one is the final H steps):
    their starts, their states (windows, H, obs_dim) and their posterior means z."""
    horizon, length = model.horizon, len(actions)
    starts = [min(k * horizon, length - horizon) for k in range(math.ceil(length / horizon))]
    segments = np.stack([states[s : s + horizon] for s in starts])
    with torch.no_grad():
        z, _ = model.encode(segments, np.stack([actions[s : s + horizon] for s in starts]))
    return starts, segments, z


def replay(
    model: SkillModel,
    env: Any,
    obs0: np.ndarray,
    starts: list[int],
    z: torch.Tensor,
    horizon: int | None = None,
) -> tuple[bool, bool]:
    """Whether the skills z decoded closed loop succeed, (within their windows, by the env's time
    limit): skill k acts from its window's start `starts[k]` until the next window's (the last
    window is the demonstration's final H steps, so it can start before the one ahead of it
    ends: that one is cut short, as `teacher_forced` does), then the last one goes on until the
    limit (the demonstration stopped where its controller reported success, so its windows can
    end well before it). The env is reset already (obs0 is the reset observation); `horizon` is
    its time limit (default `env.horizon`)."""
    limit = int(env.horizon if horizon is None else horizon)
    obs, success, within_windows = obs0, False, False
    windows_end = min(starts[-1] + model.horizon, limit)
    k = 0
    for t in range(limit):
        while k + 1 < len(starts) and starts[k + 1] <= t:
            k += 1
        with torch.no_grad():
            action = model.decode(torch.as_tensor(obs)[None], z[k : k + 1])[0].numpy()
        obs, _, _, _, info = env.step(action)
        success |= bool(info["success"])
        if t + 1 == windows_end:
            within_windows = success
    return within_windows, success


def teacher_forced(
    model: SkillModel, starts: list[int], segments: np.ndarray, z: torch.Tensor, length: int
) -> np.ndarray:
    """The decoder's actions on the demonstration's own states, window by window (a step in two
    windows takes the later one's): `length` actions."""
    with torch.no_grad():
        decoded = model.decode_sequence(z, segments).numpy()
    out = np.zeros((length, decoded.shape[-1]), dtype=decoded.dtype)
    for k, s in enumerate(starts):
        out[s : s + model.horizon] = decoded[k]
    return out


def execute(env: Any, env_seed: int, actions: np.ndarray) -> bool:
    """Whether executing `actions` open loop from the reset of `env_seed` succeeds."""
    env.reset(seed=env_seed)
    success = False
    for action in actions:
        _, _, _, _, info = env.step(action)
        success |= bool(info["success"])
    return success


def batch_norm_report(
    path: Path, dataset: Path, curves: list[dict[str, float]]
) -> dict[str, Any] | None:
    """The saved BatchNorm statistics against re-estimated ones, and the curve's spikes.

    Args:
        path: the skill artifact.
        dataset: the dataset it was trained on.
        curves: its per-epoch rows (`read_curves`).

    Returns:
        None for a model without BatchNorm; else the held-out MSE of the saved model and of its
        weights with statistics recomputed over the windows of seeds + 1 and + 2, and the
        second half's spike epochs (held-out MSE over twice that half's median).
    """
    model = SkillModel.load(path)
    if not batch_norms(model):
        return None
    config = model.config
    data = open_segments(dataset)
    split = split_segments(data, config)
    report: dict[str, Any] = {
        "saved": evaluate(model, data, split.val_starts, config.seed + 1)["recon_mse"]
    }
    for shift in (1, 2):
        model = SkillModel.load(path)
        other = config.model_copy(update={"seed": config.seed + shift})
        recompute_batch_norm_statistics(
            model, data, split.train_episodes, split.train_starts, other
        )
        metrics = evaluate(model, data, split.val_starts, config.seed + 1)
        report[f"recomputed_seed_plus_{shift}"] = metrics["recon_mse"]
    half = curves[len(curves) // 2 :]
    median = float(np.median([row["val_recon_mse"] for row in half]))
    report["second_half_median"] = median
    report["spike_epochs"] = [
        int(row["epoch"]) for row in half if row["val_recon_mse"] > 2 * median
    ]
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", default="blocks", help="the data family (default blocks)")
    parser.add_argument("--episodes", type=int, default=4000, help="training dataset episodes")
    parser.add_argument("--seed", type=int, default=0, help="training dataset seed")
    parser.add_argument("--preset", default="reskill", choices=preset_names())
    parser.add_argument("--set", dest="set_values", action="append", default=[], metavar="K=V")
    parser.add_argument("--demo-episodes", type=int, default=200, help="noise-free episodes")
    parser.add_argument("--demo-seed", type=int, default=1000, help="noise-free dataset seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2, help="torch threads for training")
    parser.add_argument("--root", default="artifacts")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    overrides = {
        "dataset_episodes": args.episodes,
        "dataset_seed": args.seed,
        **parse_overrides(args.set_values),
    }
    config = resolve_skill_config(args.preset, overrides)
    store = ArtifactStore(args.root)
    started = time.perf_counter()
    family = get_data_family(args.family)
    if family.replay_start is None:
        parser.error(f"data family {args.family!r} cannot recreate a demonstration's start")
    path = skill_artifact(args.family, config, store, workers=args.workers)
    training_data = dataset_artifact(  # found: the skill build made it
        args.family, store, config.dataset_episodes, config.dataset_seed, workers=args.workers
    )
    build_s = time.perf_counter() - started
    summary = json.loads((path / "summary.json").read_text())
    curves = read_curves(path / "curves.csv")
    model = SkillModel.load(path)

    demos_dir = dataset_artifact(
        args.family, store, args.demo_episodes, args.demo_seed, workers=args.workers, noise=False
    )
    demos = read_dataset(demos_dir)
    decoded_ok = held_ok = recorded_ok = open_loop_ok = tried = 0
    names = list(demos.metadata["controllers"])
    by_controller = {name: {"demos": 0, "replay": 0, "last_skill_held": 0} for name in names}
    for (start, end), (index, controller, ok) in zip(
        demos.episode_bounds, demos.episode_info, strict=True
    ):
        if not ok:
            continue
        states, actions = demos.observations[start:end], demos.actions[start:end]
        env, env_seed, horizon = family.replay_start(args.demo_seed, int(index), int(controller))
        obs0, _ = env.reset(seed=env_seed)
        if not np.allclose(obs0, states[0], atol=1e-5):
            raise RuntimeError(f"demo {index}: the reset does not reproduce its start state")
        starts, segments, z = encode_windows(model, states, actions)
        decoded, held = replay(model, env, obs0, starts, z, horizon)
        recorded = execute(env, env_seed, actions)
        forced = teacher_forced(model, starts, segments, z, len(actions))
        open_loop = execute(env, env_seed, forced)
        decoded_ok += decoded
        held_ok += held
        counts = by_controller[names[int(controller)]]
        counts["demos"] += 1
        counts["replay"] += decoded
        counts["last_skill_held"] += held
        recorded_ok += recorded
        open_loop_ok += open_loop
        tried += 1

    report = {
        "family": args.family,
        "preset": args.preset,
        "overrides": overrides,
        "skill_artifact": str(path),
        "dataset": {
            "episodes": args.episodes,
            "seed": args.seed,
            "default_episodes": family.default_episodes,
            **summary["episodes"],
            "segments": summary["segments"],
        },
        "held_out": {
            "recon_mse": curves[-1]["val_recon_mse"],
            "prior_nll": curves[-1]["val_prior_nll"],
            "kl": curves[-1]["val_kl"],
            "first_epoch_recon_mse": curves[0]["val_recon_mse"],
            "first_epoch_prior_nll": curves[0]["val_prior_nll"],
            # the saved model's, when its BatchNorm statistics were re-estimated after training
            "after_batch_norm_recompute": summary.get("final_after_batch_norm_recompute"),
        },
        "epochs": len(curves),
        "iterations": summary["iterations"],
        "batch_norm": batch_norm_report(path, training_data, curves),
        "build_seconds_this_call": round(build_s, 1),
        "replay": {
            "demo_episodes": args.demo_episodes,
            "demo_seed": args.demo_seed,
            "successful_noise_free_demos": tried,
            "decoded_skill_successes": decoded_ok,
            "decoded_success_rate": decoded_ok / max(tried, 1),
            "decoded_last_skill_held_successes": held_ok,
            "decoded_last_skill_held_rate": held_ok / max(tried, 1),
            "by_controller": by_controller,
            "recorded_action_successes": recorded_ok,
            "teacher_forced_open_loop_successes": open_loop_ok,
        },
    }
    text = json.dumps(report, indent=1)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    for name, count in (("replay", decoded_ok), ("replay, last skill held", held_ok)):
        met = count >= 0.7 * tried
        print(f"{name}: {count}/{tried}, target 70% {'met' if met else 'NOT met'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
