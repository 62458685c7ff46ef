"""The camera rig (paper, Sec. IV) and pinhole geometry, OpenCV convention.

World: Z up, metres, table top z = 0. Camera frame: x right, y down, z forward. Extrinsics are
world-to-camera: x_cam = R_w2c @ x_world + t_w2c. Intrinsics K: fx = fy from the horizontal
field of view, principal point at the image centre ((W - 1) / 2, (H - 1) / 2) in the
convention where pixel (0, 0) has its centre at (0, 0).

Oblique cameras (default 15): height h ~ N(50, 10) cm, horizontal distance
rho ~ N(sqrt(mu^2 - h^2), 10) cm with mu = 75 cm, azimuth ~ U(0, 2 pi), looking at the table
origin, upright (image x horizontal). A draw with h < `min_height_m` or rho < `min_distance_m`
is rejected and redrawn (the camera would look along or under the table, or straight down
where "upright" is undefined). Overhead cameras (default 2): x, y ~ U(-5, 5) cm, height mu,
looking straight down, yaw ~ U(0, 2 pi).
"""

from __future__ import annotations

import math
from typing import TypedDict

import numpy as np

from ..config import CameraConfig
from ..posemath.projection import camera_centre, project  # noqa: F401 (re-exported)


class Camera(TypedDict):
    """One camera of a scene, as stored in specs and rows (OpenCV convention, row-major)."""

    index: int  # oblique first, then overhead
    kind: str  # "oblique" | "overhead"
    width: int
    height: int
    cam_K: list[float]  # 9
    cam_R_w2c: list[float]  # 9
    cam_t_w2c: list[float]  # 3


def intrinsics(width: int, height: int, hfov_deg: float) -> np.ndarray:
    f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera (R, t), OpenCV axes, camera at `eye` looking at `target`, upright
    (image x orthogonal to `up`, default world +Z)."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: viewing direction parallel to up; give another up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ eye


def overhead(eye: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera (R, t) looking straight down from `eye`, image x at angle `yaw`."""
    z = np.array([0.0, 0.0, -1.0])
    x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ np.asarray(eye, dtype=np.float64)


def sample_rig(rng: np.random.Generator, cfg: CameraConfig, width: int, height: int
               ) -> list[Camera]:
    """The scene's cameras as plain data (cam_K, cam_R_w2c, cam_t_w2c row-major lists)."""
    K = intrinsics(width, height, cfg.hfov_deg)
    cams = []
    for _ in range(cfg.n_oblique):
        while True:
            h = rng.normal(cfg.height_mean_m, cfg.height_std_m)
            rho_mean = math.sqrt(max(cfg.radius_mean_m ** 2 - h * h, 0.0))
            rho = rng.normal(rho_mean, cfg.distance_std_m)
            az = rng.uniform(0.0, 2.0 * math.pi)
            if h >= cfg.min_height_m and rho >= cfg.min_distance_m:
                break
        eye = np.array([rho * math.cos(az), rho * math.sin(az), h])
        R, t = look_at(eye, np.zeros(3))
        cams.append(camera_record(len(cams), "oblique", K, R, t, width, height))
    for _ in range(cfg.n_overhead):
        x, y = rng.uniform(-cfg.overhead_xy_m, cfg.overhead_xy_m, size=2)
        yaw = rng.uniform(0.0, 2.0 * math.pi)
        R, t = overhead(np.array([x, y, cfg.radius_mean_m]), yaw)
        cams.append(camera_record(len(cams), "overhead", K, R, t, width, height))
    return cams


def camera_record(index: int, kind: str, K: np.ndarray, R: np.ndarray, t: np.ndarray,
                  width: int, height: int) -> Camera:
    """The one place a camera record is built."""
    return {"index": index, "kind": kind, "width": int(width), "height": int(height),
            "cam_K": K.ravel().tolist(), "cam_R_w2c": R.ravel().tolist(),
            "cam_t_w2c": np.asarray(t).tolist()}


def camera_arrays(cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.asarray(cam["cam_K"]).reshape(3, 3), np.asarray(cam["cam_R_w2c"]).reshape(3, 3),
            np.asarray(cam["cam_t_w2c"]))
