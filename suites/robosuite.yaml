# robosuite tasks on the Panda (OSC_POSE, 20 Hz, state observations, sparse reward, success rate).
# Only the flat baseline for now: robosuite has no demonstration-data family yet (the tasks'
# observation vectors differ in length, so a skill model needs a data-collection scene with the
# downstream tasks' layout: see docs/long-horizon.md), and the suite validator refuses a skill
# method on a task without one. 4 seeds, 1M env steps per run.
# Cost: `python -m benchmark run suites/robosuite.yaml --dry-run --workers 2`: ~43 h on an idle
# 2-core machine (robosuite alone steps at 150-200/s on one core, SAC trains at ~70/s).
name: robosuite
description: SAC on robosuite's Lift, Stack, PickPlaceCan, NutAssemblySquare and PickPlace (Panda, OSC).
tasks:
  - robosuite/Lift
  - robosuite/Stack
  - robosuite/PickPlaceCan
  - robosuite/NutAssemblySquare
  - robosuite/PickPlace
algorithms:
  sac: {}
seeds: 4
budget: 1000000
eval:
  interval: 20000
  episodes: 10
