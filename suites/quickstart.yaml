# A DEMONSTRATION, NOT A RESULT: the skill pipeline end to end in a few minutes on 2 cores.
# Collects a small block dataset (300 scripted episodes), trains two small skill models on it
# (ReSkill's preset for dsr/reskill, SPiRL's for spirl; 10 epochs each, cached under artifacts/),
# runs DSR, ReSkill, SPiRL and SAC on reskill/table_cleanup for 6,000 env steps each, and
# `python -m benchmark report results/quickstart` writes its report. Budgets, data and models are
# far below the comparison's. The benchmark's comparison is suites/manipulation-short.yaml, in
# progress: its results folder reports/manipulation-short/results/ is filled chunk by chunk (its
# report is partial until the last cell).
name: quickstart
description: Demonstration of the skill pipeline (dataset, skills, four algorithms, report); not a result.
tasks:
  - reskill/table_cleanup
algorithms:
  dsr: &hierarchical
    skills: {preset: reskill, overrides: {dataset_episodes: 300, epochs: 10}}
    hl_steps_per_epoch: 150   # an update every ~1,500 env steps (the presets: 3,000 HL steps)
  reskill: *hierarchical
  spirl:
    skills: {preset: spirl, overrides: {dataset_episodes: 300, epochs: 10, epoch_cycles: 1}}
    warmup_hl_steps: 100
  sac:
    learning_starts: 1000
seeds: [0]
budget: 6000
eval:
  interval: 2000
  episodes: 3
