# A hyperparameter-sweep example: SAC on Pendulum, a grid over the learning rates and a seeded
# random search over the target smoothing and batch size. `python -m benchmark report
# results/sweep_sac` then draws the score against each swept hyperparameter (the sweep section).
# 1 base + 6 grid + 4 random points, 3 seeds each: 33 runs of 10k steps (about an hour on 2 cores).
name: sweep_sac
description: Sensitivity of SAC on Pendulum-v1 to its learning rates, tau and batch size (example sweep).
tasks:
  - gym/Pendulum-v1
algorithms:
  sac:
    learning_starts: 1000
seeds: 3
budget: 10000
eval:
  interval: 1000
  episodes: 5
variants:
  - name: lr
    algorithms: [sac]
    grid:
      policy_lr: [1.0e-4, 3.0e-4, 1.0e-3]
      q_lr: [3.0e-4, 1.0e-3]
  - name: rand
    algorithms: [sac]
    random:
      samples: 4
      seed: 0
      space:
        tau: {log_uniform: [1.0e-3, 5.0e-2]}
        batch_size: {choice: [64, 128, 256]}
