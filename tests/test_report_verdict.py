"""The verdict at the top of the report, on simulated logs with a known crash, logging gap and motor
saturation (written as DataFlash and read back, so the whole chain runs), and its JSON twin.

The quad arms at 10 s, lifts off at 12 s, climbs to 10 m by 25 s, hovers, descends from 100 s,
lands at 112 s and disarms at 115 s. Variants:

* ``crash``: at 70 s it rolls over (roll 178 deg, held), falls, ERR CRASH_CHECK 12/1 at 73 s and
  disarms there;
* ``gap``: no record at all from 50 to 60 s (logging paused in flight);
* ``saturation``: motor 1 at the top of its range (MOT_PWM_MAX 2000, MOT_SPIN_MAX 0.95: 1950 us)
  from 40 to 52 s, 12 s of ~100 s airborne (12 %, the verdict fails from 5 %).
"""

from __future__ import annotations

import json
from html.parser import HTMLParser

import pytest

import flightlog
from flightlog.app.cli import main as cli_main
from flightlog.app.report import make_report
from flightlog.formats.dataflash_writer import write_dataflash

from helpers import section

from helpers import CRASH_ERR_S, CRASH_S, DISARM_S, GAP, LAND_S, LIFT_S, SATURATION, quad_frames  # noqa: E402


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    d = tmp_path_factory.mktemp("verdict")
    out = {}
    for variant in ("clean", "crash", "gap", "saturation"):
        path = d / f"{variant}.bin"
        write_dataflash(path, quad_frames(variant))
        out[variant] = make_report(flightlog.read(path), figures=variant == "crash")
    return out


class _Verdict(HTMLParser):
    """Per verdict card: its status, and its check rows (name, status) in page order."""

    def __init__(self):
        super().__init__()
        self.cards: list[dict] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "article" and "data-status" in a:
            self.cards.append({"flight": int(a["data-flight"]), "status": a["data-status"], "checks": []})
        elif tag == "tr" and "data-check" in a and self.cards:
            self.cards[-1]["checks"].append((a["data-check"], a["data-status"]))


def cards(html: str) -> list[dict]:
    p = _Verdict()
    p.feed(section(html, "verdict"))
    return p.cards


def verdicts(report) -> list[dict]:
    return report.document["analysis"]["verdict"]["flights"]


def check(report, name: str) -> dict:
    (v,) = verdicts(report)
    return next(c for c in v["checks"] if c["name"] == name)


def test_clean_flight_passes(reports):
    (v,) = verdicts(reports["clean"])
    assert v["ending"] == "landed" and v["status"] == "PASS", v["reasons"]
    assert v["headline"].startswith("PASS: landed")
    (card,) = cards(reports["clean"].html)
    assert card["status"] == "PASS" and card["checks"][0] == ("ending", "PASS")


def test_crash_is_the_first_thing_one_reads(reports):
    rep = reports["crash"]
    (v,) = verdicts(rep)
    assert v["status"] == "FAIL" and v["ending"] == "crash"
    first = v["checks"][0]
    assert first["name"] == "ending" and first["status"] == "FAIL"
    assert first["time_s"] == pytest.approx(CRASH_S, abs=1.0)
    errors = check(rep, "errors")
    assert errors["status"] == "FAIL" and "CRASH_CHECK" in errors["message"]
    html = rep.html
    verdict_html = section(html, "verdict")
    # the first words of the verdict section after the heading are the crash
    assert html.index('class="badge FAIL"') < html.index('id="summary"')
    first_line = verdict_html[verdict_html.index("</h2>"):].split("</p>")[0]
    assert f"The flight crashed at {first['time_s']:.1f} s." in first_line
    assert "crashline" not in section(reports["saturation"].html, "verdict")
    assert verdict_html.index("CRASH") < verdict_html.index("How it ended") < verdict_html.index("ERR records")
    assert f"crash at {first['time_s']:.1f} s" in verdict_html
    (card,) = cards(html)
    assert card["status"] == "FAIL" and card["checks"][:2] == [("ending", "FAIL"), ("errors", "FAIL")]
    # the crash window is shaded on the flight's charts and not scored
    assert "crash (not scored)" in section(html, "flight-1")


def test_logging_gap_warns_with_its_length(reports):
    rep = reports["gap"]
    gap = check(rep, "logging_gap")
    assert gap["status"] == "WARN" and gap["value"] == pytest.approx(GAP[1] - GAP[0], abs=0.3)
    (v,) = verdicts(rep)
    assert v["status"] == "WARN" and v["ending"] == "landed"
    (card,) = cards(rep.html)
    assert ("logging_gap", "WARN") in card["checks"] and card["status"] == "WARN"


def test_saturation_fails_with_its_share_of_the_airborne_time(reports):
    rep = reports["saturation"]
    sat = check(rep, "saturation")
    airborne = LAND_S - LIFT_S
    assert sat["status"] == "FAIL"
    assert sat["value"] == pytest.approx((SATURATION[1] - SATURATION[0]) / airborne * 100, rel=0.1)
    assert sat["threshold"] == pytest.approx(5.0)
    (card,) = cards(rep.html)
    assert card["checks"][0] == ("saturation", "FAIL")
    row = section(rep.html, "verdict")
    assert f'data-value="{sat["value"]!r}"' in row  # the number on the page is the JSON's


def test_page_and_json_say_the_same(reports):
    for name, rep in reports.items():
        for card, v in zip(cards(rep.html), verdicts(rep)):
            assert card["status"] == v["status"], name
            assert card["checks"] == [(c["name"], c["status"]) for c in v["checks"]], name
        assert rep.document["analysis"]["schema"] == "flightlog.analysis/1"
        json.dumps(rep.document, allow_nan=False)


def test_thresholds_file_changes_the_verdict(tmp_path, capsys):
    path = tmp_path / "sat.bin"
    write_dataflash(path, quad_frames("saturation"))
    toml = tmp_path / "t.toml"
    toml.write_text("[verdict]\nsaturation_fail_fraction = 0.5\n")
    out = tmp_path / "r.html"
    assert cli_main(["report", str(path), "-o", str(out), "--thresholds", str(toml), "--no-figures", "--quiet"]) == 0
    doc = json.loads(out.with_suffix(".json").read_text())
    (v,) = doc["analysis"]["verdict"]["flights"]
    sat = next(c for c in v["checks"] if c["name"] == "saturation")
    assert sat["status"] == "WARN" and doc["analysis"]["verdict"]["thresholds"]["saturation_fail_fraction"] == 0.5
    assert "saturation_fail_fraction" in section(out.read_text(), "verdict")
    toml.write_text("no_such_key = 1\n")
    assert cli_main(["report", str(path), "-o", str(out), "--thresholds", str(toml)]) == 2
    err = capsys.readouterr().err
    assert "--thresholds" in err and "no_such_key" in err and "Traceback" not in err
