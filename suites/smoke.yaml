# A few minutes on 2 cores: SAC on Pendulum and on MetaWorld reach, 2 seeds each.
# `python -m benchmark run suites/smoke.yaml` → results/smoke/
name: smoke
description: Smoke test of the whole pipeline (not a benchmark result).
tasks:
  - gym/Pendulum-v1
  - metaworld/reach-v3
algorithms:
  sac:
    learning_starts: 1000
seeds: [0, 1]
budget: 4000
eval:
  interval: 1000
  episodes: 3
