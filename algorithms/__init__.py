"""Algorithms of the benchmark and the building blocks they share.

`algorithms.registry` maps names to (config schema, class); `algorithms.base` is the contract with
the harness; `algorithms.common` holds the shared networks, replay buffer and learning cores.
"""
