# DSR's ablations (the seed's section 6.2 and appendix), as variants of `dsr` so that
# `python -m benchmark report results/ablation_dsr` puts each against DSR in its ablation table:
#   direct_refinement  the refinement weight fixed at 1, no RND (= the `direct_refinement` entry)
#   no_refinement      the frozen skills alone, no residual (= the `no_refinement` entry)
#   gamma_tilde_gamma  the TA-MDP discount γ̃ = γ per skill step instead of γ^H
#   rnd_epoch_mean     the RND error over each epoch's own mean error (recalibrated at every
#                      update) instead of over the first epoch's, kept: the other reading of the
#                      paper's mapping (algorithms/dsr.py, point 6; docs/fidelity.md, DSR)
#   rnd_raw_error      w from the raw RND error, never calibrated (≈ DirectRefinement: the
#                      predictor drives the error below c within an epoch or two)
#   rnd_kc             a grid over the RND mapping's (k, c), like the paper's Fig. 9 (it sweeps
#                      k in [-400, -200] and c in [0.2, 0.6] on TableCleanup); the report draws
#                      the score against each
# The seed reports DirectRefinement collapsing on PyramidStack only. 4 seeds as the paper.
# Budget: 1M env steps per run (ReSkill's workers each took about 1.6M). 240 runs; measured
# throughput is about 350-550 env steps/s per run with two runs on 2 cores, so about 4.5-6.5 days on
# 2 cores: use `--launcher ray` on a cluster, or `--set budget=...` for a shorter study.
name: ablation_dsr
description: DSR against its ablations (direct refinement, no refinement, γ̃ = γ) on the ReSkill tasks.
tasks:
  - reskill/table_cleanup
  - reskill/slippery_push
  - reskill/pyramid_stack
  - reskill/complex_hook
algorithms:
  dsr: {}
seeds: 4
budget: 1000000
eval:
  interval: 20000
  episodes: 10
variants:
  - {name: direct_refinement, algorithms: [dsr], overrides: {refinement: direct}}
  - {name: no_refinement, algorithms: [dsr], overrides: {refinement: none}}
  - {name: gamma_tilde_gamma, algorithms: [dsr], overrides: {ta_discount: gamma}}
  - {name: rnd_epoch_mean, algorithms: [dsr], overrides: {rnd_error_scale: epoch_mean}}
  - {name: rnd_raw_error, algorithms: [dsr], overrides: {rnd_error_scale: fixed}}
  - name: rnd_kc
    algorithms: [dsr]
    grid:
      rnd_k: [-400.0, -300.0, -200.0]
      rnd_c: [0.2, 0.4, 0.6]
