"""The floors a pose network must beat besides uniform chance: scorers that never look at the
crop (issue 60). A part's resting poses are few (a nut lies on a face, a bolt on its side), so
a fixed set of views chosen from the training labels alone already matches many crops:

- `blind`: the same k views for every crop, the k that cover the most training crops within
  `t` degrees (symmetry-aware, from the training set's labels only; nothing of the test set);
- `per-part`: the same per training part, the k covering most of that part's training
  crops (a network that knows which part it sees, as the paper's does: it scores the part's
  own depth views). Only for test crops of a training part (seen parts).

The cover is exact (every k-subset of the views that cover any crop), not greedy: with the
last view added by one matrix product per chunk of (k - 1)-subsets, over the distinct rows of
the coverage matrix weighted by their counts. Numpy only.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from .scoring import chance, metrics

THRESHOLD_DEG = 20.0
CHUNK = 4_000_000  # elements of one chunk's (subsets x distinct crops) product


def best_cover(dist_deg: np.ndarray, k: int, t: float = THRESHOLD_DEG) -> tuple[int, ...]:
    """The k views (sorted indices) that leave the fewest crops of `dist_deg` (N, V) without
    a view under `t` degrees: exact; ties go to the first found (a fixed order). Views
    that cover no crop are never needed (padded with the lowest such indices)."""
    d = np.asarray(dist_deg, dtype=np.float64)
    n, v = d.shape
    if k >= v:
        return tuple(range(v))
    cov = d < t
    useful = np.nonzero(cov.any(axis=0))[0]
    if len(useful) <= k:
        pad = [i for i in range(v) if i not in set(useful.tolist())][:k - len(useful)]
        return tuple(sorted([*useful.tolist(), *pad]))
    rows, weight = np.unique(cov[:, useful], axis=0, return_counts=True)
    miss = (~rows).astype(np.float32)  # (R, C): 1 where a view misses a distinct row
    wmiss = (miss * weight[:, None]).astype(np.float32)
    c = len(useful)
    if k == 1:
        return (int(useful[int(np.argmin(wmiss.sum(axis=0)))]),)
    best, best_set = np.inf, None
    subsets = combinations(range(c), k - 1)
    step = max(1, CHUNK // max(1, len(rows)))
    while True:
        chunk = np.fromiter((x for s in _take(subsets, step) for x in s), dtype=np.int64)
        if not len(chunk):
            break
        chunk = chunk.reshape(-1, k - 1)
        left = miss[:, chunk[:, 0]].T.copy()  # (S, R): rows every view of the subset misses
        for j in range(1, k - 1):
            left *= miss[:, chunk[:, j]].T
        uncovered = left @ wmiss  # (S, C): weighted rows still missed with view l added
        uncovered[np.arange(len(chunk))[:, None], chunk] = np.inf  # l already in the subset
        flat = int(np.argmin(uncovered))
        if uncovered.flat[flat] < best - 1e-9:
            s, l_ = divmod(flat, c)
            best, best_set = uncovered.flat[flat], [*chunk[s].tolist(), l_]
    return tuple(sorted(int(useful[i]) for i in best_set))


def _take(it, n: int):
    for _ in range(n):
        try:
            yield next(it)
        except StopIteration:
            return


def score_views(dist_deg: np.ndarray, views) -> dict:
    """`scoring.metrics` of a scorer whose top views are `views` for every crop."""
    d = np.asarray(dist_deg, dtype=np.float64)
    if not len(d):
        return metrics(np.zeros(0))
    return metrics(d[:, list(views)].min(axis=1))


def parts(symmetric_rows: np.ndarray) -> dict[str, np.ndarray]:
    sym = np.asarray(symmetric_rows, dtype=bool)
    return {"all": np.ones(len(sym), bool), "symmetric": sym, "asymmetric": ~sym}


def floors(train, test, k: int, per_part: bool) -> dict:
    """{"blind": {part: metrics}, "per-part": {part: metrics} (with `per_part`), "chance":
    {part: metrics} (k views at random), "views": the blind cover} of `test` (a CropSet)
    against `train`'s labels; `part`: all, symmetric, asymmetric crops. A test crop of a
    part the training set lacks gets the blind cover in the per-part floor (counted in
    "unmatched")."""
    train_deg = np.degrees(train.sym_dist)
    test_deg = np.degrees(test.sym_dist)
    views = best_cover(train_deg, k)
    groups = parts(test.symmetric_rows())
    out = {"views": list(views), "k": k,
           "blind": {p: score_views(test_deg[m], views) for p, m in groups.items()},
           "chance": {p: chance(test_deg[m], k) for p, m in groups.items()}}
    if per_part:
        key = train.part_keys()
        cover = {key[i]: best_cover(train_deg[train.model == i], k)
                 for i in range(len(train.models)) if (train.model == i).any()}
        tkey = test.part_keys()
        best = np.empty(len(test))
        unmatched = 0
        for i in range(len(test.models)):
            rows = test.model == i
            vs = cover.get(tkey[i])
            unmatched += int(rows.sum()) if vs is None else 0
            best[rows] = test_deg[rows][:, list(vs if vs is not None else views)].min(axis=1) \
                if rows.any() else 0.0
        out["per-part"] = {p: metrics(best[m]) for p, m in groups.items()}
        out["unmatched"] = unmatched
    return out
