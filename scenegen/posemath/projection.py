"""Pinhole geometry in the OpenCV camera convention (x right, y down, z forward), numpy only:
what the cropper, the QA report and the BOP export all project with."""

from __future__ import annotations

import numpy as np


def project(K: np.ndarray, R: np.ndarray, t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates and depths of points (N, 3) at pose (R, t): (N, 3) [u, v, z]; pixel
    centres at integer coordinates."""
    pc = points @ R.T + t
    z = pc[:, 2]
    uv = (pc @ K.T)[:, :2] / z[:, None]
    return np.concatenate([uv, z[:, None]], axis=1)


def camera_centre(R_w2c: np.ndarray, t_w2c: np.ndarray) -> np.ndarray:
    """The camera's position in the world from its world-to-camera pose."""
    return -R_w2c.T @ t_w2c
