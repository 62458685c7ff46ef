"""Rotations: quaternions (w, x, y, z, scalar first, everywhere), matrices, distances.

All functions are vectorised over leading axes. Angles are radians unless a name says `_deg`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    flat = q.reshape(-1, 4)
    m = Rotation.from_quat(flat[:, [1, 2, 3, 0]]).as_matrix()
    return m.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (w, x, y, z) with w >= 0."""
    m = np.asarray(m, dtype=np.float64)
    flat = m.reshape(-1, 3, 3)
    xyzw = Rotation.from_matrix(flat).as_quat()
    q = xyzw[:, [3, 0, 1, 2]]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(m.shape[:-2] + (4,))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (..., 4) quaternions (w, x, y, z), broadcasting."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def axis_angle_matrix(axis: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Rotation matrices about a unit axis by angle(s): (3,), (...) -> (..., 3, 3)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    angle = np.asarray(angle, dtype=np.float64)
    rotvec = angle[..., None] * axis
    return Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(angle.shape + (3, 3))


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """n rotation matrices uniform on SO(3) (normalised Gaussian quaternions)."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return quat_to_matrix(q)


def abs_dot_to_d_rot(abs_dot: np.ndarray) -> np.ndarray:
    """The paper's d_rot (radians) from |q_a . q_b|: 1/2 arccos(2 (q_a . q_b)^2 - 1)."""
    c = np.clip(abs_dot, 0.0, 1.0)
    return 0.5 * np.arccos(np.clip(2.0 * c * c - 1.0, -1.0, 1.0))


def d_rot(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Pairwise paper distance: (A, 4), (B, 4) -> (A, B) radians; half the geodesic angle."""
    dots = np.abs(np.asarray(qa, dtype=np.float64) @ np.asarray(qb, dtype=np.float64).T)
    return abs_dot_to_d_rot(dots)


def geodesic(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Pairwise geodesic angle on SO(3): (A, 4), (B, 4) -> (A, B) radians in [0, pi]."""
    return 2.0 * d_rot(qa, qb)


def nearest(q: np.ndarray, views: np.ndarray) -> np.ndarray:
    """Index of the nearest view (largest |dot|) for each rotation: (A, 4), (V, 4) -> (A,)."""
    return np.argmax(np.abs(np.asarray(q) @ np.asarray(views).T), axis=1)


def ray_alignment(t: np.ndarray) -> np.ndarray:
    """Smallest rotations taking the rays t (..., 3) onto the optical axis (0, 0, 1)."""
    t = np.asarray(t, dtype=np.float64)
    r = t / np.linalg.norm(t, axis=-1, keepdims=True)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(r, z)
    s = np.linalg.norm(axis, axis=-1)
    c = r @ z
    angle = np.arctan2(s, c)
    safe = np.where(s[..., None] > 1e-12, axis / np.maximum(s[..., None], 1e-300), 0.0)
    return Rotation.from_rotvec((safe * angle[..., None]).reshape(-1, 3)).as_matrix().reshape(
        t.shape[:-1] + (3, 3))


def allocentric(R_m2c: np.ndarray, t_m2c: np.ndarray) -> np.ndarray:
    """Allocentric rotation R_c @ R_m2c: what a crop centred on the object shows."""
    return ray_alignment(t_m2c) @ np.asarray(R_m2c, dtype=np.float64)
