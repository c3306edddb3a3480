"""Gaps in the stage controller's pose feedback, from the stamps alone."""

from __future__ import annotations

import pytest

from xy_stage.feedback import FeedbackGap, FeedbackGapMonitor


def _feed(monitor, stamps):
    return [gap for t in stamps if (gap := monitor.observe(t)) is not None]


def test_a_regular_stream_has_no_gap_and_teaches_the_period():
    monitor = FeedbackGapMonitor()
    assert _feed(monitor, [k * 0.01 for k in range(1, 200)]) == []
    assert monitor.period == pytest.approx(0.01) and monitor.missed_total == 0


def test_missed_messages_are_counted_whole():
    monitor = FeedbackGapMonitor()
    stamps = [0.01, 0.02, 0.03, 0.07, 0.08, 0.10]  # 0.04-0.06 and 0.09 never arrived
    gaps = _feed(monitor, stamps)
    assert gaps == [FeedbackGap(0.03, 0.07, 3), FeedbackGap(0.08, 0.10, 1)]
    assert monitor.missed_total == 4


def test_a_first_step_that_is_a_gap_only_delays_learning_the_period():
    monitor = FeedbackGapMonitor()
    assert _feed(monitor, [0.01, 0.05, 0.06, 0.07]) == []  # 0.04 s looked like the period at first
    assert monitor.period == pytest.approx(0.01)
    assert _feed(monitor, [0.10]) == [FeedbackGap(0.07, 0.10, 2)]


def test_time_going_back_or_a_repeat_is_no_gap():
    monitor = FeedbackGapMonitor()
    _feed(monitor, [0.01, 0.02, 0.03])
    assert monitor.observe(0.03) is None  # the same message again
    assert monitor.observe(0.01) is None  # a reset of the simulation
    assert _feed(monitor, [0.02, 0.03]) == [] and monitor.missed_total == 0
    assert monitor.observe(0.06) == FeedbackGap(0.03, 0.06, 2)


def test_a_coarser_feedback_stream_learns_its_own_period():
    monitor = FeedbackGapMonitor()
    assert _feed(monitor, [k * 0.02 for k in range(1, 50)]) == []
    assert monitor.period == pytest.approx(0.02)
