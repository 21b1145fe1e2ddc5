"""`make bench-detector-real`: RCF-Free on real radar + camera frames (Astyx HiRes2019, CC BY-NC-SA 4.0).

python -m seafuse_fusion.detector.bench_real [--frames 240-299] [--out out/bench_detector_real.json]

One run, the same frames for every method: the shipped Astyx network; paper 003's ablations (no MAM,
no fusion module, camera only) and the radar-only network, each trained by the shipped recipe; the
radar DBSCAN + box fit; the calibration-dependent network (image features lifted into BEV with the
camera extrinsic). Then the calibration study (paper 003 Sec. 4.3.3 on real data): every axis of the
camera extrinsic off by +-level degrees (random sign per frame and axis), or its translation off by
+-level metres per axis. Two protocols: 'extrinsic' (the calibration a method is given is wrong; the
image is the real one) and 'mount' (the camera really turned: the image warped by the rotation, the
calibration nominal; rotations only, a shifted camera cannot be re-rendered from one image). Each
method's loss is against its own clean score. Last, end-to-end latency (JPEG decoding, radar
encoding, network, NMS) of the shipped network, median and p95.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from seafuse_bags.astyx import parse_frames
from seafuse_common.images import decode_image
from seafuse_common.paths import real_data_dir
from seafuse_fusion.detector.astyx_data import DEFAULT_CACHE, load_records
from seafuse_fusion.detector.augment import rotate_camera
from seafuse_fusion.detector.baselines import CarClusterBaseline
from seafuse_fusion.detector.evaluate import predict, score
from seafuse_fusion.detector.infer import ASTYX_CHECKPOINT, Detector, load_checkpoint
from seafuse_fusion.detector.model import RCFFree

FOLDER = ASTYX_CHECKPOINT.parent
NETWORKS = {
    "RCF-Free (shipped)": ASTYX_CHECKPOINT,
    "ablation: no MAM": FOLDER / "ablations" / "no_mam.pt",
    "ablation: no fusion module (concat)": FOLDER / "ablations" / "no_fusion.pt",
    "ablation: camera only": FOLDER / "ablations" / "camera_only.pt",
    "radar-only network": FOLDER / "ablations" / "radar_only.pt",
    "calibration-dependent: calibrated lift": FOLDER / "baselines" / "calibrated_lift.pt",
}
ROTATION_DEG = (0.5, 1.0, 2.0, 5.0)
SHIFT_M = (0.1, 0.2)
INPUT_SIZES = ((384, 112), (512, 152), (768, 232))
STUDIED = ("RCF-Free (shipped)", "calibration-dependent: calibrated lift")
DEFAULT_OUT = Path(__file__).resolve().parents[3] / "out" / "bench_detector_real.json"


def signed_offsets(count: int, magnitude: float, seed: int) -> np.ndarray:
    """[count x 3] offsets of exactly +-magnitude on every axis, random signs (seeded)."""
    return magnitude * np.random.default_rng(seed).choice([-1.0, 1.0], size=(count, 3))


def extrinsic_error(frames: list[dict], *, rot_deg: float = 0.0, shift_m: float = 0.0, seed: int = 0) -> list[dict]:
    """Frames whose camera extrinsic is off by +-rot_deg about every camera axis and +-shift_m along every
    base_link axis; image, radar and the real mounting unchanged."""
    rots = signed_offsets(len(frames), rot_deg, seed)
    shifts = signed_offsets(len(frames), shift_m, seed + 1)
    out = []
    for f, rot, shift in zip(frames, rots, shifts):
        ext = np.array(f["ext_camera"], np.float64, copy=True)
        ext[:3, :3] = ext[:3, :3] @ Rotation.from_euler("xyz", rot, degrees=True).as_matrix()
        ext[:3, 3] += shift
        out.append({**f, "ext_camera": ext.astype(np.float32)})
    return out


def mount_error(frames: list[dict], *, rot_deg: float, seed: int = 0) -> list[dict]:
    """Frames whose camera really turned by +-rot_deg about every axis: the image is what it then sees."""
    rots = signed_offsets(len(frames), rot_deg, seed)
    return [{**f, "image": rotate_camera(f["image"], f["camera_k"], Rotation.from_euler("xyz", r, degrees=True).as_matrix())}
            for f, r in zip(frames, rots)]  # fmt: skip


def end_to_end_ms(detector: Detector, root: Path, frames: list[dict]) -> dict[str, float]:
    """ms per frame from the JPEG bytes and the radar array to the boxes, batch 1 (the JPEG decoded as the
    node decodes compressed input: at the scale that covers the network input): 'median', 'p95' and the
    median of each stage ('decode', 'inputs', 'network', 'boxes'; `Detector.detect` timings), after one
    untimed call."""
    times, stages, size = [], [], (detector.cfg.model.image_width, detector.cfg.model.image_height)
    detector.detect(frames[0]["image"], frames[0]["radar"])  # untimed warm-up: a running node is warm
    for f in frames:
        jpeg = np.fromfile(root / "camera_front" / f"{f['index']:06d}.jpg", np.uint8)
        stage: dict[str, float] = {}
        t0 = time.perf_counter()
        rgb = decode_image(jpeg, min_size=size)[:, :, ::-1]
        stage["decode"] = time.perf_counter() - t0
        detector.detect(rgb, f["radar"], timings=stage)
        times.append(1000 * (time.perf_counter() - t0))
        stages.append(stage)
    out = {"median": float(np.median(times)), "p95": float(np.percentile(times, 95))}
    return out | {k: 1000 * float(np.median([s[k] for s in stages])) for k in ("decode", "inputs", "network", "boxes")}


def input_size_latency(cfg, root: Path, frames: list[dict]) -> dict[str, float]:
    """Median end-to-end ms of the shipped architecture at each network input size (same aspect as 2048 x 618),
    untrained and thresholded above any score so that every size does the same (no) NMS work."""
    out = {}
    for width, height in INPUT_SIZES:
        sized = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, image_width=width, image_height=height),
                                    post=dataclasses.replace(cfg.post, score_threshold=1.0))  # fmt: skip
        torch.manual_seed(0)
        out[f"{width}x{height}"] = end_to_end_ms(Detector(RCFFree(sized), sized), root, frames)["median"]
    return out


class FramesBySize:
    """The scored frames loaded once per network input size: every network sees the image at its own size."""

    def __init__(self, root: Path, indices: list[int], *, cache: Path | None = DEFAULT_CACHE) -> None:
        self.root, self.indices, self.cache, self.skipped = root, indices, cache, []
        self._by_size: dict[tuple[int, int], list[dict]] = {}

    def of(self, cfg) -> list[dict]:
        """The frames with the image resized to cfg's model.image_width x image_height."""
        size = (cfg.model.image_width, cfg.model.image_height)
        if size not in self._by_size:
            self._by_size[size], self.skipped = load_records(self.root, self.indices, cfg, cache=self.cache)
        return self._by_size[size]


def row(name: str, res: dict, clean: dict | None = None) -> str:
    diff = res["ap_bev50_by_difficulty"]["car"]
    delta = f"{res['map_bev50'] - clean['map_bev50']:+7.1f}" if clean else " " * 7
    return (f"{name:<42} {res['map_bev50']:6.1f} {delta} {diff['easy']:6.1f} {diff['moderate']:6.1f} "
            f"{diff['hard']:6.1f} {res['ap3d50']['car']:6.1f} {res['map_bev25']:6.1f}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="", help="Astyx folder (default $SEAFUSE_DATA/astyx_hires2019)")
    parser.add_argument("--frames", default="240-299", help="frames to score (default: the validation frames)")
    parser.add_argument("--out", default=str(DEFAULT_OUT))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--figures", default="", help="also draw the BEV and calibration figures into this folder")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    root = Path(args.data) if args.data else real_data_dir() / "astyx_hires2019"
    if not (root / "radar_6455").is_dir():
        print(f"bench-detector-real: no Astyx HiRes2019 folder at {root} (set SEAFUSE_DATA)")
        return 2
    models = {name: load_checkpoint(path)[:2] for name, path in NETWORKS.items() if path.exists()}
    _, cfg = models["RCF-Free (shipped)"]
    sized_frames = FramesBySize(root, parse_frames(args.frames))
    frames = sized_frames.of(cfg)
    results = {"frames": args.frames, "scored_frames": len(frames), "skipped": sized_frames.skipped, "methods": {}}
    # Timed first, as in a node process that holds one network, before the other networks' batch predictions.
    ms = end_to_end_ms(Detector(*models["RCF-Free (shipped)"]), root, frames)
    results["ms_per_frame"], results["ms_per_frame_p95"], results["ms_by_stage"] = ms["median"], ms["p95"], ms
    results["ms_by_input_size"] = input_size_latency(cfg, root, frames[:20])
    header = (f"{'method':<42} {'AP50':>6} {'':>7} {'easy':>6} {'mod.':>6} {'hard':>6} {'AP3D':>6} {'AP25':>6}"
              "   (car AP_BEV@0.5 %, difficulty by occlusion; AP_3D@0.5; AP_BEV@0.25)")  # fmt: skip
    lines = [header]
    for name, (model, m_cfg) in models.items():
        res = score(predict(model, m_cfg, sized_frames.of(m_cfg)), frames, m_cfg)
        results["methods"][name] = res
        lines.append(row(name, res))
    cluster = CarClusterBaseline()
    res = score([cluster.detect(f["radar"], f["ext_radar"]) for f in frames], frames, cfg, miou_score=0.3)
    results["methods"]["radar DBSCAN + box fit"] = res
    lines.append(row("radar DBSCAN + box fit", res))
    radar_only = max(v["map_bev50"] for k, v in results["methods"].items() if k.startswith("radar"))
    shipped = results["methods"]["RCF-Free (shipped)"]["map_bev50"]
    lines.append(f"radar + camera over the best radar-only method: {shipped - radar_only:+.1f} points")
    lines += ["", "calibration study: loss against each method's own clean AP_BEV@0.5"]
    studied = {k: models[k] for k in STUDIED if k in models}
    results["calibration"] = calibration_study(studied, sized_frames, results, lines)
    lines += ["", f"RCF-Free end to end (JPEG decode, radar encoding, network, NMS): {ms['median']:.1f} ms median, "
              f"{ms['p95']:.1f} ms p95 per frame, batch 1, {args.threads} threads; {len(frames)} frames {args.frames}",
              "  stage medians: " + ", ".join(f"{k} {ms[k]:.1f}" for k in ("decode", "inputs", "network", "boxes"))
              + " ms (decode: the JPEG at the network's scale; inputs: resize and radar encoding; boxes: decoding, NMS)"]  # fmt: skip
    lines += ["network input size (the 2048 x 618 image resized), end to end without boxes (untrained weights, so "
              "no NMS work): " + ", ".join(f"{k} {v:.1f} ms" for k, v in results["ms_by_input_size"].items())]  # fmt: skip
    print("\n".join(lines))
    if args.figures:
        draw_figures(Path(args.figures), models["RCF-Free (shipped)"], frames, results)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


def calibration_study(models: dict, sized_frames: FramesBySize, results: dict, lines: list[str]) -> dict:
    """AP_BEV@0.5 of each model under every perturbation (module docstring); appends table lines."""
    names = list(models)
    lines.append(f"{'protocol':<10} {'error':>10} " + " ".join(f"{n[:30]:>30} {'delta':>6}" for n in names))
    cases = [("extrinsic", f"{d} deg", dict(rot_deg=d)) for d in ROTATION_DEG]
    cases += [("extrinsic", f"{m} m", dict(shift_m=m)) for m in SHIFT_M]
    cases += [("mount", f"{d} deg", dict(rot_deg=d)) for d in ROTATION_DEG]
    table: dict = {}
    for protocol, label, kwargs in cases:
        perturb = extrinsic_error if protocol == "extrinsic" else mount_error
        noisy_by_size: dict[tuple[int, int], list[dict]] = {}  # the image warp once per input size, not per model
        cells = []
        for name, (model, cfg) in models.items():
            size = (cfg.model.image_width, cfg.model.image_height)
            if size not in noisy_by_size:
                noisy_by_size[size] = perturb(sized_frames.of(cfg), seed=123, **kwargs)
            noisy = noisy_by_size[size]
            ap = score(predict(model, cfg, noisy), noisy, cfg)["map_bev50"]
            clean = results["methods"][name]["map_bev50"]
            table.setdefault(protocol, {}).setdefault(label, {})[name] = {"map_bev50": ap, "delta": ap - clean}
            cells.append(f"{ap:30.1f} {ap - clean:+6.1f}")
        lines.append(f"{protocol:<10} {label:>10} " + " ".join(cells))
    return table


def draw_figures(folder: Path, shipped: tuple, frames: list[dict], results: dict) -> None:
    """detector_real_bev.png (three frames: radar returns, ground truth, detections with score >= 0.3) and
    detector_real_calibration.png (AP_BEV@0.5 against the rotation error, both protocols)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    from seafuse_fusion.detector.dataset import gt_boxes
    from seafuse_fusion.detector.geometry import corners

    folder.mkdir(parents=True, exist_ok=True)
    model, cfg = shipped
    picks = [frames[i] for i in np.linspace(0, len(frames) - 1, 3).round().astype(int)]
    fig, axes = plt.subplots(1, 3, figsize=(13, 6.5))
    for ax, f, pred in zip(axes, picks, predict(model, cfg, picks)):
        ax.scatter(-f["radar"][:, 1], f["radar"][:, 0], s=1.5, c="0.6", lw=0)
        for boxes, colour in ((gt_boxes(f["boxes"]), "tab:green"), (pred.select(pred.score >= 0.3), "tab:red")):
            for poly in corners(boxes.bev):
                ax.add_patch(Polygon(poly[:, ::-1] * [-1, 1], fill=False, ec=colour, lw=1.3))
        half = np.radians(cfg.model.nominal_hfov_deg) / 2
        ax.plot([-cfg.grid.x_max * np.tan(half), 0, cfg.grid.x_max * np.tan(half)], [cfg.grid.x_max, 0, cfg.grid.x_max],
                ":", c="0.3", lw=0.8)  # fmt: skip
        ax.set(xlim=(-cfg.grid.y_half, cfg.grid.y_half), ylim=(0, cfg.grid.x_max), aspect="equal",
               title=f"frame {f['index']:06d}", xlabel="-y (m, right)", ylabel="x (m, forward)")  # fmt: skip
    fig.suptitle("Astyx HiRes2019 (CC BY-NC-SA 4.0): radar returns (grey), ground-truth cars (green), "
                 "RCF-Free score >= 0.3 (red), camera FOV (dotted)")  # fmt: skip
    fig.tight_layout()
    fig.savefig(folder / "detector_real_bev.png", dpi=80)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for protocol, style in (("extrinsic", "-"), ("mount", "--")):
        for name in STUDIED:
            if name not in results["methods"]:
                continue
            levels = [0.0, *ROTATION_DEG]
            aps = [results["methods"][name]["map_bev50"]]
            aps += [results["calibration"][protocol][f"{d} deg"][name]["map_bev50"] for d in ROTATION_DEG]
            ax.plot(levels, aps, style, marker="o", label=f"{name.split(':')[-1].strip()}, {protocol}")
    ax.set(xlabel="camera rotation error per axis (deg)", ylabel="car AP_BEV@0.5 (%)",
           title="Astyx validation frames: AP against the camera's rotation error")  # fmt: skip
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(folder / "detector_real_calibration.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
