# The short MetaWorld comparison: every algorithm of metaworld.yaml on its five tasks, 3 seeds,
# 300,000 env steps per run (ten PPO epochs of 3,000 skills for DSR, ReSkill and the ablations;
# 25,000 high-level updates for SPiRL after its warm-up; early learning, not final performance),
# on a 10,000-episode dataset of the metaworld family (the full suite: 40,000). Both skill models
# train at least 56,000 minibatches (`min_iterations`: as many as the block models on 40,000
# episodes), so the smaller dataset is not also a shorter training.
# ESTIMATE (`python -m benchmark run suites/metaworld-short.yaml --dry-run --workers 2`, idle 2-core
# machine): see docs/long-horizon.md.
name: metaworld-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on MetaWorld's hard tasks, 3 seeds x 300k env steps.
tasks:
  - metaworld/assembly-v3
  - metaworld/disassemble-v3
  # no skill method sees a reward here at step 0: NoRefinement's and SPiRL's untrained policies
  # score 0.0 in all of 20 episodes (docs/long-horizon.md, the step-0 table)
  - metaworld/pick-place-wall-v3
  - metaworld/stick-pull-v3
  # at step 0 only NoRefinement's prior-sampled skills see a reward (one of 20 episodes)
  - metaworld/shelf-place-v3
algorithms:
  dsr: &metaworld_skills
    skills: {preset: reskill, overrides: {dataset_episodes: 10000, min_iterations: 56000}}
  reskill: *metaworld_skills
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 10000, epoch_cycles: 1, min_iterations: 56000}}
  direct_refinement: *metaworld_skills
  no_refinement: *metaworld_skills
  sac: {}
seeds: 3
budget: 300000
eval:
  interval: 30000
  episodes: 10
