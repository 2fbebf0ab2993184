"""The skill model shared by SPiRL, ReSkill, DSR and its variants: a skill VAE over H-step segments
and a skill prior p(z | s), trained offline from a demonstration dataset (`benchmark.skills`)."""

from algorithms.skills.config import (
    PRESETS,
    SkillConfig,
    SkillSelection,
    preset_names,
    resolve_skill_config,
)
from algorithms.skills.model import SkillModel
from algorithms.skills.priors import ConditionalRealNVP, GaussianMLPPrior, SkillPrior
from algorithms.skills.vae import SkillVAE

__all__ = [
    "PRESETS",
    "ConditionalRealNVP",
    "GaussianMLPPrior",
    "SkillConfig",
    "SkillModel",
    "SkillPrior",
    "SkillSelection",
    "SkillVAE",
    "preset_names",
    "resolve_skill_config",
]
