"""Algorithms of the benchmark and the building blocks they share.

`algorithms.registry` maps names to (config schema, class), on the generic `algorithms.plugins`
registry (which the harness's task registry uses too); `algorithms.base` is the contract with the
harness; `algorithms.hierarchical` is the on-policy hierarchical core of ReSkill and DSR;
`algorithms.skills` is the skill model; `algorithms.common` holds the building blocks below them
all (networks, replay buffer, learning cores), which import nothing above them.
"""
