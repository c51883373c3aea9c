"""``flightlog.read`` pauses the cyclic garbage collector while it reads and restores it as it was."""

from __future__ import annotations

import gc
from pathlib import Path

import pytest

import flightlog
from flightlog.errors import UnreadableLogError

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "sample_copter.bin"


@pytest.mark.parametrize("enabled", [True, False])
def test_collector_state_is_restored_after_a_read(enabled):
    before = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        log = flightlog.read(SAMPLE)
        assert len(log.messages["ATT"]) > 0
        assert gc.isenabled() is enabled
    finally:
        (gc.enable if before else gc.disable)()


def test_collector_is_restored_when_the_read_fails(tmp_path):
    bad = tmp_path / "junk.bin"
    bad.write_bytes(b"\x00\x01 not a log " * 100)
    assert gc.isenabled()
    with pytest.raises(UnreadableLogError):
        flightlog.read(bad)
    assert gc.isenabled()
