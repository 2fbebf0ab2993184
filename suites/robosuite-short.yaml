# The short robosuite comparison: every algorithm of robosuite.yaml on the two tasks whose scenes
# the data family's table covers (Lift, Stack), 3 seeds, 300,000 env steps per run (600 training
# episodes), on a 2,000-episode dataset of the robosuite family (the full suite: 40,000). Both
# skill models train at least 56,000 minibatches (`min_iterations`: as many as the block models
# on 40,000 episodes), so the smaller dataset is not also a shorter training.
# What the budget means: DSR, ReSkill and the two ablations update after each PPO epoch of 3,000
# skills of 10 steps (30,000 env steps), so 300k gives them ten updates; SPiRL updates from the
# end of its 5,000-skill warm-up (50,000) on; SAC from step 5,000. (Until 2026-12-18 this suite
# had 20,000 steps, which left every method but SAC untrained, then 60,000: one PPO update;
# `run` warns of a budget that ends before an algorithm's first update.)
# Evaluations come every 30k env steps (at 0, 30k, ..., 300k), once per PPO epoch (episodes end by
# time only, so every epoch ends at a multiple of 30k), each after that epoch's update (the harness
# evaluates at the next env call since 007f888; metaworld-short's suite commit predates it). A
# 10-episode evaluation is 5,000 env steps, ~18 s at the ~280 steps/s of the fast step
# (docs/long-horizon.md, "Step rate"), so the 11 of them add ~8% to a cell.
# ESTIMATE (`python -m benchmark run suites/robosuite-short.yaml --dry-run --workers 2`): see
# docs/long-horizon.md.
name: robosuite-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on robosuite's Lift and Stack, 3 seeds x 300k env steps.
tasks:
  - robosuite/Lift
  - robosuite/Stack
algorithms:
  dsr: &robosuite_skills
    skills: {preset: reskill, overrides: {dataset_episodes: 2000, min_iterations: 56000}}
  reskill: *robosuite_skills
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 2000, epoch_cycles: 1, min_iterations: 56000}}
  direct_refinement: *robosuite_skills
  no_refinement: *robosuite_skills
  sac: {}
seeds: 3
budget: 300000
eval:
  interval: 30000
  episodes: 10
