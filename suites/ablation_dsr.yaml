# DSR's ablations (the seed's section 6.2 and appendix), as variants of `dsr` so that
# `python -m benchmark report results/ablation_dsr` puts each against DSR in its ablation table:
#   direct_refinement  the refinement weight fixed at 1, no RND (= the `direct_refinement` entry)
#   no_refinement      the frozen skills alone, no residual (= the `no_refinement` entry)
#   gamma_tilde_gamma  the TA-MDP discount γ̃ = γ per skill step instead of γ^H
# The seed reports DirectRefinement collapsing on PyramidStack only. 4 seeds as the paper.
# Budget: 1M env steps per run (ReSkill's workers each took about 1.6M). 64 runs; measured
# throughput is about 400-800 env steps/s per run on one core, so about 6-12 hours on 2 cores:
# use `--launcher ray` on a cluster.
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
