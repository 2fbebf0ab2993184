"""The built-in algorithms' registry entries, declared without importing their classes.

The registry imports this module (its `builtin_modules`) on its first look-up. Each entry gives
its name, where its class is ("module:Class", imported on the first use of `entry.cls`), its
torch-free config class (`algorithms.configs`), whether it needs a skill model, and the paper's
per-task defaults, preset and cost hint. Validating a suite reads only these, so it imports
neither torch nor any algorithm module; running a cell, a cost probe or `benchmark check` imports
the class.
"""

from __future__ import annotations

from typing import Any

from algorithms.configs import DSRConfig, ReSkillConfig, SACConfig, SPiRLConfig
from algorithms.registry import declare_algorithm


def _first_epoch_env_steps(config: Any) -> int:
    """The env steps of the first epoch, which acts without any update yet."""
    return int(config.hl_steps_per_epoch * config.skills.resolve().horizon)


COST_HINTS: dict[str, Any] = {
    "probe_overrides": {"hl_steps_per_epoch": 100},
    "probe_steps": 1000,
    "warmup_env_steps": _first_epoch_env_steps,
}
"""The registry's cost hints, the same for every algorithm on the on-policy hierarchical core
(`algorithms.hierarchical`; `declare_algorithm(..., **COST_HINTS)`): a cost probe takes epochs of
100 skills, so that an update falls within its 1,000 timed steps, and the first epoch runs at the
acting rate."""


declare_algorithm(
    "sac",
    "algorithms.sac:SAC",
    SACConfig,
    probe_overrides={"learning_starts": 200},
    probe_steps=150,
    warmup_env_steps=lambda config: config.learning_starts,
)


_BLOCK_TASKS = ("table_cleanup", "slippery_push", "pyramid_stack", "place_multigoal")

declare_algorithm(
    "spirl",
    "algorithms.spirl:SPiRL",
    SPiRLConfig,
    needs_skills=True,
    # SPiRL: δ = 5 for block stacking (the block family's tasks). The reference gives no δ for the
    # hook family, which keeps the field's default.
    task_defaults={f"reskill/{name}": {"target_divergence": 5.0} for name in _BLOCK_TASKS},
    probe_overrides={"warmup_hl_steps": 20},
    probe_steps=500,
    warmup_env_steps=lambda config: config.warmup_hl_steps * config.skills.resolve().horizon,
)


_PYRAMID = {"gate_c": 45_000.0, "gate_k": 1.25e-4, "hl_steps_per_epoch": 2000}

declare_algorithm(
    "reskill",
    "algorithms.reskill:ReSkill",
    ReSkillConfig,
    needs_skills=True,
    # ReSkill's per-task configs: PyramidStack's C, k and HL steps per epoch differ; TableCleanup,
    # SlipperyPush and ComplexHook use the class defaults (C 18000, k 1e-3, 3000 HL steps).
    task_defaults={"reskill/pyramid_stack": _PYRAMID},
    **COST_HINTS,
)


# DSR and its ablations: configurations of one class, registered by preset (not copies).
declare_algorithm("dsr", "algorithms.dsr:DSR", DSRConfig, needs_skills=True, **COST_HINTS)
declare_algorithm(
    "direct_refinement",
    "algorithms.dsr:DSR",
    DSRConfig,
    needs_skills=True,
    preset={"refinement": "direct"},
    summary="DirectRefinement (residual reading): DSR with the residual at weight 1 (no RND).",
    **COST_HINTS,
)
declare_algorithm(
    "direct_refinement_decoder",
    "algorithms.dsr:DSR",
    DSRConfig,
    needs_skills=True,
    preset={"refinement": "decoder"},
    summary=(
        "DirectRefinement (decoder reading): DSR fine-tuning a copy of the skill decoder as its "
        "low-level policy, no residual network, no RND."
    ),
    **COST_HINTS,
)
declare_algorithm(
    "no_refinement",
    "algorithms.dsr:DSR",
    DSRConfig,
    needs_skills=True,
    preset={"refinement": "none"},
    summary="NoRefinement: DSR with the frozen skills alone (no residual).",
    **COST_HINTS,
)
