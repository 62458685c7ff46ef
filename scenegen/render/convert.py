"""OpenCV camera <-> Blender camera: the one place where the two conventions meet.

OpenCV: x right, y down, z forward (the stored poses). Blender: the camera looks down its -Z
with Y up, so camera axes differ by diag(1, -1, -1). Intrinsics map to Blender's lens and
sensor (horizontal or vertical fit by the longer side) and shift, with OpenCV pixel centres at
integer coordinates (the image centre is ((W - 1) / 2, (H - 1) / 2)).
"""

from __future__ import annotations

import numpy as np

CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0])
SENSOR_MM = 36.0


def opencv_to_blender_matrix_world(R_w2c: np.ndarray, t_w2c: np.ndarray) -> np.ndarray:
    """4x4 Blender camera `matrix_world` (camera to world) from OpenCV world-to-camera (R, t)."""
    R_w2c = np.asarray(R_w2c, dtype=np.float64).reshape(3, 3)
    t_w2c = np.asarray(t_w2c, dtype=np.float64).reshape(3)
    m = np.eye(4)
    m[:3, :3] = R_w2c.T @ CV_TO_BLENDER
    m[:3, 3] = -R_w2c.T @ t_w2c
    return m


def blender_matrix_world_to_opencv(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of `opencv_to_blender_matrix_world`: (R_w2c, t_w2c)."""
    m = np.asarray(m, dtype=np.float64)
    R_c2w = m[:3, :3] @ CV_TO_BLENDER
    R_w2c = R_c2w.T
    return R_w2c, -R_w2c @ m[:3, 3]


def opencv_to_blender_intrinsics(K: np.ndarray, width: int, height: int) -> dict:
    """Blender camera data settings (lens, sensor, shifts) reproducing K at width x height."""
    K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if abs(fx - fy) > 1e-6 * fx:
        raise ValueError("Blender cameras need square pixels (fx == fy)")
    size = max(width, height)
    fit = "HORIZONTAL" if width >= height else "VERTICAL"
    return {"sensor_fit": fit, "sensor_width": SENSOR_MM, "sensor_height": SENSOR_MM,
            "lens": fx * SENSOR_MM / size,
            "shift_x": ((width - 1) / 2.0 - cx) / size,
            "shift_y": (cy - (height - 1) / 2.0) / size}


def blender_intrinsics_to_opencv(lens: float, shift_x: float, shift_y: float, width: int,
                                 height: int, sensor_mm: float = SENSOR_MM) -> np.ndarray:
    size = max(width, height)
    f = lens * size / sensor_mm
    cx = (width - 1) / 2.0 - shift_x * size
    cy = (height - 1) / 2.0 + shift_y * size
    return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
