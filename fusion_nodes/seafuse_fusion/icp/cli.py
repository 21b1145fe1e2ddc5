"""`seafuse icp ...`: register two point cloud files, compare clouds.

seafuse icp register SOURCE TARGET [--init T.txt] [--voxel 0.25] --report out.json
seafuse icp distance SOURCE TARGET [--report out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from seafuse_common.paths import cli_output_path
from seafuse_fusion.icp.config import RegistrationConfig
from seafuse_fusion.icp.metrics import chamfer, cloud_to_cloud
from seafuse_fusion.icp.preprocess import CloudError
from seafuse_fusion.icp.registration import CloudRegistrar, read_cloud

HELP = "point cloud registration and odometry"


def add_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="icp_command", metavar="ACTION")
    reg = sub.add_parser("register", help="register SOURCE to TARGET (PLY/PCD), write a JSON report")
    reg.add_argument("source", type=Path, help="source cloud (PLY/PCD)")
    reg.add_argument("target", type=Path, help="target cloud (PLY/PCD)")
    reg.add_argument("--init", type=Path, help="initial 4x4 transform (text, source -> target)")
    reg.add_argument("--report", type=cli_output_path, help="write the JSON report here (else stdout)")
    reg.add_argument("--output", type=cli_output_path, help="write the aligned source cloud here (PLY/PCD)")
    reg.add_argument("--voxel", type=float, help="voxel size, metres (default from the config)")
    reg.add_argument("--max-distance", type=float, help="max correspondence distance, metres")
    reg.add_argument("--global-init", choices=("auto", "always", "never"), help="global initialisation mode")
    reg.set_defaults(func=run_register)
    dist = sub.add_parser("distance", help="Chamfer and cloud-to-cloud distance of SOURCE to TARGET")
    dist.add_argument("source", type=Path)
    dist.add_argument("target", type=Path)
    dist.add_argument("--report", type=cli_output_path)
    dist.set_defaults(func=run_distance)
    parser.set_defaults(func=lambda _args: (parser.print_help(), 2)[1])


def _config(args) -> RegistrationConfig:
    config = RegistrationConfig()
    if args.voxel is not None:
        config.preprocess.voxel_size = args.voxel
        config.preprocess.normal_radius = 3.0 * args.voxel
    if args.max_distance is not None:
        config.refine.max_correspondence_distance = args.max_distance
    if args.global_init is not None:
        config.global_init.mode = args.global_init
    from seafuse_common.config import validate

    validate(config)
    return config


def _load(path: Path) -> np.ndarray:
    if not path.is_file():
        raise CloudError(f"{path}: no such file")
    xyz = read_cloud(path)
    if len(xyz) == 0:
        raise CloudError(f"{path}: no points (unsupported or empty file)")
    return xyz


def _emit(report: dict, path: Path | None) -> None:
    text = json.dumps(report, indent=2)
    if path is None:
        print(text)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")
        print(f"report written to {path}", file=sys.stderr)


def run_register(args) -> int:
    try:
        source, target = _load(args.source), _load(args.target)
        init = np.loadtxt(args.init).reshape(4, 4) if args.init else None
        result = CloudRegistrar(_config(args)).register(source, target, init=init)
    except (CloudError, ValueError, OSError) as exc:
        print(f"seafuse icp register: {exc}", file=sys.stderr)
        return 2
    report = result.to_dict()
    report.update(source=str(args.source), target=str(args.target), init=None if init is None else init.tolist())
    aligned = source @ result.transformation[:3, :3].T + result.transformation[:3, 3]
    report["cloud_to_cloud"] = cloud_to_cloud(aligned, target).to_dict()
    if args.output:
        import open3d as o3d

        from seafuse_fusion.icp.preprocess import to_o3d

        o3d.io.write_point_cloud(str(args.output), to_o3d(aligned))
    _emit(report, args.report)
    return 0


def run_distance(args) -> int:
    try:
        source, target = _load(args.source), _load(args.target)
    except (CloudError, OSError) as exc:
        print(f"seafuse icp distance: {exc}", file=sys.stderr)
        return 2
    report = {"chamfer": chamfer(source, target), "cloud_to_cloud": cloud_to_cloud(source, target).to_dict()}
    _emit(report, args.report)
    return 0
