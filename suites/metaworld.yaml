# Long-horizon comparison on MetaWorld: every algorithm on MetaWorld's five hard and very hard
# tasks, 4 seeds, the manipulation suite's budget (1M env steps per run: no paper publishes these
# methods on these tasks, so the budget follows the ReSkill-task comparison). Skill-based methods
# learn their skills from the `metaworld` data family: MetaWorld's own scripted experts with
# ReSkill's Perlin action noise on the MT1 tasks other than these five (and other than the two
# whose experts solve under 90%), so no skill model saw the task it is used on. The family's
# dataset (40,000 episodes) and each preset's skill model are built once, cached under artifacts/.
# Scores: success rate (MetaWorld's info["success"], averaged over the evaluation episodes).
# Cost: `python -m benchmark run suites/metaworld.yaml --dry-run` (days on 2 cores; use Ray).
name: metaworld
description: DSR, ReSkill, SPiRL, the DSR ablations and SAC on MetaWorld's hard and very hard tasks.
tasks:
  - metaworld/assembly-v3
  - metaworld/disassemble-v3
  - metaworld/pick-place-wall-v3
  - metaworld/stick-pull-v3
  - metaworld/shelf-place-v3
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
