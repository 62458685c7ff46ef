"""The discretised viewing sphere: N = 80 and N = 168 viewpoints (paper, Sec. IV).

A viewpoint is a camera on the unit sphere around the model origin, looking at the origin,
stored as its model-to-camera rotation in the OpenCV camera frame (x right, y down, z forward).

Roll-0 reference: the image "up" direction (-y of the camera) is the projection of the model's
+Z axis onto the image plane. At the poles (view direction within 1e-6 of +-Z) the projection
vanishes and model +Y is used as "up" instead. Roll k rotates the camera by k * 90 degrees
about its optical axis (clockwise in the image as k grows, R = Rz(k * 90 deg) @ R_roll0).
Directions are ordered as generated below, rolls vary fastest: view = 4 * direction + roll.
"""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np

from .rotations import matrix_to_quat

PHI = (1.0 + 5.0 ** 0.5) / 2.0
N_ROLLS = 4
SUPPORTED = (80, 168)


def dodecahedron_vertices() -> np.ndarray:
    """The 20 vertices of a regular dodecahedron, unit length, (20, 3)."""
    v = [p for p in itertools.product((-1.0, 1.0), repeat=3)]
    for a, b in itertools.product((-1.0, 1.0), repeat=2):
        v.append((0.0, a / PHI, b * PHI))
        v.append((a / PHI, b * PHI, 0.0))
        v.append((a * PHI, 0.0, b / PHI))
    v = np.array(v)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def icosahedron_vertices() -> np.ndarray:
    """The 12 vertices of a regular icosahedron, unit length, (12, 3)."""
    v = []
    for a, b in itertools.product((-1.0, 1.0), repeat=2):
        v.append((0.0, a, b * PHI))
        v.append((a, b * PHI, 0.0))
        v.append((a * PHI, 0.0, b))
    v = np.array(v)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def subdivided_icosahedron_vertices() -> np.ndarray:
    """42 unit vertices: the icosahedron's 12 plus its 30 edge midpoints (faces split in 4)."""
    v = icosahedron_vertices()
    d = np.linalg.norm(v[:, None] - v[None], axis=2)
    edge = d[d > 1e-9].min()
    i, j = np.nonzero(np.triu(np.abs(d - edge) < 1e-6))
    mid = (v[i] + v[j]) / 2.0
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    return np.concatenate([v, mid])


def look_at_origin(direction: np.ndarray) -> np.ndarray:
    """Roll-0 model-to-camera rotation for a camera at unit `direction` looking at the origin."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z_c = -d
    up = np.array([0.0, 0.0, 1.0])
    if abs(d @ up) > 1.0 - 1e-6:
        up = np.array([0.0, 1.0, 0.0])
    up = up - (up @ z_c) * z_c
    up /= np.linalg.norm(up)
    y_c = -up
    x_c = np.cross(y_c, z_c)
    return np.stack([x_c, y_c, z_c])  # rows: camera axes in model coordinates


def roll_matrix(k: int) -> np.ndarray:
    a = k * np.pi / 2.0
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def directions(n_views: int) -> np.ndarray:
    if n_views == 80:
        return dodecahedron_vertices()
    if n_views == 168:
        return subdivided_icosahedron_vertices()
    raise ValueError(f"n_views must be one of {SUPPORTED}, got {n_views}")


@cache
def _view_sphere(n_views: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dirs = directions(n_views)
    R = np.stack([roll_matrix(k) @ look_at_origin(d) for d in dirs for k in range(N_ROLLS)])
    q = matrix_to_quat(R)
    d_rep = np.repeat(dirs, N_ROLLS, axis=0)
    for a in (R, q, d_rep):
        a.setflags(write=False)
    return R, q, d_rep


def view_rotations(n_views: int) -> np.ndarray:
    """(N, 3, 3) model-to-camera rotations of the views."""
    return _view_sphere(n_views)[0]


def view_quats(n_views: int) -> np.ndarray:
    """(N, 4) model-to-camera quaternions (w, x, y, z) of the views."""
    return _view_sphere(n_views)[1]


def view_directions(n_views: int) -> np.ndarray:
    """(N, 3) unit vectors from the model origin to each view's camera, model frame."""
    return _view_sphere(n_views)[2]


def views_table() -> dict[str, list]:
    """Columns of OUT/views.parquet for both view spheres."""
    cols: dict[str, list] = {"n_views": [], "view_index": [], "quat_m2c": [], "direction": []}
    for n in SUPPORTED:
        q, d = view_quats(n), view_directions(n)
        cols["n_views"] += [n] * n
        cols["view_index"] += list(range(n))
        cols["quat_m2c"] += q.tolist()
        cols["direction"] += d.tolist()
    return cols
