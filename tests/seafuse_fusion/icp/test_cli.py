"""`seafuse icp register` on the real pair writes the documented report; bad input exits 2."""

import json

import numpy as np

from seafuse_fusion.icp import se3
from tests.helpers import data_path, real_data, start_process

PAIR = data_path("small_gicp")


def test_register_real_pair_writes_report(tmp_path):
    real_data("small_gicp/source.ply")
    init = tmp_path / "init.txt"
    np.savetxt(init, np.eye(4))
    report = tmp_path / "out.json"
    args = [
        "register",
        str(PAIR / "source.ply"),
        str(PAIR / "target.ply"),
        "--init",
        str(init),
        "--report",
        str(report),
    ]
    proc = start_process(["seafuse", "icp", *args])
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    data = json.loads(report.read_text())
    for key in ("transform", "fitness", "inlier_rmse", "converged", "runtime_s", "covariance", "rmse_curve"):
        assert key in data, key
    dist, angle = se3.pose_error(np.array(data["transform"]), np.loadtxt(PAIR / "T_target_source.txt"))
    assert dist < 0.05 and angle < 2.5
    assert data["converged"] is True and 0.9 < data["fitness"] <= 1.0


def test_missing_file_is_a_clear_error(tmp_path):
    proc = start_process(["seafuse", "icp", "register", str(tmp_path / "no.ply"), str(tmp_path / "no2.ply")])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    assert "no such file" in out and "Traceback" not in out
