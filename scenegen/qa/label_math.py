"""QA's own label arithmetic, written apart from the writer's (posemath/, crops/rows.py) so
that a labelling bug there cannot pass QA by being recomputed with the same code.

Everything is rotation matrices here, where the writer works in quaternions:
- the allocentric rotation from the stored pose, with Rodrigues' formula for the rotation
  taking the ray through the object centre onto the optical axis (SPEC: "the egocentric one
  corrected by the rotation that takes the ray through the object centre onto the optical
  axis"); the writer uses scipy's rotation vectors;
- the symmetry group by closing the axis generators as matrices; a continuous axis is
  maximised over in closed form on the trace (the writer maximises a quaternion dot product);
- the distance of a rotation to a view, the paper's d_rot (half the angle of the relative
  rotation), from the relative rotation's trace.
The view spheres are the dataset's own views.parquet, what the trainer reads.
"""

from __future__ import annotations

import math

import numpy as np


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z), normalised here, -> (..., 3, 3) rotations."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def ray_to_axis(t: np.ndarray) -> np.ndarray:
    """(N, 3) object centres in the camera -> (N, 3, 3) the smallest rotations taking each
    ray onto +Z: R = I + [v]x + [v]x^2 / (1 + c), v = r x z, c = r . z (r in front: c > -1)."""
    r = np.asarray(t, dtype=np.float64)
    r = r / np.linalg.norm(r, axis=1, keepdims=True)
    v = np.stack([r[:, 1], -r[:, 0], np.zeros(len(r))], axis=1)  # r x (0, 0, 1)
    c = r[:, 2]
    vx = np.zeros((len(r), 3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx[:, 1, 0], vx[:, 2, 0], vx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return np.eye(3) + vx + vx @ vx / (1.0 + c)[:, None, None]


def allocentric_matrix(R_m2c: np.ndarray, t_m2c: np.ndarray) -> np.ndarray:
    return ray_to_axis(t_m2c) @ np.asarray(R_m2c, dtype=np.float64).reshape(-1, 3, 3)


def _axis_rotation(k: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [a for a in range(3) if a != k]
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def group(orders) -> tuple[np.ndarray, np.ndarray | None]:
    """(the finite part (G, 3, 3), the continuous axis or None) of the group with `orders`
    about X, Y, Z (0 = continuous): the closure of the finite axes' generators."""
    gens = [_axis_rotation(k, 2 * math.pi / int(o)) for k, o in enumerate(orders) if int(o) > 1]
    cont = [k for k, o in enumerate(orders) if int(o) == 0]
    elems, seen, frontier = [np.eye(3)], {_key(np.eye(3))}, [np.eye(3)]
    while frontier:
        nxt = []
        for a in frontier:
            for g in gens:
                m = a @ g
                if _key(m) not in seen:
                    seen.add(_key(m))
                    elems.append(m)
                    nxt.append(m)
        frontier = nxt
    return np.stack(elems), (np.eye(3)[cont[0]] if cont else None)


def _key(m: np.ndarray) -> tuple:
    return tuple(np.round(m, 5).ravel() + 0.0)


def view_distances_deg(R: np.ndarray, views: np.ndarray, orders) -> np.ndarray:
    """(N, 3, 3) rotations x (V, 3, 3) views -> (N, V): the smallest d_rot in degrees (half
    the angle of the relative rotation) between view v and R g over the group g. For g = d rot(a, phi):
    tr(V^T R d rot(a, phi)) = <V, X1> cos(phi) + <V, X2> sin(phi) + <V, X3> (1 - cos(phi)),
    X1 = R d, X2 = R d [a]x, X3 = R d a a^T, maximised over phi as p + sqrt(q^2 + s^2)."""
    finite, axis = group(orders)
    best = np.full((len(R), len(views)), -np.inf)
    for d in finite:
        X1 = R @ d
        tr1 = np.einsum("nij,vij->nv", X1, views)
        if axis is None:
            tr = tr1
        else:
            ax = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            tr2 = np.einsum("nij,vij->nv", X1 @ ax, views)
            tr3 = np.einsum("nij,vij->nv", X1 @ np.outer(axis, axis), views)
            tr = tr3 + np.hypot(tr1 - tr3, tr2)
        best = np.maximum(best, tr)
    return 0.5 * np.degrees(np.arccos(np.clip((best - 1.0) / 2.0, -1.0, 1.0)))
