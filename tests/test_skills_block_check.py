"""The closed-loop replay of `scripts/skills_block_check.py`: which skill acts at which step."""

from __future__ import annotations

import numpy as np
import torch

from tests.helpers import load_script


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
