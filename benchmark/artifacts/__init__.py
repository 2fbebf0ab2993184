"""Artifacts: what a launch builds once, by content hash, before its cells run (demonstration
datasets, skill models), where they are kept and how a results folder carries them.

| module | what it holds |
|---|---|
| `store` | the content-addressed store: `ArtifactStore`, manifests, `verify`, `copy_artifact` |
| `plan` | the artifacts a launch's cells need (`plan_artifacts`) and their one builder |
| `datasets` | the dataset stage: (data family, episodes, seed, noise) -> dataset artifact |
| `skills` | the skill-model stage: dataset artifact + `SkillConfig` -> skill-model artifact |
| `skill_training` | training a skill model into a folder, its checkpoint file |
| `skill_curves` | a skill model's training curves: curves.csv and curves.png |
| `carried` | the copies of its skill models a results folder carries |
| `cli` | the `dataset` and `skills` subcommands |

The hashes and atomic writes they use are `benchmark.files`; the data families and the dataset
file format are `benchmark.datasets`. This package imports nothing itself, so importing one of
its modules imports only what that module needs.
"""
