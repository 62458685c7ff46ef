"""Rotational symmetry of a model, estimated from its own surface.

The rule (README, "Symmetry from the geometry"): a rotation is a symmetry of a model when at
most `symmetry_outlier_fraction` (0.5%) of its surface moves farther than
`symmetry_tolerance` (0.5% of the diameter) from the surface, and nothing moves farther than
`symmetry_outlier_max_move` (1.5%, about 2 crop pixels), so a small visible feature of any
area breaks it. 0.5% of the diameter is about
half a pixel of a 128 px crop (the crop spans the object's box plus a 20% margin), so a
symmetry is what a camera cannot tell apart at crop resolution: a 48-sided "cylinder" counts
as round, a helical thread whose pitch is several pixels does not, two bolt holes in a
40-tooth gear break its 40-fold symmetry to 2-fold.

How:
- The centre: the area-weighted centroid of the surface, exact from the triangles. Every
  symmetry of the surface fixes it, so it lies on every symmetry axis.
- Candidate axes: eigenvectors of the surface's second-moment tensor (exact from the
  triangles). A symmetry axis of order >= 3 makes the tensor degenerate in the plane
  orthogonal to it, so a unique eigenvector is the candidate main axis and its 2-fold
  perpendicular axes are searched by angle in that plane. A fully degenerate tensor (a cube,
  a sphere) adds the dominant face normals and the source axes as candidates.
- The order of an axis: infinite when rotations by several unrelated angles are all
  symmetries; else the largest N <= `symmetry_max_order` such that every rotation by
  2 pi k / N is a symmetry, and 2 pi / N is one at half the tolerance too (so a near miss
  cannot pose as a generator).
- The frame: Z is the axis of highest order, X a 2-fold axis orthogonal to it where there is
  one; the triple must form a valid group (`posemath.symmetry.is_valid`). A frame within
  1 degree of the source axes (up to a signed permutation) snaps to them exactly.

Distances are point-to-surface, approximated from a dense seeded sample with normals: for
the k nearest samples, the distance to the sample's tangent plane combined with how far
outside the sample's patch the point is. A point farther than `_FAR` (5%) of the diameter
from every sample reads as that far: the search stops there (a far query visits most of the
tree, 3 to 4x the time of a near one), and every limit the rule compares with is below it.
Everything is seeded: same mesh, same answer.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import permutations, product

import numpy as np
from scipy.spatial import cKDTree

from ..config import CatalogConfig
from ..posemath.rotations import axis_angle_matrix
from ..posemath.symmetry import INF, frame_key, is_valid, order_rank, orders_to_ints

# unrelated angles (degrees): all symmetries -> a surface of revolution
_INF_ANGLES = (7.3, 23.9, 47.1, 91.7, 137.5, 173.3)
_SNAP_DEG = 1.0
_DEGENERATE = 1e-3  # relative eigenvalue gap below which two moments count as equal
_TIE = 0.25  # best coarse half-turn score above which no perpendicular 2-fold is searched for
_FAR = 0.05  # distances beyond this fraction of the diameter are capped to it (module doc)


@dataclass
class SymmetryEstimate:
    orders: tuple  # about the estimated frame's X, Y, Z; INF for a continuous axis
    rotation: np.ndarray  # (3, 3) rows: the frame's X, Y, Z axes in the input mesh's frame
    origin: np.ndarray  # (3,) a point on every symmetry axis, input frame
    residuals: dict = field(default_factory=dict)  # per axis: what was measured
    note: str = ""

    @property
    def orders_int(self) -> list[int]:
        return orders_to_ints(self.orders)

    def transform(self) -> np.ndarray:
        """4x4 taking input-frame points to the symmetry frame: x' = R (x - origin)."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = -self.rotation @ self.origin
        return T


class _Surface:
    """Seeded samples of a mesh surface and approximate point-to-surface distances."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, n_dense: int, n_query: int,
                 seed: int = 0, n_edge: int = 0):
        v = np.asarray(vertices, dtype=np.float64)
        tri = v[np.asarray(faces)]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(cross, axis=1)
        keep = area2 > 0
        tri, cross, area2 = tri[keep], cross[keep], area2[keep]
        self.tri = tri
        self.areas = area2 / 2.0
        self.normals = cross / area2[:, None]
        self.area = float(self.areas.sum())
        rng = np.random.default_rng(seed)
        self.dense, dense_faces = self._sample(rng, n_dense)
        self.dense_normals = self.normals[dense_faces]
        self.query, _ = self._sample(rng, n_query)
        self.n_area = len(self.query)
        if n_edge:
            edges = self._edge_samples(v, np.asarray(faces), rng, n_edge)
            self.query = np.vstack([self.query, edges])
        self.tree = cKDTree(self.dense)
        self.patch = math.sqrt(self.area / n_dense)  # spacing of the dense samples

    def _sample(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        f = rng.choice(len(self.tri), size=n, p=self.areas / self.area)
        r1, r2 = rng.random(n), rng.random(n)
        s = np.sqrt(r1)
        a, b, c = self.tri[f, 0], self.tri[f, 1], self.tri[f, 2]
        pts = (1 - s)[:, None] * a + (s * (1 - r2))[:, None] * b + (s * r2)[:, None] * c
        return pts, f

    @staticmethod
    def _edge_samples(v: np.ndarray, faces: np.ndarray, rng: np.random.Generator, n: int,
                      crease_deg: float = 30.0) -> np.ndarray:
        """Up to `n` points on the sharp edges (faces meeting at more than `crease_deg`, and
        open boundaries), spread by length: the rims of holes, sockets, keyways and teeth,
        which area samples can miss where a feature is a small part of the surface."""
        import trimesh

        m = trimesh.Trimesh(v, faces, process=False)
        sharp = m.face_adjacency_edges[m.face_adjacency_angles > np.radians(crease_deg)]
        edges = np.sort(m.edges, axis=1)
        boundary = edges[trimesh.grouping.group_rows(edges, require_count=1)]
        segs = np.concatenate([sharp.reshape(-1, 2), boundary.reshape(-1, 2)]).astype(np.int64)
        if not len(segs):
            return np.empty((0, 3))
        a, b = v[segs[:, 0]], v[segs[:, 1]]
        length = np.linalg.norm(b - a, axis=1)
        if length.sum() <= 0:
            return np.empty((0, 3))
        pick = rng.choice(len(segs), size=n, p=length / length.sum())
        t = rng.random(n)[:, None]
        return a[pick] + t * (b[pick] - a[pick])

    def distances(self, pts: np.ndarray, k: int = 4, far: float = np.inf) -> np.ndarray:
        """Distance of each point to the surface; `far` and beyond read as `far`."""
        d, i = self.tree.query(pts, k=k, distance_upper_bound=far)
        missing = ~np.isfinite(d)
        i = np.minimum(i, len(self.dense) - 1)  # a missing neighbour's index is len(dense)
        diff = pts[:, None, :] - self.dense[i]
        plane = np.abs(np.einsum("nkj,nkj->nk", diff, self.dense_normals[i]))
        lateral = np.sqrt(np.maximum(d * d - plane * plane, 0.0))
        out = np.sqrt(plane * plane + np.maximum(lateral - self.patch, 0.0) ** 2)
        out[missing] = far
        return np.minimum(out.min(axis=1), far)

    def centroid(self) -> np.ndarray:
        return (self.areas[:, None] * self.tri.mean(axis=1)).sum(axis=0) / self.area

    def second_moments(self, c: np.ndarray) -> np.ndarray:
        """Exact area-weighted integral of (x - c)(x - c)^T over the surface."""
        t = self.tri - c
        s = t.sum(axis=1)
        m = np.einsum("fij,fik->fjk", t, t) + np.einsum("fj,fk->fjk", s, s)
        return (self.areas[:, None, None] * m).sum(axis=0) / 12.0

    def dominant_normals(self, n: int = 6) -> list[np.ndarray]:
        """Directions of the largest flat areas (face normals, sign-folded, clustered)."""
        nrm = self.normals * np.where(self.normals[:, [2]] < 0, -1.0, 1.0)
        key = np.round(nrm, 2)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        weight = np.bincount(inv.ravel(), weights=self.areas)
        out = []
        for g in np.argsort(weight)[::-1][:n]:
            m = inv.ravel() == g
            d = (nrm[m] * self.areas[m, None]).sum(axis=0)
            out.append(d / np.linalg.norm(d))
        return out


class _Estimator:
    def __init__(self, vertices, faces, cfg: CatalogConfig):
        self.cfg = cfg
        self.surf = _Surface(vertices, faces, cfg.symmetry_dense_samples, cfg.symmetry_samples,
                             n_edge=cfg.symmetry_edge_samples)
        v = np.asarray(vertices, dtype=np.float64)
        self.diameter = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        self.tol = cfg.symmetry_tolerance * self.diameter
        # the cap on distances: above every limit the rule compares with
        self.far = max(_FAR, 2 * cfg.symmetry_outlier_max_move,
                       2 * cfg.symmetry_tolerance) * self.diameter
        self.c = self.surf.centroid()
        self.q = self.surf.query
        self.q_coarse = self.q[: max(200, self.surf.n_area // 8)]
        self.tests = 0
        self.floor: float | None = None  # identity's outliers at half the tolerance

    # ---- one rotation ------------------------------------------------------------------
    def outliers(self, R: np.ndarray, coarse: bool = False, tol: float | None = None) -> float:
        """Fraction of surface samples that rotation R about the centre moves off the surface."""
        return self.moves(R, coarse, tol)[0]

    def moves(self, R: np.ndarray, coarse: bool = False, tol: float | None = None
              ) -> tuple[float, float]:
        """(fraction of surface samples that rotation R about the centre moves farther than
        the tolerance from the surface, the farthest any sample moves from it as a fraction
        of the diameter, capped at `_FAR`)."""
        q = self.q_coarse if coarse else self.q
        self.tests += 1
        moved = (q - self.c) @ R.T + self.c
        d = self.surf.distances(moved, far=self.far)
        return float((d > (tol or self.tol)).mean()), float(d.max()) / self.diameter

    def passes(self, R: np.ndarray, lim: float, tol: float | None = None) -> bool:
        """At most `lim` of the surface moves beyond the tolerance, and what moves stays
        within `symmetry_outlier_max_move` of the diameter (a visible feature of any area,
        a few bolt holes, breaks the symmetry)."""
        frac, far = self.moves(R, tol=tol)
        return frac <= lim and far <= self.cfg.symmetry_outlier_max_move

    def is_symmetry(self, R: np.ndarray, strict: bool = False) -> bool:
        """The rule; `strict` halves the tolerance, allowing for the measuring noise (what
        the identity itself scores there): a true symmetry passes at any tolerance above
        the noise, a near miss only just."""
        lim = self.cfg.symmetry_outlier_fraction
        if self.outliers(R, coarse=True) > 4 * lim + 0.02:  # clearly not: skip the full test
            return False
        if not strict:
            return self.passes(R, lim)
        if self.floor is None:
            self.floor = self.outliers(np.eye(3), tol=self.tol / 2)
        return self.passes(R, lim + 2 * self.floor, tol=self.tol / 2)

    # ---- one axis ----------------------------------------------------------------------
    def axis_order(self, axis: np.ndarray) -> tuple:
        """(order, residual record) of a candidate axis through the centre."""
        rec: dict = {}
        lim, max_move = self.cfg.symmetry_outlier_fraction, self.cfg.symmetry_outlier_max_move
        inf_moves = []
        for a in _INF_ANGLES:  # up to the first angle that is not a symmetry
            inf_moves.append(self.moves(axis_angle_matrix(axis, math.radians(a))))
            if round(inf_moves[-1][0], 4) > lim or round(inf_moves[-1][1], 4) > max_move:
                break  # (rounded as the record is: the same verdict as testing them all)
        rec["inf_outliers_max"] = round(max(m[0] for m in inf_moves), 4)
        rec["inf_move_max"] = round(max(m[1] for m in inf_moves), 4)
        if rec["inf_outliers_max"] <= lim and rec["inf_move_max"] <= max_move:
            return INF, rec
        passing = [n for n in range(2, self.cfg.symmetry_max_order + 1)
                   if self.is_symmetry(axis_angle_matrix(axis, 2 * math.pi / n))]
        for N in sorted(passing, reverse=True):
            # the generator must be a clear symmetry, not a near miss (a hexagon turned by
            # 20 degrees is within the tolerance of one turned by 0 or 40: not 18-fold)
            if not self.is_symmetry(axis_angle_matrix(axis, 2 * math.pi / N), strict=True):
                continue
            ks = sorted(range(2, N // 2 + 1), key=lambda k: abs(k - N / 2))  # half turn first
            if all(self.is_symmetry(axis_angle_matrix(axis, 2 * math.pi * k / N)) for k in ks):
                rec["outliers"], rec["move"] = (round(v, 4) for v in self.moves(
                    axis_angle_matrix(axis, 2 * math.pi / N)))
                nxt = N + 1
                rec["outliers_next"] = round(
                    self.outliers(axis_angle_matrix(axis, 2 * math.pi / nxt)), 4)
                return N, rec
        rec["outliers_half_turn"] = round(self.outliers(axis_angle_matrix(axis, math.pi)), 4)
        return 1, rec

    def perpendicular_two_folds(self, axis: np.ndarray, order) -> Iterator[np.ndarray]:
        """Candidate 2-fold axes orthogonal to `axis`, best first, each passing the rule at
        its angle (the caller measures their orders; the first may be a near miss, such as
        a flip of a gear through a lightening hole that is half a tooth off). The angles are
        ranked by the share of coarse samples a half turn moves off the surface; where none
        passes and that ties (a near-round part, a long shaft with a keyway: almost every
        perpendicular half turn keeps almost everything in place), by the mean distance
        they move."""
        u = _closest_perpendicular(axis)
        w = np.cross(axis, u)
        period = math.pi if math.isinf(order) or order < 2 else math.pi / order
        if math.isinf(order):
            yield from self._two_folds(u, w, [0.0])
            return
        steps = max(12, int(math.degrees(period) / 1.0))
        grid = np.linspace(0.0, period, steps, endpoint=False)
        turns = [axis_angle_matrix(_dir(u, w, p), math.pi) for p in grid]
        scores = np.array([self.outliers(R, coarse=True) for R in turns])
        found = False
        for d in self._two_folds(u, w, self._minima(u, w, grid, scores, period, steps, n=6)):
            found = True
            yield d
        if not found and scores.min() <= _TIE:
            # the tie-break: the mean distance moved, located on every sample. Not where
            # every half turn moves over a quarter of the part: no 2-fold hides there (a
            # true one a degree off the grid scores below 0.1 on 467 generated parts)
            yield from self._two_folds(u, w, self._minima(
                u, w, grid, np.array([self._mean_dist(R) for R in turns]), period, steps,
                full=True))

    def _minima(self, u: np.ndarray, w: np.ndarray, grid: np.ndarray, scores: np.ndarray,
                period: float, steps: int, full: bool = False, n: int = 3
                ) -> Iterator[float]:
        """The `n` best separate minima of `scores` over the angles `grid`, best first, each
        refined (when it is asked for) to the angle within a step that moves the coarse
        samples (`full`: then every sample, to a tenth of that) least."""
        step = period / steps
        cand: list[float] = []
        for i in np.argsort(scores, kind="stable"):
            if len(cand) == n:
                break
            if any(abs((grid[i] - g + period / 2) % period - period / 2) < 2.5 * step
                   for g in cand):
                continue
            cand.append(float(grid[i]))
        for best in cand:
            fine = best + np.linspace(-step, step, 21)
            d = [self._mean_dist(axis_angle_matrix(_dir(u, w, p), math.pi)) for p in fine]
            best = float(fine[int(np.argmin(d))])
            if full:
                fine = best + np.linspace(-step / 10, step / 10, 21)
                d = [self._mean_dist(axis_angle_matrix(_dir(u, w, p), math.pi), full=True)
                     for p in fine]
                best = float(fine[int(np.argmin(d))])
            yield best

    def _two_folds(self, u: np.ndarray, w: np.ndarray, angles) -> Iterator[np.ndarray]:
        for p in angles:
            d = _dir(u, w, p)
            if self.is_symmetry(axis_angle_matrix(d, math.pi)):
                yield d

    def _located(self, axis: np.ndarray, x: np.ndarray, span_deg: float = 3.0) -> np.ndarray:
        """The 2-fold axis orthogonal to `axis` within `span_deg` of `x` whose half turn moves
        every sample least (0.05 degree steps): on a long part a coarse axis a degree off
        moves its ends past the tolerance."""
        w = np.cross(axis, x)
        angles = np.radians(np.arange(-span_deg, span_deg + 1e-9, 0.05))
        d = [self._mean_dist(axis_angle_matrix(_dir(x, w, p), math.pi), full=True)
             for p in angles]
        return _dir(x, w, float(angles[int(np.argmin(d))]))

    def _mean_dist(self, R: np.ndarray, full: bool = False) -> float:
        moved = ((self.q if full else self.q_coarse) - self.c) @ R.T + self.c
        return float(self.surf.distances(moved, far=self.far).mean())

    # ---- the whole model ---------------------------------------------------------------
    def run(self) -> SymmetryEstimate:
        M = self.surf.second_moments(self.c)
        lam, vec = np.linalg.eigh(M)
        scale = max(abs(lam).max(), 1e-300)
        axes = [vec[:, i] for i in range(3)]
        gaps = [abs(lam[1] - lam[0]) / scale, abs(lam[2] - lam[1]) / scale]
        rec: dict = {"tolerance": self.cfg.symmetry_tolerance,
                     "outlier_fraction": self.cfg.symmetry_outlier_fraction,
                     "outlier_max_move": self.cfg.symmetry_outlier_max_move,
                     "moments": [float(x / scale) for x in lam]}
        if gaps[0] < _DEGENERATE and gaps[1] < _DEGENERATE:
            cands = axes + self.surf.dominant_normals() + list(np.eye(3))
            main = self._best_axis(cands, rec)
        elif gaps[0] < _DEGENERATE or gaps[1] < _DEGENERATE:
            main = axes[2] if gaps[0] < _DEGENERATE else axes[0]  # the distinct eigenvector
        else:
            main = None
        frame, orders, recs = _arrange(*self._frame_orders(main, axes))
        orders, note = _as_group(orders)
        R = np.stack(frame)
        if all(o == 1 for o in orders):
            R = np.eye(3)  # nothing to align to: keep the source axes
        R = _snap(R)
        origin = self._origin(R, orders)
        rec["axes"] = {"XYZ"[i]: recs[i] for i in range(3)}
        rec["tests"] = self.tests
        return SymmetryEstimate(tuple(orders), R, origin, rec, note)

    def _frame_orders(self, main: np.ndarray | None, axes: list) -> tuple[list, list, list]:
        """(frame axes, their orders, their records): `main`, a second axis perpendicular
        to it and their cross product; without `main` (three distinct moments) the
        eigenvectors `axes`, where the symmetry axes are if there are any."""
        known = {}  # frame index -> (order, record) already measured
        if main is not None:
            known[2] = self.axis_order(main)
            x, x_order = self._second_axis(main, known[2][0])
            if x_order is not None:
                known[0] = x_order
            frame = [x, np.cross(main, x), main]
        else:
            frame = axes
        orders, recs = [], []
        for k, a in enumerate(frame):
            o, r = known[k] if k in known else self.axis_order(a)
            orders.append(o)
            recs.append(r)
        return frame, orders, recs

    def _second_axis(self, main: np.ndarray, main_order) -> tuple[np.ndarray, tuple | None]:
        """The frame's X: a 2-fold axis perpendicular to `main` if there is one, else the best
        near miss, else any perpendicular; with its (order, record) where it was measured."""
        first = None
        for cand in self.perpendicular_two_folds(main, main_order):
            o = self.axis_order(cand)
            if o[0] == 1:  # the coarse search's axis is off by a degree or two:
                cand = self._located(main, cand)  # locate it on every sample, again
                o = self.axis_order(cand)
            first = first or (cand, o)
            if o[0] != 1:
                return cand, o
        if first is not None:  # only near misses: the best of them
            return first
        return _closest_perpendicular(main), None

    def _origin(self, R: np.ndarray, orders: list) -> np.ndarray:
        """The symmetry frame's origin: on every axis; with one axis, the bounding-box
        centre's foot on it; zero where the input origin already is on the axes."""
        origin = self.c.copy()
        n_axes = sum(o != 1 for o in orders)
        if n_axes == 1:  # one axis: anywhere along it; take the bbox centre's foot on it
            a = R[int(np.argmax([o != 1 for o in orders]))]
            origin = self.c - a * float(a @ self.c)
        if n_axes == 0 or np.linalg.norm(origin) < 1e-6 * self.diameter:
            origin = np.zeros(3)  # the bounding-box centre (input origin) is on the axes
        return origin

    def _best_axis(self, cands: list[np.ndarray], rec: dict) -> np.ndarray:
        best, best_o = cands[0], 1
        for a in cands:
            o, _ = self.axis_order(a)
            if order_rank(o) > order_rank(best_o):
                best, best_o = a, o
        rec["degenerate"] = True
        return best


def estimate(vertices: np.ndarray, faces: np.ndarray, cfg: CatalogConfig | None = None
             ) -> SymmetryEstimate:
    """Orders of rotational symmetry and the symmetry frame of a mesh (see module doc)."""
    return _Estimator(vertices, faces, cfg or CatalogConfig()).run()


# ---- helpers -------------------------------------------------------------------------------

def _dir(u: np.ndarray, w: np.ndarray, phi: float) -> np.ndarray:
    return math.cos(phi) * u + math.sin(phi) * w


def _as_group(orders: list) -> tuple[list, str]:
    """Estimated orders that form no group replaced by the nearest that does, with a note
    (two or more infinite axes: a sphere-like part, taken as [2, 2, inf])."""
    if is_valid(tuple(orders)):
        return orders, ""
    note = f"estimated orders {orders_to_ints(orders)} do not form a group"
    if sum(math.isinf(o) for o in orders) > 1:
        return [2, 2, INF], note + " (a sphere-like part: SO(3) is outside the X, Y, Z scheme)"
    return ([1, 1, orders[2]] if is_valid((1, 1, orders[2])) else [1, 1, 1]), note


def _closest_perpendicular(a: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to a: the projection of the source axis most orthogonal to it."""
    a = a / np.linalg.norm(a)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    u = e - (e @ a) * a
    return u / np.linalg.norm(u)


def _arrange(frame, orders, recs):
    """Z = highest order; X = a 2-fold axis if Z has perpendicular ones; right-handed; among
    equal orders, each axis keeps the source axis it is closest to."""
    best = None
    for perm in permutations(range(3)):
        o = [orders[i] for i in perm]
        f = [frame[i] for i in perm]
        align = sum(abs(f[k][k]) for k in range(3))
        key = (frame_key(o), align)
        if best is None or key > best[0]:
            best = (key, perm)
    perm = best[1]
    f = [np.asarray(frame[i], dtype=np.float64) for i in perm]
    o = [orders[i] for i in perm]
    r = [recs[i] for i in perm]
    # signs: each axis points along its nearest source axis; Y completes a right-handed frame
    for k in (0, 2):
        j = int(np.argmax(np.abs(f[k])))
        if f[k][j] < 0:
            f[k] = -f[k]
    f[1] = np.cross(f[2], f[0])
    f[1] /= np.linalg.norm(f[1])
    f[0] = np.cross(f[1], f[2])
    return f, o, r


def _snap(R: np.ndarray) -> np.ndarray:
    """A frame within _SNAP_DEG of a signed permutation of the source axes becomes it."""
    best, best_ang = None, math.inf
    for perm in permutations(range(3)):
        for signs in product((1.0, -1.0), repeat=3):
            P = np.zeros((3, 3))
            for i, (j, s) in enumerate(zip(perm, signs)):
                P[i, j] = s
            if np.linalg.det(P) < 0:
                continue
            c = (np.trace(P.T @ R) - 1.0) / 2.0
            ang = math.degrees(math.acos(max(-1.0, min(1.0, c))))
            if ang < best_ang:
                best, best_ang = P, ang
    return best if best_ang < _SNAP_DEG else R


# ---- evaluation against labels (the paper's per-class precision / recall / F1) ------------

def evaluate(pred: dict[str, list[int]], truth: dict[str, list[int]]) -> dict:
    """Per-class precision, recall and F1 of the orders about each axis, pooled over X, Y, Z.

    A class is an order value (1, 2, 3, ..., 0 = infinite). Keys present in both dicts are
    compared; `exact` is the fraction of models whose three orders all match.
    """
    keys = sorted(set(pred) & set(truth))
    pairs = [(int(t), int(p)) for k in keys for t, p in zip(truth[k], pred[k])]
    classes = sorted({c for pair in pairs for c in pair}, key=lambda c: (c == 0, c))
    per_class = {}
    for c in classes:
        tp = sum(t == c and p == c for t, p in pairs)
        fp = sum(t != c and p == c for t, p in pairs)
        fn = sum(t == c and p != c for t, p in pairs)
        prec = tp / (tp + fp) if tp + fp else 1.0
        rec = tp / (tp + fn) if tp + fn else 1.0
        f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
        per_class["inf" if c == 0 else str(c)] = {"precision": prec, "recall": rec, "f1": f1,
                                                  "support": tp + fn}
    exact = [k for k in keys if list(truth[k]) == list(pred[k])]
    return {"models": len(keys), "exact": len(exact) / len(keys) if keys else 0.0,
            "class_mean_f1": float(np.mean([v["f1"] for v in per_class.values()]))
            if per_class else 0.0,
            "per_class": per_class,
            "disagreements": {k: {"label": list(truth[k]), "estimated": list(pred[k])}
                              for k in keys if k not in exact}}


def score_lines(score: dict, about=None) -> list[str]:
    """`evaluate`'s scores as printable lines; `about(key)` adds context to a disagreement."""
    lines = [f"{score['models']} models: exact orders on {score['exact']:.1%}, class-mean F1 "
             f"{score['class_mean_f1']:.3f}",
             f"  {'order':<6} {'precision':>9} {'recall':>7} {'F1':>6} {'support':>8}"]
    for c, v in score["per_class"].items():
        lines.append(f"  {c:<6} {v['precision']:>9.3f} {v['recall']:>7.3f} {v['f1']:>6.3f} "
                     f"{v['support']:>8}")
    for k, v in score["disagreements"].items():
        extra = f" ({about(k)})" if about else ""
        lines.append(f"  differs: {k}{extra}: label {v['label']}, estimated {v['estimated']}")
    return lines
