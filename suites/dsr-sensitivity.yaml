# How sensitive is DSR to its refinement mapping's c and to the RND predictor's learning rate?
# The paper's Fig. 9 sweeps c in [0.2, 0.6] (and k in [-400, -200]) on TableCleanup and calls the
# method insensitive; the RND learning rate is ours (algorithms/dsr.py), and it sets how fast the
# error on familiar states falls, so how fast the refinement weight rises there. Three values of
# c (0.2, 0.4 = the preset, 0.6) at each of two RND learning rates (1e-3 = the preset, 1e-4), on
# SlipperyPush and TableCleanup, 2 seeds, at the comparison's budget (300,000 env steps) and with
# its skill model and evaluation (suites/manipulation-short.yaml), so that what it finds is what
# the comparison's DSR cells see: 24 runs. Beside them, the other reading of the error's scale
# (`rnd_error_scale: epoch_mean`: recalibrated at every epoch, so the weight follows how familiar a
# state is relative to that epoch's, where the preset's frozen first-epoch scale lets it rise as
# the predictor learns), at the preset's c and learning rate: 4 runs, 28 in all. Its findings go
# to docs/fidelity.md (DSR's reading).
name: dsr-sensitivity
description: DSR's c and RND learning rate, three by two, and the per-epoch error scale, on SlipperyPush and TableCleanup at the comparison's budget.
tasks:
  - reskill/slippery_push
  - reskill/table_cleanup
algorithms:
  dsr:
    skills: {preset: reskill, overrides: {validation_segments: 2000}}
variants:
  - name: c
    algorithms: [dsr]
    grid:
      rnd_c: [0.2, 0.6]
  - name: lr1e-4
    algorithms: [dsr]
    grid:
      rnd_lr: [1.0e-4]
      rnd_c: [0.2, 0.4, 0.6]
  - name: reading
    algorithms: [dsr]
    grid:
      rnd_error_scale: [epoch_mean]
seeds: 2
budget: 300000
eval:
  interval: 20000
  episodes: 10
