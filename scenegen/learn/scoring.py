"""How a pose network is scored, as the paper scores it (its section "Pose Estimation"): a
crop's best match is the smallest symmetry-aware d_rot between its pose and any of its top-k
views (k = 5 % of the views: 4 of 80, 8 of 168); R@t is the fraction of crops whose best
match is under t degrees, d_rot,avg the mean best match in degrees.

The chance level is exact: the same numbers for a scorer that ranks views at random, from
each crop's own distances (so a symmetric part, whose pose many views match, has a higher
chance level than an asymmetric one).
"""

from __future__ import annotations

import numpy as np

THRESHOLDS = (20, 40)


def top_k(n_views: int) -> int:
    """The paper's k: 5 % of the views (4 of 80, 8 of 168)."""
    return max(1, round(0.05 * n_views))


def best_match(scores: np.ndarray, dist_deg: np.ndarray, k: int) -> np.ndarray:
    """(N,) degrees: the smallest of each crop's distances `dist_deg` (N, V) among its `k`
    highest-scoring views (`scores` (N, V))."""
    scores, dist_deg = np.asarray(scores), np.asarray(dist_deg)
    top = np.argpartition(-scores, k - 1, axis=1)[:, :k]
    return np.take_along_axis(dist_deg, top, axis=1).min(axis=1)


def metrics(best_deg: np.ndarray) -> dict[str, float]:
    """{"R@20", "R@40": fractions, "d_rot_avg": degrees} of best matches; NaN when empty."""
    best_deg = np.asarray(best_deg, dtype=np.float64)
    if not len(best_deg):
        return {"R@20": float("nan"), "R@40": float("nan"), "d_rot_avg": float("nan"), "n": 0}
    out = {f"R@{t}": float((best_deg < t).mean()) for t in THRESHOLDS}
    out["d_rot_avg"] = float(best_deg.mean())
    out["n"] = int(len(best_deg))
    return out


def ceiling(dist_deg: np.ndarray) -> dict[str, float]:
    """The best `metrics` any scorer can reach: each crop's nearest view (the views are a
    grid: a pose between them is matched no closer)."""
    d = np.asarray(dist_deg, dtype=np.float64)
    return metrics(d.min(axis=1) if d.size else np.zeros(0))


def _comb(n: np.ndarray, k: int) -> np.ndarray:
    """C(n, k) for an array of n (0 where n < k), as float64 (exact for the sizes here)."""
    from scipy.special import comb

    return comb(np.asarray(n), k, exact=False)


def chance(dist_deg: np.ndarray, k: int) -> dict[str, float]:
    """The expected `metrics` of k views drawn uniformly without replacement per crop:
    P(best < t) = 1 - C(V - n_t, k) / C(V, k) with n_t the crop's views under t degrees, and
    E[best] = sum_i d_(i) C(V - i, k - 1) / C(V, k) over its sorted distances."""
    d = np.sort(np.asarray(dist_deg, dtype=np.float64), axis=1)
    n, V = d.shape
    if not n:
        return metrics(np.zeros(0))
    total = _comb(V, k)
    out = {}
    for t in THRESHOLDS:
        under = (d < t).sum(axis=1)
        out[f"R@{t}"] = float((1.0 - _comb(V - under, k) / total).mean())
    i = np.arange(1, V + 1)
    w = _comb(V - i, k - 1) / total  # P(the i-th smallest is the best of the k)
    out["d_rot_avg"] = float((d * w).sum(axis=1).mean())
    out["n"] = int(n)
    return out
