# robosuite tasks on the Panda (OSC_POSE, 20 Hz, state observations, sparse reward, success rate).
# Only the flat baseline for now: robosuite has no demonstration-data family yet (the tasks'
# observation vectors differ in length, so a skill model needs a data-collection scene with the
# downstream tasks' layout: see docs/long-horizon.md), and the suite validator refuses a skill
# method on a task without one. 4 seeds, 1M env steps per run.
# Cost: `python -m benchmark run suites/robosuite.yaml --dry-run` (robosuite steps at ~60-110/s on
# one core here, its controller dominating: days on 2 cores).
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
