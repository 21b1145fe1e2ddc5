"""Camera mounting perturbations: the image a rotated camera sees (training augmentation and the
calibration-noise evaluation of paper 003 Sec. 4.3.3)."""

from __future__ import annotations

import cv2
import numpy as np

PAPER_STD_PER_LEVEL = 1.0 / 3.0
"""Paper 003 Sec. 4.3.3: theta = x * n_range with x ~ N(0, sigma^2), sigma = 1/3 (the text extraction
reads "sigma = 13": a stacked fraction), so a noise level n_range in degrees is a per-axis std of
n_range / 3 and the level bounds the angle at 3 sigma ("noise within 0.5 degrees")."""


def paper_noise_std(level_deg: float) -> float:
    """Per-axis rotation std, degrees, of the paper's calibration-noise level `level_deg`."""
    return level_deg * PAPER_STD_PER_LEVEL


def rotation_noise(sigma_deg: float, rng: np.random.Generator) -> np.ndarray:
    """[3 x 3] rotation with Gaussian roll/pitch/yaw errors of std sigma_deg (paper 003 Sec. 4.3.3)."""
    rx, ry, rz = np.radians(rng.normal(0.0, sigma_deg, 3))
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mz @ my @ mx


def rotation_homography(camera_k: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """[3 x 3] image homography H = K R^T K^-1 of a camera rotated by `rot` about its centre (exact for a pure rotation)."""
    return camera_k @ rot.T @ np.linalg.inv(camera_k)


def rotate_camera(image: np.ndarray, camera_k: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The image a camera rotated by `rot` about its centre would see (warp by `rotation_homography`)."""
    return cv2.warpPerspective(image, rotation_homography(camera_k, rot), (image.shape[1], image.shape[0]),
                               flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip


def mount_jitter(image: np.ndarray, mask: np.ndarray, camera_k: np.ndarray, sigma_deg: float,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Image [H x W x 3] and class mask [H x W] as seen by the camera rotated by Gaussian roll/pitch/yaw
    noise of std sigma_deg; boxes and radar stay as they are (the world did not move, the mount did)."""
    rot = rotation_noise(sigma_deg, rng)
    h = rotation_homography(camera_k, rot)
    warped_mask = cv2.warpPerspective(mask, h, (mask.shape[1], mask.shape[0]), flags=cv2.INTER_NEAREST)
    return rotate_camera(image, camera_k, rot), warped_mask


def scene_rotation(angle_rad: float, camera_k: np.ndarray, ext_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The world turned by angle_rad about base_link z (a training augmentation): (Rz [3 x 3] for points
    and boxes in base_link, image homography [3 x 3] of what the camera then sees).

    The homography K R_cb^T Rz R_cb K^-1 is exact for a camera at the rotation axis; the Astyx camera
    sits 4 cm from the radar origin, so the parallax it ignores is below a pixel beyond 2 m.
    """
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    r_cb = np.asarray(ext_camera, np.float64)[:3, :3]
    return rz, rotation_homography(camera_k, r_cb.T @ rz.T @ r_cb)


def rotate_scene(frame: dict, angle_rad: float) -> dict:
    """image, mask, radar and boxes of a frame record (`dataset.load_frames` keys) with the world turned by
    angle_rad about base_link z (`scene_rotation`); the calibration is unchanged, as for a real turn."""
    rz, hom = scene_rotation(angle_rad, frame["camera_k"], frame["ext_camera"])
    image, mask = frame["image"], frame["mask"]
    size = (image.shape[1], image.shape[0])
    ext_radar = np.asarray(frame["ext_radar"], np.float64)
    radar = np.array(frame["radar"], np.float32, copy=True)
    base = radar[:, :3] @ ext_radar[:3, :3].T + ext_radar[:3, 3]
    radar[:, :3] = ((base @ rz.T) - ext_radar[:3, 3]) @ ext_radar[:3, :3]
    boxes = np.array(frame["boxes"], np.float32, copy=True)
    boxes[:, :3] = boxes[:, :3] @ rz.T.astype(np.float32)
    boxes[:, 6] += angle_rad
    return {**frame, "radar": radar, "boxes": boxes,
            "image": cv2.warpPerspective(image, hom, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
            "mask": cv2.warpPerspective(mask, hom, size, flags=cv2.INTER_NEAREST)}  # fmt: skip


def camera_projection(camera_k: np.ndarray, ext_camera: np.ndarray) -> np.ndarray:
    """[3 x 4] float32 P = K [R^T | -R^T t]: base_link points -> pixels, from the intrinsics K and the
    camera pose (R, t) in base_link (the extrinsic). Only the calibration-dependent baseline reads it."""
    rot, t = np.asarray(ext_camera, np.float64)[:3, :3], np.asarray(ext_camera, np.float64)[:3, 3]
    return (np.asarray(camera_k, np.float64) @ np.hstack([rot.T, -(rot.T @ t)[:, None]])).astype(np.float32)


def flipped_projection(projection: np.ndarray, width: int) -> np.ndarray:
    """The projection that goes with the left-right mirror augmentation (image columns u -> W - 1 - u,
    world y -> -y): P' = F_img P F_world, exact for any camera pose."""
    f_img = np.array([[-1.0, 0.0, width - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return (f_img @ np.asarray(projection, np.float64) @ np.diag([1.0, -1.0, 1.0, 1.0])).astype(np.float32)
