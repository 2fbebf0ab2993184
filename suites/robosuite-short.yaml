# The short robosuite comparison: every algorithm of robosuite.yaml on the two tasks whose scenes
# the data family's table covers (Lift, Stack), 3 seeds, 60,000 env steps per run (120 training
# episodes), on a 2,000-episode dataset of the robosuite family (the full suite: 40,000) and
# SPiRL's skill model at one pass per epoch (`epoch_cycles: 1`, as the other short suites).
# What the budget means: the first update of DSR, ReSkill and the two ablations comes after their
# first PPO epoch of acting (3,000 skills of 10 steps: 30,000 env steps), SPiRL's after its
# 5,000-skill warm-up (50,000), SAC's after 5,000 steps; so 60k gives the PPO methods one
# update epoch and SPiRL 10k steps of updates: early learning at most. (Until 2026-12-18 this
# suite had 20,000 steps, which left every method but SAC untrained; `run` now warns of that.)
# robosuite steps at ~100/s on one core, and a 10-episode evaluation is 5,000 of them, so
# evaluations come every 30k steps (at 0, 30k and 60k): report it with `--last-k 1`, so that the
# final score is the last evaluation, not the mean of all three.
# ESTIMATE (`python -m benchmark run suites/robosuite-short.yaml --dry-run --workers 2`): see
# docs/long-horizon.md.
name: robosuite-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on robosuite's Lift and Stack, 3 seeds x 60k env steps.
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
budget: 60000
eval:
  interval: 30000
  episodes: 10
