# The benchmark's core comparison: every algorithm on ReSkill's four manipulation tasks, 4 seeds
# (as DSR's paper), the same budget, data and evaluation for all. Skill-based methods build (once,
# cached under artifacts/) the block or hook family's 40,000-episode dataset and their skill model
# (ReSkill's preset for reskill/dsr/ablations, SPiRL's for spirl: 200 epochs each).
# Budget: 1M env steps per run (ReSkill's workers each took about 1.6M). 96 runs; SAC and SPiRL
# update every step / skill and are the slowest (about 80-100 env steps/s on one core): days on 2
# cores. Use `--launcher ray` on a cluster, or `--set budget=...` for a shorter study.
name: manipulation
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on the ReSkill manipulation tasks.
tasks:
  - reskill/table_cleanup
  - reskill/slippery_push
  - reskill/pyramid_stack
  - reskill/complex_hook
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
