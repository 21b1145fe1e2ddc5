"""NodeDiagnostics counters, named faults, output ages and the per-reason warning throttle."""

from seafuse_common.diagnostics import ERROR, WARN, InputAges, NodeDiagnostics, WarnThrottle


def test_counters_rates_and_latency():
    t = [0.0]
    diag = NodeDiagnostics(clock=lambda: t[0])
    for i in range(11):
        t[0] = i * 0.1
        diag.received("/cam")
        diag.accepted("/cam", 0.010)
    diag.rejected("/cam", "bad_encoding")
    diag.published("/out")
    diag.timing("inference", 0.040)
    snap = diag.snapshot()
    assert snap["in /cam received"] == "11"
    assert snap["in /cam rejected.bad_encoding"] == "1"
    assert float(snap["in /cam rate_hz"]) == 10.0
    assert float(snap["in /cam latency_ms.p95"]) == 10.0
    assert snap["out /out published"] == "1"
    assert float(snap["time inference ms.p95"]) == 40.0
    assert diag.total_rejected() == 1


def test_named_faults_raise_the_level_until_cleared():
    diag = NodeDiagnostics()
    assert diag.fault_messages() == [] and diag.worst_fault() is None
    diag.set_fault("export", WARN, "export not written: full")
    diag.set_fault("checkpoint", ERROR, "checkpoint not written: full")
    assert diag.fault_messages() == ["checkpoint: checkpoint not written: full", "export: export not written: full"]
    assert diag.worst_fault() == (ERROR, "checkpoint not written: full")
    diag.clear_fault("checkpoint")
    assert diag.fault_messages() == ["export: export not written: full"]
    assert diag.worst_fault() == (WARN, "export not written: full")


def test_warn_throttle_per_reason():
    throttle = WarnThrottle(5.0)
    assert throttle.allow("nan", now=0.0) == (True, 0)
    assert throttle.allow("nan", now=1.0) == (False, 0)
    assert throttle.allow("empty", now=1.0) == (True, 0)
    assert throttle.allow("nan", now=2.0) == (False, 0)
    assert throttle.allow("nan", now=6.0) == (True, 2)


def test_output_age_reported_per_output_topic():
    diag = NodeDiagnostics(clock=lambda: 0.0)
    for age_s in (0.010, 0.020, 0.030, 0.040):
        diag.published("/odom", age_s)
    diag.published("/markers")  # no header stamp: counted, no age
    snap = diag.snapshot()
    assert snap["out /odom published"] == "4"
    assert float(snap["out /odom age_ms.p50"]) == 25.0
    assert float(snap["out /odom age_ms.max"]) == 40.0
    assert 35.0 < float(snap["out /odom age_ms.p95"]) < 40.0
    assert snap["out /markers published"] == "1" and "out /markers age_ms.p50" not in snap


def test_output_age_removes_the_stamp_clock_offset():
    ages = InputAges(2.0, 10.0)
    assert ages.output_age_s(0, 5_000_000_000) is None  # no input yet: offset unknown
    # Bag stamps near 0 played on a node clock near 1000 s: the first scan sets the offset to 1000 s.
    ages.arrived("/scan", 1000_005_000_000, 5_000_000)
    ages.arrived("/image", 1000_102_000_000, 100_000_000)
    ages.arrived("/scan", 1000_300_000_000, 200_000_000)  # waited 100 ms in a queue
    assert abs(ages.output_age_s(100_000_000, 1000_150_000_000) - 0.050) < 1e-9
    assert abs(ages.output_age_s(200_000_000, 1000_350_000_000) - 0.150) < 1e-9
    assert ages.output_age_s(200_000_000, 0) == 0.0  # never negative
    ages.reset()  # a replay loop restarts the stamps: the offset is measured again
    assert ages.output_age_s(0, 2000_000_000_000) is None
    ages.arrived("/scan", 2000_000_000_000, 0)
    assert ages.output_age_s(0, 2000_010_000_000) == 0.010
