"""The reproducibility benchmark for skill-based reinforcement learning: the harness.

`python -m benchmark run SUITE` runs a suite; `python -m benchmark list` shows what is registered.
"""

__version__ = "0.1.0"
