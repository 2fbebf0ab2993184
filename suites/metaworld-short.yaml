# The short MetaWorld comparison: every algorithm of metaworld.yaml on its five tasks, 3 seeds,
# 100,000 env steps per run (a tenth of the full suite's budget: early learning, not final
# performance), on a 10,000-episode dataset of the metaworld family (the full suite: 40,000) and
# SPiRL's skill model at one pass per epoch (`epoch_cycles: 1`, as the short manipulation suite).
# ESTIMATE (`python -m benchmark run suites/metaworld-short.yaml --dry-run --workers 2`, idle 2-core
# machine): see docs/long-horizon.md.
name: metaworld-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on MetaWorld's hard tasks, 3 seeds x 100k env steps.
tasks:
  - metaworld/assembly-v3
  - metaworld/disassemble-v3
  - metaworld/pick-place-wall-v3
  - metaworld/stick-pull-v3
  - metaworld/shelf-place-v3
algorithms:
  dsr: &metaworld_skills
    skills: {preset: reskill, overrides: {dataset_episodes: 10000}}
  reskill: *metaworld_skills
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 10000, epoch_cycles: 1}}
  direct_refinement: *metaworld_skills
  no_refinement: *metaworld_skills
  sac: {}
seeds: 3
budget: 100000
eval:
  interval: 10000
  episodes: 10
