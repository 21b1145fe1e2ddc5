"""bench-recon's bookkeeping: the time to a PSNR target from the evaluated checkpoints, and the
summary lines that compare it with the vanilla baseline (which may never reach it)."""

from seafuse_recon.bench import print_table, time_to_psnr


def _rows(pairs):
    return [{"budget_s": t, "psnr": p, "ssim": 0.5, "depth_error_m": 1.0, "rays_per_second": 100.0} for t, p in pairs]


def test_time_to_psnr_is_the_first_checkpoint_at_or_above_the_target():
    rows = _rows([(30.0, 25.2), (10.0, 20.9), (20.0, 23.2), (120.0, 28.2)])
    assert time_to_psnr(rows, 25.0) == 30.0
    assert time_to_psnr(rows, 28.0) == 120.0
    assert time_to_psnr(rows, 30.0) is None


def test_summary_bounds_the_ratio_when_the_baseline_never_reaches_the_target(capsys):
    hash_rows = _rows([(10.0, 21.0), (30.0, 25.2), (600.0, 29.3)])
    vanilla_rows = _rows([(30.0, 16.0), (600.0, 16.3)])
    entry = {
        "hash": hash_rows,
        "vanilla": vanilla_rows,
        "time_to_psnr_s": {
            "25dB": {"hash": time_to_psnr(hash_rows, 25.0), "vanilla": time_to_psnr(vanilla_rows, 25.0)}
        },
    }
    print_table({"scenes": {"tidal_flat": entry}, "peak_rss_bytes": 2**30})
    out = capsys.readouterr().out
    assert "time to 25dB: hash <= 30 s, vanilla > 600 s  (vanilla / hash > 20x)" in out
    assert "1.80" in out  # PSNR ratio hash / vanilla at 600 s: 29.3 / 16.3 (hash-only budgets print nan)


def test_summary_prints_every_pose_and_mesh_checkpoint(capsys):
    row = {"budget_s": 120.0, "steps": 275, "rpe_rot_deg_after": 0.1734, "rpe_trans_m_after": 0.2}
    pose = {"default": {"rpe_rot_deg_before": 1.38, "rpe_trans_m_before": 1.23, "rows": [row]}}
    mesh = [
        {
            "budget_s": b,
            "steps": n,
            "chamfer_l1_m": c,
            "chamfer_pct_extent": c / 1.3,
            "extent_m": 130.0,
            "chamfer_pct_extent_unculled": 1.5,
        }
        for b, n, c in ((120.0, 300, 1.5), (300.0, 750, 0.91))
    ]
    entry = {"hash": [], "vanilla": [], "time_to_psnr_s": {}, "pose": pose, "mesh": mesh}
    print_table({"scenes": {"tidal_flat": entry}, "peak_rss_bytes": 1})
    out = capsys.readouterr().out
    assert "pose RPE (default, 120 s, 275 steps) 1.38 -> 0.173 deg, 1.23 -> 0.200 m" in out
    assert "mesh Chamfer-L1 (120 s, 300 steps) 1.50 m = 1.15 % of 130 m" in out
    assert "mesh Chamfer-L1 (300 s, 750 steps) 0.91 m = 0.70 % of 130 m (without visibility culling 1.50 %)" in out


def test_quick_run_reports_what_it_measured(tmp_path, capsys):
    """The harness end to end on the synthetic scene (5 s budget, 1 thread): the JSON holds the measured
    checkpoint and the table prints those numbers, not others."""
    import json

    from seafuse_recon.bench import main

    out = tmp_path / "bench.json"
    assert main(["--quick", "--scenes", "synthetic", "--threads", "1", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    (row,) = report["scenes"]["synthetic"]["hash"]
    # 9 steps in 5 s on a loaded machine reach 13.6 dB (the budget is wall-clock time: asserted loosely).
    assert row["steps"] >= 1 and row["psnr"] >= 12.0 and row["rays_per_second"] > 0, row
    assert report["scenes"]["synthetic"]["test_views"] == 4 and report["peak_rss_bytes"] > 0
    table = capsys.readouterr().out
    assert f"{row['psnr']:6.2f}" in table and f"{row['rays_per_second']:8.0f}" in table, table


def test_throughput_times_every_implementation_of_the_step_against_the_pytorch_one(tmp_path, capsys):
    """Each ENCODINGS variant trains on the same frames; ratios are against the PyTorch float32 row, and
    the table prints them. (Which one is faster is the bench's measurement, not asserted here.)"""
    from seafuse_recon.bench import ENCODINGS, MAIN, load_scene, throughput

    train, _, _ = load_scene("synthetic", tmp_path)
    rows = throughput(train, MAIN, seconds=1.0, threads=1)
    assert list(rows) == list(ENCODINGS) and rows["pytorch fp32"]["ratio"] == 1.0
    assert all(r["steps"] >= 1 and r["rays_per_second"] > 0 for r in rows.values()), rows
    print_table({"scenes": {"fox": {"throughput": rows}}, "peak_rss_bytes": 1})
    out = capsys.readouterr().out
    assert (
        f"fox          rays/s fused + bf16 MLPs (default)  {rows['fused + bf16 MLPs (default)']['rays_per_second']:7.0f}"
        in out
    )
