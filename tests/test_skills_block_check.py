"""The closed-loop replay of `scripts/skills_block_check.py`: which skill acts at which step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from algorithms.skills.config import resolve_skill_config
from tests.helpers import load_script
from tests.synthetic_datasets import write_synthetic_dataset


class _SkillIndexModel:
    """decode(obs, z) = z: the action says which skill produced it."""

    horizon = 10

    def decode(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return z.clone()


class _RecordingEnv:
    """Records the actions; succeeds at step `success_at` (1-based) and after."""

    horizon = 50

    def __init__(self, success_at: int) -> None:
        self.actions: list[float] = []
        self.success_at = success_at

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, bool]]:
        self.actions.append(float(action[0]))
        return np.zeros(3), 0.0, False, False, {"success": len(self.actions) >= self.success_at}


def test_replay_starts_each_skill_at_its_window_and_holds_the_last() -> None:
    script = load_script("skills_block_check")
    # A 37-step demonstration: windows start at 0, 10, 20 and 27 (the final 10 steps).
    starts = [0, 10, 20, 27]
    z = torch.arange(4, dtype=torch.float32)[:, None]
    env = _RecordingEnv(success_at=37)
    within, held = script.replay(_SkillIndexModel(), env, np.zeros(3), starts, z)
    expected = [0] * 10 + [1] * 10 + [2] * 7 + [3] * (50 - 27)
    assert env.actions == expected
    assert within and held

    # Success one step after the demonstration's length: not within its windows, but held.
    late = _RecordingEnv(success_at=38)
    within, held = script.replay(_SkillIndexModel(), late, np.zeros(3), starts, z)
    assert not within and held


def test_batch_norm_report_compares_saved_and_recomputed_statistics_and_finds_spikes(
    tmp_path: Path,
) -> None:
    """The BatchNorm check reads the saved model's held-out MSE, that of its weights with
    statistics re-estimated over two other draws of windows, and the curve's spike epochs; a
    model without BatchNorm has no such check."""
    from benchmark.artifacts.skill_training import train_skill_model

    script = load_script("skills_block_check")
    write_synthetic_dataset(tmp_path / "data", episodes=60)
    small = {"epochs": 4, "epoch_cycles": 1, "batch_size": 16}
    config = resolve_skill_config("spirl", small)
    train_skill_model(tmp_path / "data", config, tmp_path / "spirl", progress=False)
    # a curve whose second half (epochs 5-8) is at 0.03 but for a spike at its last epoch
    mse = [0.5, 0.2, 0.1, 0.07, 0.03, 0.031, 0.029, 0.13]
    curves = [{"epoch": e + 1.0, "val_recon_mse": v} for e, v in enumerate(mse)]

    report = script.batch_norm_report(tmp_path / "spirl", tmp_path / "data", curves)
    assert report is not None
    values = [report[k] for k in ("saved", "recomputed_seed_plus_1", "recomputed_seed_plus_2")]
    assert all(np.isfinite(v) and v > 0 for v in values)
    assert report["recomputed_seed_plus_1"] != report["recomputed_seed_plus_2"]
    assert report["spike_epochs"] == [8]

    no_bn = resolve_skill_config("spirl", {**small, "batch_norm": False, "prior_batch_norm": False})
    train_skill_model(tmp_path / "data", no_bn, tmp_path / "reskill", progress=False)
    assert script.batch_norm_report(tmp_path / "reskill", tmp_path / "data", curves) is None
