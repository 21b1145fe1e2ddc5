"""A small Astyx HiRes2019 folder written from scratch (layout and formats as published), so the
reader, the importer and the detector's records are tested without the real data set."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

K = [[1817.98, 0.0, 1040.27], [0.0, 1816.84, 319.50], [0.0, 0.0, 1.0]]
CAMERA_TO_RADAR = [[0.0157, 0.0388, 0.9991, -0.0429], [-0.9984, -0.0542, 0.0178, -0.0019],
                   [0.0549, -0.9978, 0.0379, 0.0113], [0.0, 0.0, 0.0, 1.0]]  # fmt: skip
CARS = [(15.0, 2.0, 0.0, 0.0), (30.0, -4.0, 0.3, 1.5708)]
"""(x, y, z, yaw) of the two cars of every frame, metres / radians."""


def write_frame(root: Path, index: int, rng: np.random.Generator) -> None:
    name = f"{index:06d}"
    for folder in ("radar_6455", "camera_front", "calibration", "groundtruth_obj3d"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    cars = [(x + 0.5 * index, y, z, yaw) for x, y, z, yaw in CARS]
    points = [np.c_[rng.uniform(5, 60, (40, 1)), rng.uniform(-20, 20, (40, 1)), rng.normal(0, 1, (40, 2)),
                    rng.uniform(45, 60, (40, 1))]]  # fmt: skip
    for x, y, z, _ in cars:  # returns on the near face of each car
        points.append(np.c_[rng.normal(x - 2.0, 0.2, (25, 1)), rng.normal(y, 0.6, (25, 1)),
                            rng.normal(z, 0.3, (25, 1)), np.zeros((25, 1)), rng.uniform(60, 75, (25, 1))])  # fmt: skip
    rows = "\n".join(" ".join(f"{v:.6f}" for v in p) for p in np.concatenate(points))
    (root / "radar_6455" / f"{name}.txt").write_text(f"\nX Y Z V_r Mag\n{rows}\n")
    image = np.full((618, 2048, 3), 90, np.uint8)
    cv2.rectangle(image, (900, 300), (1100, 400), (40, 40, 200), -1)
    cv2.imwrite(str(root / "camera_front" / f"{name}.jpg"), image)
    sensors = [{"sensor_uid": "radar_6455", "calib_data": {"T_to_ref_COS": np.eye(4).tolist()}},
               {"sensor_uid": "camera_front", "calib_data": {"K": K, "T_to_ref_COS": CAMERA_TO_RADAR}}]  # fmt: skip
    (root / "calibration" / f"{name}.json").write_text(json.dumps({"sensors": sensors}))
    objects = [{"classname": "Car", "center3d": [x, y, z], "dimension3d": [4.4, 1.8, 1.5], "occlusion": i,
                "orientation_quat": [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]}
               for i, (x, y, z, yaw) in enumerate(cars)]  # fmt: skip
    objects.append({"classname": "Truck", "center3d": [40.0, 8.0, 1.0], "dimension3d": [9.0, 2.5, 3.0],
                    "occlusion": 0, "orientation_quat": [1.0, 0.0, 0.0, 0.0]})  # fmt: skip
    (root / "groundtruth_obj3d" / f"{name}.json").write_text(json.dumps({"objects": objects}))


def write_astyx_folder(root: Path, frames: int = 3, seed: int = 0) -> Path:
    """Frames 0..frames-1 under root (two cars and a truck each); returns root."""
    rng = np.random.default_rng(seed)
    for index in range(frames):
        write_frame(root, index, rng)
    return root
