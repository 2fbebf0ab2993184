# Long-horizon comparison on robosuite: every algorithm on five tasks on the Panda (OSC_POSE, 20 Hz,
# state observations, sparse reward, success rate), 4 seeds, the manipulation suite's budget (1M
# env steps per run: no paper publishes these methods on these tasks). Skill-based methods learn
# their skills from the `robosuite` data family: scripted lift, place and stack with ReSkill's
# Perlin action noise on a table of one or two randomly placed cubes (40,000 episodes); the scene
# has no bins, peg or insertion, so PickPlaceCan, NutAssemblySquare and PickPlace test transfer to
# states the data has not seen (docs/long-horizon.md).
# Cost: `python -m benchmark run suites/robosuite.yaml --dry-run --workers 2`: ~19 days on an idle
# 2-core machine (the slower one of docs/performance.md; the 40,000-episode dataset alone ~22 h of
# one core): use Ray.
name: robosuite
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on robosuite's Lift, Stack, PickPlaceCan, NutAssemblySquare and PickPlace.
tasks:
  - robosuite/Lift
  - robosuite/Stack
  - robosuite/PickPlaceCan
  - robosuite/NutAssemblySquare
  - robosuite/PickPlace
algorithms:
  dsr: {}
  reskill: {}
  spirl: {}
  direct_refinement: {}
  no_refinement: {}
  sac: {}
seeds: 4
budget: 1000000
eval:
  interval: 20000
  episodes: 10
