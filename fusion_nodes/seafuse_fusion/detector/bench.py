"""`make bench-detector`: RCF-Free vs ablations and baselines on held-out harbor scenes.

python -m seafuse_fusion.detector.bench [--out out/bench_detector.json] [--scenes N]

Same run, same frames: the shipped checkpoint, the ablation checkpoints found in
checkpoints/ablations/, the radar-only DBSCAN baseline, the calibration-dependent projection late
fusion and the calibration-dependent network (checkpoints/baselines/calibrated_lift.pt: the image
lifted into BEV with the extrinsics); the calibration-noise table (Gaussian rotation noise on the
extrinsics, as paper 003 Sec. 4.3.3 does, and on the real camera mounting at the paper's std and at
a 3x harsher one); an empty-radar run; latency; checkpoint size.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

import torch

from seafuse_fusion.detector.augment import paper_noise_std
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.dataset import generate_split, load_frames
from seafuse_fusion.detector.evaluate import evaluate_baseline, evaluate_model, perturbed_extrinsics, perturbed_frames
from seafuse_fusion.detector.gen_data import RECIPE
from seafuse_fusion.detector.infer import DEFAULT_CHECKPOINT, load_checkpoint

ABLATIONS = DEFAULT_CHECKPOINT.parent / "ablations"
CALIBRATED = DEFAULT_CHECKPOINT.parent / "baselines" / "calibrated_lift.pt"
"""The calibration-dependent network baseline: RCF-Free's layers, the image lifted with the extrinsics."""
NOISE_DEG = (0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
"""Noise levels of paper 003 Table 7, degrees."""
DEFAULT_OUT = Path(__file__).resolve().parents[3] / "out" / "bench_detector.json"


class TestFrames:
    """The test scenes at each network's input size: every network is evaluated on the same scenes and
    the same noise draws, its images rendered at its own resolution (the cache holds one folder per size)."""

    def __init__(self, scenes: int) -> None:
        self.scenes = scenes
        self._frames: dict[tuple[int, int], list[dict]] = {}

    def at(self, cfg: DetectorConfig) -> list[dict]:
        size = (cfg.model.image_width, cfg.model.image_height)
        if size not in self._frames:
            sized = DetectorConfig().with_image_size(*size)
            self._frames[size] = load_frames(generate_split("test", self.scenes, RECIPE["test"][1], cfg=sized))
        return self._frames[size]


def row(name: str, res: dict, base: dict) -> str:
    ratio = res["map_bev50"] / base["map_bev50"] if base["map_bev50"] > 0 else float("inf")
    ap = " ".join(f"{k}={v:5.1f}" for k, v in res["ap_per_class"].items())
    return (
        f"{name:<36} {res['map_bev50']:6.1f} {ratio:7.2f}x {res['miou_bev']:7.1f} {res.get('map_bev25', float('nan')):6.1f} "
        f"{res['ms_per_frame']:8.1f}   {ap}"
    )


def calibration_noise_table(model, cfg: DetectorConfig, test: TestFrames, clean: dict,
                            calibrated=None) -> tuple[list[str], dict]:  # fmt: skip
    """mAP_BEV@0.5 of RCF-Free, of the projection late fusion and (given) of the calibrated-lift network
    under per-axis Gaussian rotation noise, every level of NOISE_DEG, three protocols: on the extrinsic
    calibration only (paper 003 Sec. 4.3.3: per-axis std = level / 3, `paper_noise_std`; image and
    mounting untouched), on the real camera mounting with the paper's std (the image is what the
    rotated camera sees; the calibration stays nominal), and on the mounting with a 3x harsher std = level.
    `clean`: the noise-free mAP50 per method ('rcf_free', 'late_fusion_projection', 'calibrated_lift')."""
    lines = ["", "calibration noise, per-axis Gaussian roll/pitch/yaw; 'paper calib': on the extrinsics only, "
             "std = level/3 deg (paper 003 Sec. 4.3.3); 'paper mount': on the real camera mounting, same std; "
             "'std=level': on the mounting, std = level deg (3x harsher)",
             f"{'level deg':>9} {'protocol':>11} {'std deg':>8} {'RCF-Free mAP50':>15} {'delta':>7} "
             f"{'late fusion mAP50':>18} {'delta':>7}" + (f" {'calib. lift mAP50':>18} {'delta':>7}" if calibrated else "")]  # fmt: skip
    table: dict = {}
    protocols = (("paper calib", paper_noise_std, perturbed_extrinsics),
                 ("paper mount", paper_noise_std, perturbed_frames), ("std=level", float, perturbed_frames))  # fmt: skip
    calib_cfg = dataclasses.replace(calibrated.cfg, post=cfg.post) if calibrated is not None else None
    same_size = calib_cfg is not None and test.at(calib_cfg) is test.at(cfg)  # same frames: reuse each draw
    for protocol, std_of, perturb in protocols:
        table[protocol] = {}
        for level in NOISE_DEG:
            std = std_of(level)
            noisy = perturb(test.at(cfg), std, seed=123)  # one draw per frame, the same for every network
            res = {"rcf_free": evaluate_model(model, cfg, noisy)["map_bev50"] if std else clean["rcf_free"],
                   "late_fusion_projection": evaluate_baseline("late_fusion_projection", cfg, noisy)["map_bev50"]
                   if std else clean["late_fusion_projection"]}  # fmt: skip
            if calibrated is not None:
                noisy_calib = noisy if same_size else perturb(test.at(calib_cfg), std, seed=123)
                res["calibrated_lift"] = (
                    evaluate_model(calibrated, calib_cfg, noisy_calib)["map_bev50"] if std else clean["calibrated_lift"]
                )
            table[protocol][str(level)] = {"std_deg": std, **res}
            lines.append(f"{level:9.1f} {protocol:>11} {std:8.2f} "
                         + " ".join(f"{v:{15 if k == 'rcf_free' else 18}.1f} {v - clean[k]:+7.1f}" for k, v in res.items()))  # fmt: skip
    return lines, table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(DEFAULT_OUT))
    parser.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT))
    parser.add_argument("--scenes", type=int, default=RECIPE["test"][0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--previous", action="append", default=[], metavar="CKPT",
                        help="also evaluate this checkpoint (e.g. the one shipped before), decoded alike")  # fmt: skip
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    model, cfg, meta = load_checkpoint(args.checkpoint)
    test = TestFrames(args.scenes)
    frames = test.at(cfg)  # the shipped network's input size; the baselines see the same images
    results: dict = {"frames": len(frames), "threads": args.threads, "checkpoint": args.checkpoint, "meta": meta}
    base = evaluate_baseline("radar_dbscan", cfg, frames)
    models = {"RCF-Free (full)": model}
    for path in args.previous:
        models[f"previous: {Path(path).stem}"] = load_checkpoint(path)[0]
    for path in sorted(ABLATIONS.glob("*.pt")):
        models[f"ablation: {path.stem}"] = load_checkpoint(path)[0]
    lines = [f"{'method':<36} {'mAP50':>6} {'vs radar':>8} {'mIoU':>7} {'mAP25':>6} {'ms/frame':>8}   AP50 per class"]
    results["methods"] = {"radar_dbscan": base}
    lines.append(row("baseline: radar DBSCAN + box fit", base, base))
    late = evaluate_baseline("late_fusion_projection", cfg, frames)
    results["methods"]["late_fusion_projection"] = late
    lines.append(row("baseline: projection late fusion", late, base))
    calibrated = load_checkpoint(CALIBRATED)[0] if CALIBRATED.exists() else None
    if calibrated is not None:
        calib_cfg = dataclasses.replace(calibrated.cfg, post=cfg.post)
        res = evaluate_model(calibrated, calib_cfg, test.at(calib_cfg))
        results["methods"]["calibrated_lift"] = res
        lines.append(row("baseline: calibrated-lift network", res, base))
    for name, m in models.items():
        # One decoding for every model (the shipped checkpoint's), so the table compares networks.
        m_cfg = dataclasses.replace(m.cfg, post=cfg.post)
        res = evaluate_model(m, m_cfg, test.at(m_cfg))
        results["methods"][name] = res
        lines.append(row(name, res, base))
    # The shipped decoding without its last step (refine.py), to measure what the refinement gives.
    unrefined = dataclasses.replace(cfg, post=dataclasses.replace(cfg.post, radar_refine_classes=()))
    results["methods"]["RCF-Free no radar refinement"] = evaluate_model(model, unrefined, frames)
    lines.append(row("RCF-Free, no radar refinement", results["methods"]["RCF-Free no radar refinement"], base))
    empty = evaluate_model(model, cfg, frames, empty_radar=True)
    results["methods"]["RCF-Free empty radar"] = empty
    lines.append(row("RCF-Free, empty radar (camera only)", empty, base))
    clean = {
        "rcf_free": results["methods"]["RCF-Free (full)"]["map_bev50"],
        "late_fusion_projection": late["map_bev50"],
    }
    if calibrated is not None:
        clean["calibrated_lift"] = results["methods"]["calibrated_lift"]["map_bev50"]
    noise_lines, results["calibration_noise"] = calibration_noise_table(model, cfg, test, clean, calibrated)
    lines += noise_lines
    size_mb = os.path.getsize(args.checkpoint) / 2**20
    results["checkpoint_mb"] = size_mb
    lines += ["", f"checkpoint {size_mb:.2f} MB; latency {results['methods']['RCF-Free (full)']['ms_per_frame']:.1f} ms/frame "
              f"(batch 1, {args.threads} threads, encoder + network + NMS); {len(frames)} test frames"]  # fmt: skip
    print("\n".join(lines))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
