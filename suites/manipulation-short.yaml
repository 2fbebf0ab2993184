# The first published comparison (reports/manipulation-short/): every algorithm of
# manipulation.yaml on ReSkill's four tasks, 3 seeds, 300,000 env steps per run, the same data,
# skill models and evaluation for all.
#
# What the budget means: 300k env steps is just past the step at which ReSkill's gate opens on
# TableCleanup, SlipperyPush and ComplexHook (C = 18,000 steps of one of its 15 workers: 270k in
# all); on PyramidStack (C = 45,000 per worker: 675k) ReSkill's residual stays closed. ReSkill's
# own runs take ~24M samples (800 epochs x 30,000 env steps, ~1.6M per worker), so this suite
# measures the first 1.25% of a ReSkill run: early learning, not final performance.
#
# Deviation from the presets (cost): SPiRL's skill model trains 200 epochs of one pass each
# (`epoch_cycles: 1`) instead of SPiRL's 10 passes per epoch (~5.5 h per model on 2 cores here).
# `validation_segments: 2000` only picks which held-out segments a skill build scores each epoch
# (the training is the same); it matches the models the learning checks built.
# Estimate (`python -m benchmark run suites/manipulation-short.yaml --dry-run --workers 2`, this
# machine, probes of commit 0851d5d): 72 cells of 17.9 CPU-hours (SAC 8.6 h of them, ~110-130 env
# steps/s; the hierarchical family ~400-1,000, SPiRL ~250-350) and six artifact builds of ~2.9
# CPU-hours (two datasets of 40,000 episodes, four skill models): ~10.9 h of wall time on an idle
# 2-core machine, the builds first.
name: manipulation-short
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on the ReSkill tasks, 3 seeds x 300k env steps.
tasks:
  - reskill/table_cleanup
  - reskill/slippery_push
  - reskill/pyramid_stack
  - reskill/complex_hook
algorithms:
  dsr: &reskill_skills
    skills: {preset: reskill, overrides: {validation_segments: 2000}}
  reskill: *reskill_skills
  spirl:
    skills: {preset: spirl, overrides: {epoch_cycles: 1, validation_segments: 2000}}
  direct_refinement: *reskill_skills
  no_refinement: *reskill_skills
  sac: {}
seeds: 3
budget: 300000
eval:
  interval: 20000
  episodes: 10
