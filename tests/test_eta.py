"""The time left the progress line shows is smoothed over wall time: a noisy estimate swings it
less, a steady one is reached, and how often the display asks does not change it."""

from __future__ import annotations

import itertools
import math

import pytest

from benchmark.launchers.display import smoothed_end


def smooth(estimates: list[float], period: float, tau: float = 20.0) -> list[float]:
    """The shown seconds left for estimates of the seconds left taken every `period` s."""
    state: tuple[float, float] | None = None
    shown = []
    for i, left in enumerate(estimates):
        now = i * period
        state = (smoothed_end(state, now + left, now, tau), now)
        shown.append(state[0] - now)
    return shown


def test_the_first_estimate_is_shown_as_it_is():
    assert smoothed_end(None, 123.0, 100.0) == 123.0


def test_a_swinging_estimate_swings_the_shown_time_less():
    # A 70-second run whose raw estimate alternates 15 s around the truth, asked every second.
    truth = [70.0 - t for t in range(40)]
    raw = [left + (15.0 if t % 2 else -15.0) for t, left in enumerate(truth)]
    shown = smooth(raw, period=1.0)
    raw_jumps = max(abs(b - a) for a, b in itertools.pairwise(raw[5:]))
    shown_jumps = max(abs(b - a) for a, b in itertools.pairwise(shown[5:]))
    assert raw_jumps == pytest.approx(31.0)
    assert shown_jumps < raw_jumps / 4
    assert all(abs(s - t) < 16.0 for s, t in zip(shown[20:], truth[20:], strict=True))


def test_a_steady_estimate_is_reached_within_a_few_time_constants():
    # The estimate jumps from 100 s to 200 s left (the end moves 100 s later) and stays there.
    raw = [100.0] + [200.0 - t for t in range(1, 200)]
    shown = smooth(raw, period=1.0)
    assert shown[0] == 100.0
    assert shown[1] < 110.0  # not at once
    assert shown[100] == pytest.approx(raw[100], abs=100.0 * math.exp(-99 / 20.0) + 1e-9)


def test_how_often_the_display_asks_does_not_change_what_it_shows():
    # The same steady end time asked every second or every 10 seconds: the same shown time.
    every_second = smooth([100.0] + [150.0 - t for t in range(1, 61)], period=1.0)
    every_ten = smooth([100.0] + [150.0 - 10 * t for t in range(1, 7)], period=10.0)
    assert every_ten[-1] == pytest.approx(every_second[-1], rel=1e-9)


def test_the_progress_line_shows_the_smoothed_time_left(monkeypatch):
    from benchmark.launchers import display as display_module

    shown = display_module.Display(1)
    clock = iter([0.0, 1.0])
    monkeypatch.setattr(display_module.time, "monotonic", lambda: next(clock))
    estimates = iter([100.0, 160.0])  # the end moves 61 s later within one second
    monkeypatch.setattr(shown, "seconds_left", lambda: next(estimates))
    assert shown.shown_seconds_left() == 100.0
    second = shown.shown_seconds_left()
    assert second is not None and 99.0 < second < 103.0  # moved 1 - exp(-1/20) of the way
