"""Symmetry-aware view labels (paper, Sec. III-B / IV).

For a ground-truth rotation r (model to camera, allocentric) and a symmetry group G, the
symmetry-aware distance to view v is min over g in G of d_rot(v, r g). Everything here is
linear algebra over quaternion dot products:

    w(v, r, s) = v . (r * s)  = r . Q(s, v)   with  Q(s, v)_i = (e_i * s) . v

so the distances of A rotations to V views under S group elements are one (A, 4) @ (4, V*S)
product. A continuous axis a is handled exactly, not sampled: over rot(a, phi),
max_phi |w| = sqrt(w(d)^2 + w(d * (0, a))^2) for each discrete coset d.
"""

from __future__ import annotations

import numpy as np

from .rotations import abs_dot_to_d_rot, quat_multiply
from .symmetry import SymmetryGroup
from .views import view_quats


def _q_matrix(s: np.ndarray, views: np.ndarray) -> np.ndarray:
    """(4, V * S) matrix with r @ Q = [v . (r * s)] for every view v and element s."""
    e = np.eye(4)
    m = quat_multiply(e[:, None, :], s[None, :, :])  # (4, S, 4): e_i * s
    q = np.einsum("isk,vk->ivs", m, views)  # (4, V, S)
    return q.reshape(4, -1)


def max_abs_dot(rots: np.ndarray, views: np.ndarray, g: SymmetryGroup) -> np.ndarray:
    """max over the group of |q_view . (q_rot * g)|: (A, 4), (V, 4) -> (A, V)."""
    rots = np.asarray(rots, dtype=np.float64)
    views = np.asarray(views, dtype=np.float64)
    n_v, n_d = len(views), len(g.discrete)
    w = (rots @ _q_matrix(g.discrete, views)).reshape(len(rots), n_v, n_d)
    if g.axis is None:
        return np.abs(w).max(axis=2)
    pure = np.concatenate([[0.0], g.axis])
    perp = quat_multiply(g.discrete, pure[None, :])  # d * (0, a)
    u = (rots @ _q_matrix(perp, views)).reshape(len(rots), n_v, n_d)
    return np.sqrt(w * w + u * u).max(axis=2)


def sym_d_rot(rots: np.ndarray, views: np.ndarray, g: SymmetryGroup) -> np.ndarray:
    """Symmetry-aware d_rot (radians), (A, 4) rotations x (V, 4) views -> (A, V)."""
    return abs_dot_to_d_rot(max_abs_dot(rots, views, g))


def sym_d_rot_sampled(rots: np.ndarray, views: np.ndarray, g: SymmetryGroup,
                      step_deg: float = 1.0) -> np.ndarray:
    """The same distance by brute force over the group sampled every `step_deg` (reference)."""
    s = g.sampled_quats(step_deg)
    w = (np.asarray(rots) @ _q_matrix(s, np.asarray(views))).reshape(len(rots), len(views), len(s))
    return abs_dot_to_d_rot(np.abs(w).max(axis=2))


def view_labels(rots: np.ndarray, g: SymmetryGroup, n_views: int,
                equal_tolerance_deg: float = 1.0) -> dict[str, np.ndarray]:
    """Labels of A allocentric rotations (A, 4) against the N-view sphere.

    Returns `dist_deg` (A, N) symmetry-aware d_rot in degrees, `nearest` (A,) and
    `equally_right` (A, N) bool: views within `equal_tolerance_deg` of each row's minimum.
    """
    dist = np.degrees(sym_d_rot(rots, view_quats(n_views), g))
    best = dist.min(axis=1, keepdims=True)
    return {
        "dist_deg": dist.astype(np.float32),
        "nearest": dist.argmin(axis=1),
        "equally_right": dist <= best + equal_tolerance_deg,
    }


def equivalent_view_pairs(g: SymmetryGroup, n_views: int, theta_deg: float) -> np.ndarray:
    """The paper's E_o(theta): pairs (i, j) of views whose symmetry-aware d_rot < theta.

    Returns a (K, 2) int array, i != j, both orders included.
    """
    q = view_quats(n_views)
    d = np.degrees(sym_d_rot(q, q, g))
    i, j = np.nonzero(d < theta_deg)
    keep = i != j
    return np.stack([i[keep], j[keep]], axis=1)
