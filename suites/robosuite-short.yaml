# The short robosuite comparison: every algorithm of robosuite.yaml on the two tasks whose scenes
# the data family's table covers (Lift, Stack), 3 seeds, 20,000 env steps per run (40 training
# episodes of Lift: the pipeline once, early learning at most), on a 2,000-episode dataset of the
# robosuite family (the full suite: 40,000) and SPiRL's skill model at one pass per epoch
# (`epoch_cycles: 1`, as the other short suites). robosuite steps at ~90-200/s on one core, and a
# 10-episode evaluation is 5,000 of them, which is what sets this size.
# ESTIMATE (`python -m benchmark run suites/robosuite-short.yaml --dry-run --workers 2`): ~2.4 h on
# an idle 2-core machine (that of 2026-12-18, commit fd311c8; ~3.9 h on the slower one of
# docs/performance.md), 32 min of it the dataset (collected by both workers) and the two skill
# models. Its published run and report: docs/findings/robosuite-short.md.
name: robosuite-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on robosuite's Lift and Stack, 3 seeds x 20k env steps.
tasks:
  - robosuite/Lift
  - robosuite/Stack
algorithms:
  dsr: &robosuite_skills
    skills: {preset: reskill, overrides: {dataset_episodes: 2000}}
  reskill: *robosuite_skills
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 2000, epoch_cycles: 1}}
  direct_refinement: *robosuite_skills
  no_refinement: *robosuite_skills
  sac: {}
seeds: 3
budget: 20000
eval:
  interval: 10000
  episodes: 10
