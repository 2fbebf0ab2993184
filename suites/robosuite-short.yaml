# The short robosuite run: SAC (the only algorithm robosuite tasks take until they have a data
# family) on the five tasks, 3 seeds, 100,000 env steps per run (a tenth of robosuite.yaml's).
# ESTIMATE (`python -m benchmark run suites/robosuite-short.yaml --dry-run --workers 2`, idle
# 2-core machine): see docs/long-horizon.md.
name: robosuite-short
description: SAC on robosuite's Lift, Stack, PickPlaceCan, NutAssemblySquare and PickPlace, 3 seeds x 100k env steps.
tasks:
  - robosuite/Lift
  - robosuite/Stack
  - robosuite/PickPlaceCan
  - robosuite/NutAssemblySquare
  - robosuite/PickPlace
algorithms:
  sac: {}
seeds: 3
budget: 100000
eval:
  interval: 10000
  episodes: 10
