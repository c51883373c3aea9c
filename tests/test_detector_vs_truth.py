"""The flight and phase detector held to the hand-judged truth table of the real logs
(tests/data/real_flights_truth.toml, judged from plots of the signals by another engineer, not
from this detector; its structure is checked by tests/test_truth_table.py).

For every judged flight: the detector finds one flight whose liftoff matches, with the same
ending, and every boundary the table gives within the stated tolerance below (or the table's
own tolerance where that is wider). A judged ground test must be no flight and carry a
``ground_test`` flag. Where the detector and the judge disagree by principle, the entry in
:data:`DISAGREEMENTS` says why — and the test checks that the disagreement is still there, so
the list cannot go stale.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

import flightlog
from flightlog.evaluation.phases import segment_log

from conftest import REAL_LOGS

TRUTH = Path(__file__).parent / "data" / "real_flights_truth.toml"

#: boundary -> the detector's stated tolerance (s)
TOLERANCE_S = {"liftoff_s": 2.0, "end_of_takeoff_s": 4.0, "start_of_land_s": 4.0, "touchdown_s": 2.0,
               "crash_start_s": 2.5}
#: a touchdown the table places inside a telemetry / logging gap is estimated from the last
#: height and descent rate before it: looser
HIDDEN_TOUCHDOWN_S = 6.0

#: (log, flight index, boundary or "match") -> why the detector and the judge differ
DISAGREEMENTS = {
    ("erlerobot__pxf_plane_2014-12-05_E.BIN", 1, "match"):
        "ArduPlane hand launch judged from GPS speed and IMU; the detector is built on multirotor lift "
        "(throttle / motor output) and this log has neither: GPS.RelAlt wanders 1 m before the launch",
    ("erlerobot__pxf_copter_2014-09-07_25.BIN", 1, "start_of_land_s"):
        "the judge ends the earlier descent at a 0.4 s level-off at 7 m (75.0-75.4 s); the detector needs "
        "a 2 s pause (plateau_hold_s) and starts land at the descent from 22 m",
    ("erlerobot__pxf_copter_2014-10-09_31.BIN", 6, "start_of_land_s"):
        "a 1.5 s pause at 2.3-3.2 m during the last descent (570-571.5 s) is shorter than plateau_hold_s",
    ("erlerobot__pxf_copter_2015-03-31_83.BIN", 3, "end_of_takeoff_s"):
        "the judge ends takeoff at a ~1 m hover on a baro with +-0.4 m noise (85.7 s); the detector's "
        "smoothed climb does not settle until the next level (96.8 s)",
    ("phoenix__mission1_2018-09-17_16-44-06.tlog", 1, "liftoff_s"):
        "a 1 m hop in 1.2 Hz telemetry: the throttle passes 0.7 of the hover value at 36 s on a slow "
        "ramp and the height (GLOBAL_POSITION_INT, 1.2 Hz) cannot place the rise; the judge uses the "
        "throttle reaching hover (37.9-38.7 s) and the baro pressure",
    ("peterbarker__1.BIN", 8, "touchdown_s"):
        "a bouncing landing (impacts up to 7 g at 898.1-899.7 s): the judge takes the first contact, "
        "the detector where the height settles at the ground before the throttle cut (900.2 s)",
    ("erlerobot__pxf_copter_Erle-Brain3.BIN", 1, "end_of_takeoff_s"):
        "an ALT_HOLD climb at 0.06-0.1 m/s levels off gradually (2.24 m at 68 s, 2.33 m at 73 s): the "
        "detector settles at 68 s, the judge at 72.5 s",
}


def _truth() -> tuple[list[dict], list[dict]]:
    data = tomllib.loads(TRUTH.read_text(encoding="utf-8"))
    return data["log"], data["flight"]


LOGS, FLIGHTS = _truth()


def _flight_id(f: dict) -> str:
    return f"{f['log']}#{f['index']}"


@pytest.fixture(scope="module")
def segmentations():
    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            path = REAL_LOGS / name
            if not path.exists():
                pytest.skip(f"{path} not present")
            cache[name] = segment_log(flightlog.read(path))
        return cache[name]

    return get


def _tolerance(f: dict, boundary: str) -> float:
    own = float(f.get("tolerance_s", {}).get(boundary, 0.0))
    stated = TOLERANCE_S[boundary]
    if boundary == "touchdown_s" and "gap" in f.get("reasons", {}).get("touchdown_s", ""):
        stated = HIDDEN_TOUCHDOWN_S
    return max(own, stated)


@pytest.mark.parametrize("truth", FLIGHTS, ids=_flight_id)
def test_flight_against_the_judged_truth(truth, segmentations):
    seg = segmentations(truth["log"])
    key = (truth["log"], truth["index"])
    lo, hi = truth["armed_start_s"], truth["armed_end_s"]
    if truth["ending"] == "ground_test":
        assert not [f for f in seg.flights if lo - 1.0 <= f.liftoff_s <= hi], "a ground test became a flight"
        assert [g for g in seg.flags if g.kind == "ground_test" and g.overlaps(lo, hi)], "no ground_test flag"
        return
    found = [f for f in seg.flights if math.isfinite(f.liftoff_s) and abs(f.liftoff_s - truth["liftoff_s"]) < 15.0]
    if key + ("match",) in DISAGREEMENTS:
        assert not found, f"now found: drop DISAGREEMENTS[{key + ('match',)}]"
        return
    assert len(found) == 1, f"{len(found)} flights match liftoff {truth['liftoff_s']} s"
    flight = found[0]
    assert flight.ending == truth["ending"], flight.ending_reason
    phases = {p.name: p for p in flight.phases}
    got = {"liftoff_s": flight.liftoff_s,
           "end_of_takeoff_s": phases["takeoff"].end_s if "takeoff" in phases else None,
           "start_of_land_s": phases["land"].start_s if "land" in phases else None,
           "touchdown_s": flight.touchdown_s if math.isfinite(flight.touchdown_s) else None,
           "crash_start_s": flight.crash_window.start_s if flight.crash_window is not None else None}
    for boundary in TOLERANCE_S:
        if boundary not in truth:
            continue
        if boundary in ("start_of_land_s", "touchdown_s") and truth["ending"] == "crash":
            continue  # a crash has no land phase; the judge may still note a ground contact
        assert got[boundary] is not None, f"{boundary}: the detector has none"
        off = abs(got[boundary] - truth[boundary])
        tol = _tolerance(truth, boundary)
        if key + (boundary,) in DISAGREEMENTS:
            assert off > tol, f"{boundary} now agrees ({off:.2f} s): drop DISAGREEMENTS[{key + (boundary,)}]"
            continue
        assert off <= tol, f"{boundary}: {got[boundary]:.2f} s vs judged {truth[boundary]} s (tolerance {tol} s)"
    if truth["ending"] == "crash":
        assert flight.crash_window is not None and "crash" not in phases
