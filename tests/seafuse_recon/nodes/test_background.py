"""BackgroundJob: one run at a time, a start during a run is refused and counted, join waits."""

import threading

from seafuse_recon.nodes.background import BackgroundJob


def test_a_start_while_running_is_skipped_and_counted_then_the_next_one_runs():
    release, runs = threading.Event(), []

    def task():
        runs.append(threading.current_thread().name)
        release.wait(10.0)

    job = BackgroundJob(task, name="recon_test_job")
    assert job.start() and job.running
    assert not job.start() and not job.start() and job.skipped == 2
    release.set()
    job.join(timeout=10.0)
    assert not job.running and runs == ["recon_test_job"]
    assert job.start()
    job.join(timeout=10.0)
    assert runs == ["recon_test_job", "recon_test_job"] and job.skipped == 2


def test_join_before_any_start_returns():
    BackgroundJob(lambda: None, name="idle").join(timeout=0.1)
