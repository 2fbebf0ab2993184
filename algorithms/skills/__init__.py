"""The skill model shared by SPiRL, ReSkill, DSR and its variants: a skill VAE over H-step segments
and a skill prior p(z | s), trained offline from a demonstration dataset (`training`; the harness
builds it as an artifact in `benchmark.artifacts.skills`).

Modules: `config` (SkillConfig and the paper presets; imports no torch, so suites validate fast),
`vae` (encoders, closed- and open-loop decoders, loss), `priors` (Gaussian MLP prior, conditional
Real-NVP flow), `model` (SkillModel: the trained bundle with save/load/encode/decode/prior),
`segments` (the demonstrations cut into H-step segments), `training` (the training loop, its
checkpoints and the held-out metrics).
"""
