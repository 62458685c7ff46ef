"""A dataset's crops as arrays in memory, ready for the pose network: what examples/train_pose.py
and benchmarks/learn/teach.py train and score on.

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
    quat       (N, 4) float64: each crop's allocentric rotation (w, x, y, z), model to camera
               (what the rotation regression learner, regress.py, predicts)
    sym_orders (M,) each model's symmetry orders (X, Y, Z; 0 = a continuous axis)
    mask       (N, 1, S, S) float32 in [0, 1]: the visible mask, downsampled by area (the
               fraction of each pixel that is the object), or None (not loaded): the
               renderer's exact mask, or a detector-like one (`detector_mask`)
Numpy only: the trainer's framework converts the arrays once.
"""

from __future__ import annotations

import functools
import hashlib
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
    mask_source: str | None = None  # "exact" or "detector" where `mask` is loaded
    quat: np.ndarray | None = None  # (N, 4) each crop's allocentric rotation (w, x, y, z)
    sym_orders: list = field(default_factory=list)  # each model's symmetry orders (X, Y, Z)

    def __len__(self) -> int:
        return len(self.model)

    @functools.cached_property
    def digest(self) -> str:
        """What identifies these crops whatever they are called: the sha256 of each crop's
        part (its source digest), its labels and its pixels (a saved score is reused only
        for a test set of the same digest)."""
        h = hashlib.sha256()
        keys = self.sha256 or self.models
        h.update("\n".join(keys[i] for i in self.model).encode())
        for a in (self.sym_dist, self.rgb, self.mask):
            if a is not None:
                h.update(str(a.shape).encode())
                h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def part_keys(self) -> list[str]:
        """What identifies each of `models` across crop sets (a per-part floor, head or
        prior matches parts by it): its source file's digest (the same part in another
        build), else its id."""
        return list(self.sha256) if len(self.sha256) == len(self.models) else list(self.models)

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
                       self.mask[rows] if self.mask is not None else None, self.mask_source,
                       self.quat[rows] if self.quat is not None else None,
                       [self.sym_orders[i] for i in used] if self.sym_orders else [])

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


MASK_SOURCES = ("exact", "detector")
DETECTOR_SHIFT_PX = 2  # of a 64 px crop: a box regressed within about 3 % of its side
DETECTOR_EDGE_PX = 2  # eroded or dilated by up to this: a low-resolution mask head's edge


def detector_mask(mask: np.ndarray, sample_id: str) -> np.ndarray:
    """A detector-like mask made from a crop's exact visible mask (H, W) bool: what a
    deployed pipeline's instance segmenter gives, not the renderer's truth. Shifted by up to
    DETECTOR_SHIFT_PX in x and y (a detector's box is off by a few pixels: box regression at
    an IoU of 0.75 to 0.9), then eroded or dilated by up to DETECTOR_EDGE_PX (a Mask R-CNN
    style 28 x 28 mask head, upsampled, misses or adds a pixel or two along the silhouette);
    drawn from the crop's sample_id, so every load and every learner sees the same one."""
    import cv2

    rng = np.random.default_rng(int.from_bytes(hashlib.sha256(
        f"detector-mask:{sample_id}".encode()).digest()[:8], "little"))
    dx, dy = rng.integers(-DETECTOR_SHIFT_PX, DETECTOR_SHIFT_PX + 1, size=2)
    edge = int(rng.integers(-DETECTOR_EDGE_PX, DETECTOR_EDGE_PX + 1))
    m = mask.astype(np.uint8)
    h, w = m.shape
    m = cv2.warpAffine(m, np.float32([[1, 0, dx], [0, 1, dy]]), (w, h),
                       flags=cv2.INTER_NEAREST, borderValue=0)
    if edge:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * abs(edge) + 1,) * 2)
        m = cv2.dilate(m, k) if edge > 0 else cv2.erode(m, k)
    return m.astype(bool)


def load(root: str | Path, size: int = 32, n_views: int = 80, split: str | None = None,
         split_file: str | Path | None = None, split_seed: int = 0,
         models: set[str] | None = None, budget: int | None = None, seed: int = 0,
         batch: int = 512, masks: bool = False, view_size: int | None = None,
         mask_source: str = "detector") -> CropSet:
    """The crops of a dataset (`split` of `split_file` or of the seeded split; `models`: only
    those model ids or source paths), `budget` of them drawn with `seed` when there are more,
    as a CropSet at `size` pixels (depth views at `view_size`, default `size`), with their
    masks where `masks`: the renderer's exact ones, or (`mask_source` "detector") each
    degraded as a detector's (`detector_mask`)."""
    if mask_source not in MASK_SOURCES:
        raise ValueError(f"mask_source {mask_source!r}: one of {', '.join(MASK_SOURCES)}")
    from .. import dataset

    ds = dataset.open(root, split=split, split_file=split_file, split_seed=split_seed)
    rows = _rows(ds, models, budget, seed)
    rgb, sym, naive, mids, mask, quat = _arrays(ds, rows, size, n_views, masks, mask_source,
                                                batch)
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
                   mask=cat(mask, (0, 1, size, size)) if masks else None,
                   mask_source=mask_source if masks else None,
                   quat=np.concatenate(quat) if quat else np.zeros((0, 4)),
                   sym_orders=sym_orders)


def _rows(ds, models: set[str] | None, budget: int | None, seed: int) -> np.ndarray:
    """The dataset's rows of `models` (ids or source paths; None: all), `budget` of them
    drawn with `seed` where there are more, in order."""
    rows = np.arange(len(ds))
    if models is not None:
        keep = {m for m, r in ds.models.items() if m in models or r["source_path"] in models}
        rows = rows[np.isin(np.asarray(ds.model_ids(), dtype=object), list(keep))]
    if budget is not None and len(rows) > budget:
        rows = np.sort(np.random.default_rng(seed).choice(rows, budget, replace=False))
    return rows


def _arrays(ds, rows: np.ndarray, size: int, n_views: int, masks: bool, mask_source: str,
            batch: int) -> tuple[list, list, list, list, list, list]:
    """(rgb, symmetry-aware distances, naive distances, model ids, masks, quaternions) of
    `rows`, `batch` at a time: lists of per-batch arrays (model ids one list)."""
    from ..posemath.rotations import d_rot

    view_q = ds.views(n_views)["quat_m2c"]
    rgb, sym, naive, mids, mask, quat = [], [], [], [], [], []
    for a in range(0, len(rows), batch):
        b = ds.batch(rows[a:a + batch])
        rgb.append(area_resize(np.moveaxis(b["rgb"], -1, 1), size) / np.float32(255))
        if masks:
            m = b["mask"]
            if mask_source == "detector":
                m = np.stack([detector_mask(x, str(sid)) for x, sid in zip(m, b["sample_id"])])
            mask.append(area_resize(m[:, None].astype(np.float32), size))
        sym.append(np.radians(b[f"view_dist_{n_views}"]).astype(np.float32))
        naive.append(d_rot(b["quat_allo"], view_q).astype(np.float32))
        quat.append(np.asarray(b["quat_allo"], dtype=np.float64))
        mids += list(b["model_id"])
    return rgb, sym, naive, mids, mask, quat
