"""Decoding rows: the encoded image columns to arrays, one row or a shard's rows at once."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..store.images import (
    decode_array,
    decode_arrays,
    decode_depth,
    decode_mask,
    decode_normals,
    decode_rgb,
    decode_rows,
    decode_xyz,
    normals_from_stored,
    xyz_from_stored,
)
from ..store.schema import IMAGE_COLUMNS, LABEL_FIELDS

ARRAYS = {"cam_K": (3, 3), "crop_K": (3, 3), "cam_R_m2c": (3, 3), "cam_R_w2c": (3, 3)}


def decode(row: dict) -> dict:
    """One raw row decoded: images as arrays, pose and intrinsics as matrices."""
    out = {k: row[k] for k in LABEL_FIELDS if k in row}
    out["rgb"] = decode_rgb(row["rgb"])
    out["mask"] = decode_mask(row["mask_visib"])
    out["depth"] = decode_depth(row["depth"], row["depth_scale_mm"])
    for k, shape in ARRAYS.items():
        out[k] = np.asarray(row[k], dtype=np.float64).reshape(shape)
    if "xyz" in row:  # output.object_coords
        out["xyz"] = decode_xyz(row["xyz"], row["xyz_lo_m"], float(row["xyz_step_m"]))
        out["normals"] = decode_normals(row["normals"])
    return out


def _stored(col, rows: np.ndarray) -> np.ndarray:
    """(B, S, S, 3) stored values of a coordinate map column: one vectorised pass over
    fixed-size cells, as the images take."""
    if isinstance(col, np.ndarray):
        return decode_arrays(col[rows])
    return np.stack([decode_array(col[r]) for r in rows])


def decode_columns(cols: dict, rows: np.ndarray, threads: int = 0, raw_depth: bool = False,
                   into: dict | None = None) -> dict:
    """Rows `rows` of one shard's cached columns, stacked and decoded (see Dataset.batch).
    `into`: C-contiguous arrays for rgb, mask and depth that schema-2 images are decoded
    straight into (a batch's slice of its output); the returned dict holds them."""
    enc = {name: cols[name] for name in IMAGE_COLUMNS}
    if all(isinstance(c, np.ndarray) for c in enc.values()):  # schema 2: fixed-size arrays
        out = _decode_arrays(cols, enc, rows, raw_depth, into or {})
    else:
        out = _decode_pngs(cols, enc, rows, threads, raw_depth)
    for key in LABEL_FIELDS:
        col = cols[key]
        out[key] = col[rows] if isinstance(col, np.ndarray) else [col[r] for r in rows]
    if "xyz" in cols:  # output.object_coords: (B, S, S, 3) each
        lo = np.asarray(cols["xyz_lo_m"], np.float64)[rows][:, None, None, :]
        step = np.asarray(cols["xyz_step_m"], np.float64)[rows][:, None, None, None]
        out["xyz"] = xyz_from_stored(_stored(cols["xyz"], rows), lo, step)
        out["normals"] = normals_from_stored(_stored(cols["normals"], rows))
    for key, shape in ARRAYS.items():
        out[key] = np.asarray(out[key], dtype=np.float64).reshape((-1,) + shape)
    return out


def _decode_arrays(cols: dict, enc: dict, rows: np.ndarray, raw_depth: bool,
                   into: dict) -> dict:
    """Schema 2's rgb, mask and depth of `rows`, decoded into `into`'s arrays where given."""
    out = {"rgb": decode_rows(enc["rgb"], rows, into.get("rgb")),
           "mask": decode_rows(enc["mask_visib"], rows, into.get("mask"))}
    if raw_depth:
        out["depth"] = decode_rows(enc["depth"], rows, into.get("depth"))
        return out
    depth = decode_rows(enc["depth"], rows)
    scale = (np.asarray(cols["depth_scale_mm"][rows], np.float64) / 1000.0).astype(np.float32)
    # one pass: uint16 * float32 scale -> float32 metres (as astype, then *=)
    out["depth"] = np.multiply(depth, scale[:, None, None], dtype=np.float32,
                               out=into.get("depth"))
    return out


def _decode_pngs(cols: dict, enc: dict, rows: np.ndarray, threads: int,
                 raw_depth: bool) -> dict:
    """Schema 1's PNG rgb, mask and depth of `rows`, on `threads` threads if > 0."""
    raw = [{n: enc[n][r] for n in IMAGE_COLUMNS} | {"depth_scale_mm": cols["depth_scale_mm"][r]}
           for r in rows]
    if threads > 0:
        with ThreadPoolExecutor(threads) as pool:
            images = list(pool.map(decode_images, raw))
    else:
        images = [decode_images(r) for r in raw]
    out = {key: np.stack([im[j] for im in images]) for j, key in enumerate(("rgb", "mask",
                                                                             "depth"))}
    if raw_depth:  # back to the stored integers, as schema 2 gives them
        mm = np.asarray(cols["depth_scale_mm"][rows], np.float64)[:, None, None]
        out["depth"] = np.rint(out["depth"] * 1000.0 / mm).astype(np.uint16)
    return out


def decode_images(row: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (decode_rgb(row["rgb"]), decode_mask(row["mask_visib"]),
            decode_depth(row["depth"], row["depth_scale_mm"]))
