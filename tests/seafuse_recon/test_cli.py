"""`seafuse recon fit` on a dataset folder and on a shipped bag."""

import json
import subprocess

from tests.helpers import PYTHON, ROOT

SMALL = ["--set", "batch_rays=64", "--set", "sampler.num_samples=12", "--set", "field.num_levels=4",
         "--set", "mesh_resolution=12", "--set", "threads=1"]  # fmt: skip


def run_fit(data, tmp_path, *extra):
    report = tmp_path / "report.json"
    cmd = [PYTHON, "-m", "seafuse_ros.cli", "recon", "fit", str(data), "--seconds", "60", "--max-steps", "2",
           "--report", str(report), *SMALL, *extra]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(report.read_text())


def test_fit_dataset_folder_reports_and_exports(tiny_dataset, tmp_path):
    rep = run_fit(tiny_dataset, tmp_path, "--export", str(tmp_path / "exp"), "--checkpoint", str(tmp_path / "c.pt"))
    for key in ("psnr", "ssim", "train_seconds", "rays_per_second"):
        assert key in rep
    assert rep["steps"] == 2 and rep["psnr"] > 5 and rep["rays_per_second"] > 0
    assert (tmp_path / "exp" / "mesh.ply").is_file() and (tmp_path / "exp" / "cloud.ply").is_file()
    assert (tmp_path / "c.pt").is_file()


def test_a_capture_that_declares_its_box_trains_bounded_in_it(tiny_dataset, tmp_path):
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    for fr in meta["frames"]:
        fr["file_path"] = str(tiny_dataset / fr["file_path"])
        fr.pop("depth_file_path", None)
    data = tmp_path / "declared"
    data.mkdir()
    (data / "transforms.json").write_text(json.dumps({**meta, "aabb_scale": 4}))
    rep = run_fit(data, tmp_path)
    assert rep["preset"] == "bounded" and rep["scene_box"] == "declared (aabb_scale)"
    assert rep["config"]["sampler.occupancy_threshold"] == 0.3
    rep = run_fit(data, tmp_path, "--preset", "density")  # a preset given is kept
    assert rep["preset"] == "density" and rep["config"]["sampler.occupancy_threshold"] == 0.01
    rep = run_fit(tiny_dataset, tmp_path)
    assert rep["preset"] is None and rep["scene_box"] == "measured"


def test_fit_bag(tmp_path):
    rep = run_fit(ROOT / "bags" / "data" / "tidal_flat", tmp_path, "--preset", "full")
    assert rep["train_frames"] > 10 and rep["test_frames"] >= 2
    assert rep["psnr"] > 5 and rep["depth_error_m"] == rep["depth_error_m"]


def test_bad_data_dir_is_exit_2(tmp_path):
    cmd = [PYTHON, "-m", "seafuse_ros.cli", "recon", "fit", str(tmp_path), "--max-steps", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "transforms" in proc.stderr


def test_under_three_usable_views_is_exit_2(tiny_dataset, tmp_path):
    meta = json.loads((tiny_dataset / "transforms.json").read_text())
    meta["frames"] = [{"file_path": str(tiny_dataset / fr["file_path"]), "transform_matrix": fr["transform_matrix"]}
                      for fr in meta["frames"][:2]]  # fmt: skip
    meta["frames"] += [{**meta["frames"][0], "file_path": "missing.png"}]
    (tmp_path / "transforms.json").write_text(json.dumps(meta))
    cmd = [PYTHON, "-m", "seafuse_ros.cli", "recon", "fit", str(tmp_path), "--max-steps", "1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "2 usable frames of 3, need 3" in proc.stderr and "missing.png" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_preset_choices_are_the_shipped_presets():
    """The parser lists the presets by name (importing the profiles would slow every `seafuse` start): it must
    offer exactly `PRESETS`, so that a new profile cannot be left out of the CLI."""
    import argparse

    from seafuse_recon.cli import add_parser
    from seafuse_recon.config import PRESETS

    parser = argparse.ArgumentParser()
    add_parser(parser)
    fit = parser._subparsers._group_actions[0].choices["fit"]
    preset = next(a for a in fit._actions if a.dest == "preset")
    assert sorted(preset.choices) == sorted(PRESETS)
