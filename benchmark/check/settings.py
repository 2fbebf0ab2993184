"""What the check runs: its exit codes, its tasks, the small configs of the built-in algorithms
and the tiny skill models (the one place the check knows any algorithm), its time limit."""

from __future__ import annotations

from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

SKILL_TASK = "reskill/place_multigoal"
"""The task a skill-based algorithm is checked on (its data family builds a tiny model fast)."""
FLAT_TASK = "gym/Pendulum-v1"
"""The task any other algorithm is checked on."""

_TINY_HIERARCHICAL = {
    "hl_steps_per_epoch": 6,
    "hidden_sizes": [16, 16],
    "train_pi_iters": 5,
    "train_v_iters": 5,
}
SMALL_CONFIGS: dict[str, dict[str, Any]] = {
    # SAC: updates from step 100 on, small networks and batches
    "sac": {"learning_starts": 100, "batch_size": 32, "hidden_sizes": [32, 32], "log_interval": 50},
    # SPiRL: 3 warm-up skills, small critics and batches, a diagnostic every 2 skills
    "spirl": {
        "warmup_hl_steps": 3,
        "batch_size": 16,
        "critic_hidden_sizes": [32, 32],
        "log_interval": 2,
    },
    # the on-policy hierarchical family: a 6-skill epoch, small networks, few PPO iterations
    **{
        name: dict(_TINY_HIERARCHICAL)
        for name in (
            "reskill",
            "dsr",
            "direct_refinement",
            "direct_refinement_decoder",
            "no_refinement",
        )
    },
}
"""The one place the check knows any algorithm: config values that make a built-in algorithm's
check take seconds (its updates start early and are small). A plugin is checked with its
defaults, or with `--set`."""

_TINY_SKILL_DATA = {
    "dataset_episodes": 12,
    "epochs": 1,
    "batch_size": 16,
    "validation_segments": 50,
    "encoder_hidden": 32,
    "decoder_hidden": [32, 32],
}
TINY_SKILL_MODELS: dict[str, dict[str, Any]] = {
    "reskill": {**_TINY_SKILL_DATA, "flow_hidden": 32},
    "spirl": {**_TINY_SKILL_DATA, "prior_hidden": 32, "prior_layers": 2},
    "spirl_open_loop": {
        **_TINY_SKILL_DATA,
        "decoder_hidden": [32],
        "prior_hidden": 32,
        "prior_layers": 2,
    },
}
"""Skill-model overrides per skill preset (`algorithms.skills.config.PRESETS`) that build in
seconds: 12 demonstrations, one epoch, small networks. The tests use the same values, so that
their session's artifact store builds each model once."""

RUN_TIMEOUT_S = 600.0
"""A run of the check that takes longer is stopped as failed (an algorithm that never stops)."""
