"""A dataset's crops as arrays in memory, ready for the pose network: what examples/train_pose.py
and benchmarks/teach.py train and score on.

A `CropSet` holds, for N crops of M models and the V views of one sphere:
    rgb        (N, 3, S, S) float32 in [0, 1], downsampled by area to S pixels
    sym_dist   (N, V) float32 radians: the symmetry-aware d_rot of each crop's pose to each
               view (the dataset's `view_dist_V`: the minimum over the model's symmetries)
    naive_dist (N, V) float32 radians: d_rot of `quat_allo` to each view, ignoring symmetry
               (what a pipeline without symmetry labels trains on)
    model      (N,) int: the crop's model, an index into `models`
    views      (M, V, 1, S', S') float32: each model's normalised depth views, downsampled
               (S' = `view_size`, S unless given)
    symmetric  (M,) bool: the model has a rotational symmetry (any order other than 1)
    mask       (N, 1, S, S) float32 in [0, 1]: the visible mask, downsampled by area (the
               fraction of each pixel that is the object), or None (not loaded)
Numpy only: the trainer's framework converts the arrays once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class CropSet:
    rgb: np.ndarray
    sym_dist: np.ndarray
    naive_dist: np.ndarray
    model: np.ndarray
    views: np.ndarray
    models: list[str]
    symmetric: np.ndarray
    sources: list[str] = field(default_factory=list)  # each model's source path
    sha256: list[str] = field(default_factory=list)  # each model's source file digest
    mask: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.model)

    def subset(self, rows: np.ndarray) -> CropSet:
        """The crops `rows` (the models they use, renumbered)."""
        rows = np.asarray(rows, dtype=np.int64)
        used = np.unique(self.model[rows])
        renum = np.full(len(self.models), -1)
        renum[used] = np.arange(len(used))
        return CropSet(self.rgb[rows], self.sym_dist[rows], self.naive_dist[rows],
                       renum[self.model[rows]], self.views[used],
                       [self.models[i] for i in used], self.symmetric[used],
                       [self.sources[i] for i in used] if self.sources else [],
                       [self.sha256[i] for i in used] if self.sha256 else [],
                       self.mask[rows] if self.mask is not None else None)

    def hold_out(self, fraction: float, seed: int = 0) -> tuple[CropSet, CropSet]:
        """(rest, held): the crops of round(`fraction` x the models) models drawn with `seed`
        (at least one where there are two or more models) apart from the others'."""
        present = np.unique(self.model)
        n = min(len(present) - 1, max(1, round(fraction * len(present))))
        if n < 1:
            return self, self.subset(np.zeros(0, dtype=np.int64))
        held = np.random.default_rng(seed).choice(present, n, replace=False)
        mask = np.isin(self.model, held)
        return self.subset(np.nonzero(~mask)[0]), self.subset(np.nonzero(mask)[0])

    def shuffled_labels(self, seed: int = 0) -> CropSet:
        """The crops with their view distances shuffled among the crops of each model
        (each part's resting poses kept, what each crop shows lost): what a network must
        learn nothing of (the benchmark's own check)."""
        import dataclasses

        rng, perm = np.random.default_rng(seed), np.arange(len(self))
        for m in np.unique(self.model):
            rows = np.nonzero(self.model == m)[0]
            perm[rows] = rng.permutation(rows)
        return dataclasses.replace(self, sym_dist=self.sym_dist[perm],
                                   naive_dist=self.naive_dist[perm])

    def symmetric_rows(self) -> np.ndarray:
        """(N,) bool: crops of a symmetric model."""
        return self.symmetric[self.model]


def area_resize(img: np.ndarray, size: int) -> np.ndarray:
    """(..., H, W) images reduced to (..., size, size) by the mean over blocks (H and W
    multiples of size), else by OpenCV's area interpolation."""
    h, w = img.shape[-2:]
    if (h, w) == (size, size):
        return img.astype(np.float32)
    if h % size == 0 and w % size == 0:
        fh, fw = h // size, w // size
        return img.reshape(*img.shape[:-2], size, fh, size, fw).mean(axis=(-3, -1),
                                                                      dtype=np.float32)
    import cv2

    flat = img.reshape(-1, h, w).astype(np.float32)
    out = np.stack([cv2.resize(x, (size, size), interpolation=cv2.INTER_AREA) for x in flat])
    return out.reshape(*img.shape[:-2], size, size)


def load(root: str | Path, size: int = 32, n_views: int = 80, split: str | None = None,
         split_file: str | Path | None = None, split_seed: int = 0,
         models: set[str] | None = None, budget: int | None = None, seed: int = 0,
         batch: int = 512, masks: bool = False, view_size: int | None = None) -> CropSet:
    """The crops of a dataset (`split` of `split_file` or of the seeded split; `models`: only
    those model ids or source paths), `budget` of them drawn with `seed` when there are more,
    as a CropSet at `size` pixels (depth views at `view_size`, default `size`), with their
    masks where `masks`."""
    from .. import dataset
    from ..posemath.rotations import d_rot

    ds = dataset.open(root, split=split, split_file=split_file, split_seed=split_seed)
    rows = np.arange(len(ds))
    if models is not None:
        keep = {m for m, r in ds.models.items() if m in models or r["source_path"] in models}
        rows = rows[np.isin(np.asarray(ds.model_ids(), dtype=object), list(keep))]
    if budget is not None and len(rows) > budget:
        rows = np.sort(np.random.default_rng(seed).choice(rows, budget, replace=False))
    view_q = ds.views(n_views)["quat_m2c"]
    rgb, sym, naive, mids, mask = [], [], [], [], []
    for a in range(0, len(rows), batch):
        b = ds.batch(rows[a:a + batch])
        rgb.append(area_resize(np.moveaxis(b["rgb"], -1, 1), size) / np.float32(255))
        if masks:
            mask.append(area_resize(b["mask"][:, None].astype(np.float32), size))
        sym.append(np.radians(b[f"view_dist_{n_views}"]).astype(np.float32))
        naive.append(d_rot(b["quat_allo"], view_q).astype(np.float32))
        mids += list(b["model_id"])
    names = sorted(set(mids))
    index = {m: i for i, m in enumerate(names)}
    vs = view_size or size
    views = np.stack([area_resize(np.asarray(ds.depth_views(m, n_views)), vs)[:, None]
                      for m in names]) if names else np.zeros((0, n_views, 1, vs, vs), np.float32)
    sym_orders = [list(ds.models[m]["sym_orders"]) for m in names]

    def cat(xs, shape):
        return np.concatenate(xs) if xs else np.zeros(shape, np.float32)

    return CropSet(rgb=cat(rgb, (0, 3, size, size)), sym_dist=cat(sym, (0, n_views)),
                   naive_dist=cat(naive, (0, n_views)),
                   model=np.array([index[m] for m in mids], dtype=np.int64),
                   views=views.astype(np.float32), models=names,
                   symmetric=np.array([any(o != 1 for o in s) for s in sym_orders], dtype=bool),
                   sources=[ds.models[m]["source_path"] for m in names],
                   sha256=[ds.models[m]["sha256"] for m in names],
                   mask=cat(mask, (0, 1, size, size)) if masks else None)

