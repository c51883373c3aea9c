"""Which stretches of a flight the replay simulates (flightlog.replay.log_reference.replay_windows):
out of ground contact at liftoff and touchdown, up to the loss of control of a crash, split at
logging gaps."""

from __future__ import annotations

import numpy as np
import pytest

from flightlog.evaluation.phases import Flight, Phase
from flightlog.evaluation.signals import Interval
from flightlog.replay.log_reference import AIRBORNE_MARGIN_S, CRASH_LEAD_S, airborne_interval, replay_windows

BASE = np.arange(0.0, 100.0, 0.1)


def _flight(**kw) -> Flight:
    phases = (Phase("takeoff", 9.0, 20.0), Phase("flight", 20.0, kw.pop("flight_end", 60.0)))
    return Flight(1, 5.0, 80.0, phases, liftoff_s=10.0, **kw)


def test_a_landed_flight_keeps_clear_of_the_ground_at_both_ends():
    flight = _flight(touchdown_s=70.0)
    assert airborne_interval(flight) == pytest.approx((10.0 + AIRBORNE_MARGIN_S, 70.0 - AIRBORNE_MARGIN_S))


def test_a_crash_is_replayed_up_to_the_loss_of_control():
    """The crash window starts where control was lost, in the air: the replay ends the detector's
    uncertainty before it (not the ground-contact margin) and never enters it."""
    flight = _flight(crash_window=Interval(60.0, 80.0, "crash: test"), flight_end=60.0)
    assert airborne_interval(flight) == pytest.approx((10.0 + AIRBORNE_MARGIN_S, 60.0 - CRASH_LEAD_S))
    assert CRASH_LEAD_S < AIRBORNE_MARGIN_S
    windows, notes = replay_windows([flight], [BASE], (0.0, 100.0))
    assert [(w.start_s, w.end_s) for w in windows] == [pytest.approx((12.0, 60.0 - CRASH_LEAD_S))]
    assert any("60.0-80.0 s not replayed (crash window)" in n for n in notes)


def test_a_logging_gap_splits_the_window():
    base = BASE[(BASE < 30.0) | (BASE > 40.0)]
    windows, _ = replay_windows([_flight(touchdown_s=70.0)], [base], (0.0, 100.0))
    assert len(windows) == 2 and windows[0].end_s < 30.0 < 40.0 < windows[1].start_s
