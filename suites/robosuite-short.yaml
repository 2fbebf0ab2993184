# The short robosuite comparison: every algorithm of robosuite.yaml on the three tasks whose scenes
# the data family's table covers best (Lift, Stack) or nearly (PickPlaceCan), 3 seeds, 30,000 env
# steps per run (60 training episodes of Lift: early learning only), on a 4,000-episode dataset of
# the robosuite family (the full suite: 40,000) and SPiRL's skill model at one pass per epoch
# (`epoch_cycles: 1`, as the other short suites). robosuite steps at ~150-200/s on one core, which
# is what sets this budget.
# ESTIMATE (`python -m benchmark run suites/robosuite-short.yaml --dry-run --workers 2`): see
# docs/long-horizon.md.
name: robosuite-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on robosuite's Lift, Stack and PickPlaceCan, 3 seeds x 30k env steps.
tasks:
  - robosuite/Lift
  - robosuite/Stack
  - robosuite/PickPlaceCan
algorithms:
  dsr: &robosuite_skills
    skills: {preset: reskill, overrides: {dataset_episodes: 4000}}
  reskill: *robosuite_skills
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 4000, epoch_cycles: 1}}
  direct_refinement: *robosuite_skills
  no_refinement: *robosuite_skills
  sac: {}
seeds: 3
budget: 30000
eval:
  interval: 5000
  episodes: 10
