"""Stage clock of a match (stages.py): accumulation, sums across calls, the /diagnostics text."""

from __future__ import annotations

import time

import pytest

from seafuse_fusion.matcher.stages import STAGES, StageClock, add_stages, format_stages


def test_clock_adds_each_block_to_its_stage():
    clock = StageClock()
    with clock("polish"):
        time.sleep(0.002)
    with clock("polish"):
        time.sleep(0.002)
    with clock("prepare"):
        pass
    assert set(clock.ms) == {"polish", "prepare"}
    assert clock.ms["polish"] >= 4.0 and 0.0 <= clock.ms["prepare"] < clock.ms["polish"]


def test_clock_keeps_the_time_of_a_block_that_raised():
    clock = StageClock()
    with pytest.raises(ValueError), clock("guided"):
        raise ValueError("no matches")
    assert "guided" in clock.ms


def test_sums_follow_the_pipeline_order():
    tracked = {"guided": 2.0, "prepare": 1.0, "polish": 10.0}
    searched = {"polish": 20.0, "backbone": 40.0, "prepare": 3.0, "correlation": 50.0}
    total = add_stages(tracked, searched)
    assert total == {"prepare": 4.0, "backbone": 40.0, "correlation": 50.0, "polish": 30.0, "guided": 2.0}
    assert list(total) == [s for s in STAGES if s in total]
    assert format_stages(total) == "prepare 4.0, backbone 40.0, correlation 50.0, polish 30.0, guided 2.0"
    assert add_stages() == {} and format_stages({}) == ""
