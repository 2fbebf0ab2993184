# A DEMONSTRATION, NOT A RESULT: skill-based RL learning on ReSkill's TableCleanup in minutes.
# It collects and trains nothing: run it with
#   python -m benchmark run suites/quickstart.yaml --skills-from reports/manipulation-short/results
# and the high-level policies act through the comparison's own skill model (ReSkill's preset,
# 151 epochs on 40,000 block demonstrations, committed in
# reports/manipulation-short/results/skills/ and keyed by the config below, so the store takes
# that copy; without --skills-from the run would collect and train it: hours). NoRefinement,
# ReSkill and DSR then learn for 30,000 env steps each (ReSkill's residual gate stays closed that
# long: it opens at 270k), beside a small SAC (64-64 networks, batch 64, for speed) that learns on
# raw actions; about 6 minutes on 2 cores. `python -m benchmark report results/quickstart` writes
# its report. One seed, a tenth of the comparison's budget and epochs of 150 high-level steps (the
# presets: 3,000): it shows the pipeline learning, not how the methods compare (that is
# suites/manipulation-short.yaml).
name: quickstart
description: >-
  A demonstration, not a result. What it shows: the high-level policies of NoRefinement, ReSkill
  and DSR learning over skills of the comparison's reference-scale skill model on TableCleanup
  within 30,000 env steps (in the training returns: ten evaluation episodes are too few to show
  it at this budget), against a small SAC on raw actions. What it cannot show: how the methods compare or where they end (one seed, a tenth
  of the comparison's budget, high-level epochs of 150 skills instead of 3,000, and a SAC shrunk
  for speed).
tasks:
  - reskill/table_cleanup
algorithms:
  no_refinement: &hierarchical
    # the comparison's skill config: the same key, so --skills-from finds its trained model
    skills: {preset: reskill, overrides: {validation_segments: 2000}}
    hl_steps_per_epoch: 150   # an update every ~1,500 env steps (the presets: 3,000 HL steps)
  reskill: *hierarchical
  dsr: *hierarchical
  sac:
    learning_starts: 1000
    hidden_sizes: [64, 64]
    batch_size: 64
seeds: [0]
budget: 30000
eval:
  interval: 5000
  episodes: 10
