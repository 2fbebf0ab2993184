# Does SPiRL's α run away on MetaWorld because of the reward's scale? In metaworld-short SPiRL's
# α and critics ran away on 4 of its 15 cells (assembly seed 0, stick-pull seed 1, shelf-place
# seeds 0 and 2: docs/findings/metaworld-short.md). SPiRL's reference scales the HL reward by
# `reward_scale` (1 in its configs); its own tasks reward 1 per subtask, MetaWorld up to 10 per
# env step (100 per skill). This suite runs SPiRL on those three tasks as metaworld-short does
# (the same skill model, budget and evaluations), at reward scale 1 (the base, rerun here so both
# arms share one commit and one machine's kernels) and 0.1.
# 3 tasks x 3 seeds x 2 = 18 cells of ~15-22 min on an idle core (metaworld-short's SPiRL cells):
# ~5.5 CPU-h. The skill model is metaworld-short's (results/skills/ holds its copy), so a launch
# builds nothing.
name: spirl-reward-scale
description: SPiRL on three MetaWorld tasks at HL reward scale 1 and 0.1 (does the scale make its alpha run away?), 3 seeds x 300k env steps.
tasks:
  - metaworld/assembly-v3
  - metaworld/stick-pull-v3
  - metaworld/shelf-place-v3
algorithms:
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 10000, epoch_cycles: 1, min_iterations: 56000}}
seeds: 3
budget: 300000
eval:
  interval: 30000
  episodes: 10
variants:
  - {name: reward_x0.1, overrides: {reward_scale: 0.1}}
include_base: true
