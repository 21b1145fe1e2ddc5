"""NodeDiagnostics counters and the per-reason warning throttle."""

from seafuse_bags.diagnostics import NodeDiagnostics, WarnThrottle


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


def test_warn_throttle_per_reason():
    throttle = WarnThrottle(5.0)
    assert throttle.allow("nan", now=0.0) == (True, 0)
    assert throttle.allow("nan", now=1.0) == (False, 0)
    assert throttle.allow("empty", now=1.0) == (True, 0)
    assert throttle.allow("nan", now=2.0) == (False, 0)
    assert throttle.allow("nan", now=6.0) == (True, 2)
