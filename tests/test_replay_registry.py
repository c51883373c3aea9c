"""The controller registry: one table of names, spellings, factories and gains."""

from __future__ import annotations

import pytest

from flightlog.errors import UsageError
from flightlog.replay.controllers.cascade_pid import CascadePID
from flightlog.replay.controllers.hybrid_abs import HybridABS
from flightlog.replay.registry import (
    CONTROLLERS, canonical_name, controller_gains, known_spellings, make_controller, parse_controller_list,
)
from flightlog.replay.vehicle import preset

VEHICLE = preset("generic-quad-x")


@pytest.mark.parametrize("text, name", [("hybrid", "hybrid"), ("Hybrid-ABS", "hybrid"), ("cascade-pid", "cascade_pid"),
                                        ("cascade_pid", "cascade_pid"), (" CASCADE ", "cascade_pid"),
                                        ("as-flown", "as_flown"), ("ArduPilot", "as_flown")])
def test_every_spelling_maps_to_its_run_name(text, name):
    assert canonical_name(text) == name


def test_unknown_names_are_a_usage_error_listing_the_known_ones():
    with pytest.raises(UsageError, match=r"unknown controller 'lqr'; known: hybrid, cascade-pid, as-flown"):
        canonical_name("lqr")
    with pytest.raises(UsageError, match="unknown controller 'pid'"):
        parse_controller_list("hybrid,pid")


def test_lists_drop_repeats_and_blanks_in_first_seen_order():
    assert parse_controller_list("cascade-pid, hybrid,,cascade_pid") == ("cascade_pid", "hybrid")
    assert parse_controller_list("") == () and parse_controller_list(None) == ()


def test_factories_build_the_named_controller_with_log_gains():
    assert isinstance(make_controller("hybrid-abs", VEHICLE), HybridABS)
    cascade = make_controller("cascade", VEHICLE, {"ATC_RAT_RLL_P": 0.21})
    assert isinstance(cascade, CascadePID) and cascade.gains.rat_rll_p == 0.21
    for spec in CONTROLLERS.values():
        assert make_controller(spec.name, VEHICLE).name == spec.name  # run label = registry name
    assert known_spellings() == "hybrid, cascade-pid, as-flown"


def test_gains_are_flat_with_axis_labels():
    hybrid = controller_gains(make_controller("hybrid", VEHICLE))
    assert hybrid["c1_roll"] == 8.0 and hybrid["c1_yaw"] == 4.0
    assert hybrid["kp_n"] == 1.2 and hybrid["kp_d"] == 2.0  # position gains per NED axis
    assert hybrid["tilt_max_deg"] == 35.0
    cascade = controller_gains(make_controller("cascade-pid", VEHICLE, {"PSC_POSXY_P": 1.5}))
    assert cascade["posxy_p"] == 1.5 and all(isinstance(v, float) for v in cascade.values())
