"""The robosuite controllers' hand: the proportional hand answers a steady bias on its actions
with a standing offset of bias / GAIN; the data collector's integral hand cancels it."""

from __future__ import annotations

import numpy as np

from benchmark.tasks.robosuite.controllers import (
    GAIN,
    INTEGRAL_GAIN,
    OPEN,
    PROPORTIONAL,
    Hand,
)


def _settle(hand: Hand, bias: np.ndarray, steps: int = 60) -> np.ndarray:
    """Where a hand that moves 5 cm per unit of (action + bias) ends up, aiming at the origin."""
    eef = np.array([0.05, -0.04, 0.03])
    for _ in range(steps):
        action = hand.move(eef, np.zeros(3), OPEN)
        eef = eef + 0.05 * np.clip(action[:3] + bias, -1.0, 1.0)
    return eef


def test_the_integral_hand_cancels_a_steady_bias_the_proportional_hand_stands_off_by():
    bias = np.array([0.22, -0.15, 0.1])  # the Perlin noise stays under 0.25
    standing = _settle(PROPORTIONAL, bias)
    np.testing.assert_allclose(standing, bias / GAIN, atol=2e-3)
    hand = Hand(INTEGRAL_GAIN)
    assert np.abs(_settle(hand, bias)).max() < 2e-3
    hand.reset()
    assert not hand.bias.any()
