"""The cropper: one training sample per visible object per camera (BOP visibility fields).

Visible mask: rendered instance ids. Whole (amodal) silhouette: the normalised mesh projected
with the pose and rasterised at pixel centres (`fill_triangles`: a pixel is in when its
centre lies in a front-facing triangle, as the renderer's instance pass samples it) on a
canvas three times the frame, so its part outside the frame counts, as in BOP.
`visib_fract` = px_count_visib / px_count_all and boxes [x, y, w = x_max - x_min,
h = y_max - y_min] in frame pixels, both as the BOP toolkit computes them: `bbox_obj` of the
whole silhouette (not clipped), `bbox_visib` of the visible mask.

The crop is a square of side `longest bbox side * (1 + context_margin)` centred on the
unclipped projected bbox, then shifted to lie inside the frame where it fits (as a real
detector's crop would: the part of the object inside the frame stays in the window), and
resampled to S x S: RGB bilinear, mask and depth nearest (depth is never interpolated).
Only a window larger than the frame stays centred and is padded with 0 where it leaves it. Its intrinsics are
crop_K = A @ cam_K with A the affine map from frame to crop pixels (pixel centres at integer
coordinates in both).

With `render.region = "crop_cameras"` the same window is rendered instead of resampled: a
camera with the frame camera's pose and intrinsics crop_K at S x S (`crop_camera`), so every
pass is sampled at crop resolution and masks and depth stay exact per crop pixel; pixels
whose centre falls outside the frame are 0, as a crop cut from the frame is padded
(`rendered_crop`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..config import CropConfig
from ..posemath.projection import project


def amodal_mask(vertices: np.ndarray, faces: np.ndarray, K: np.ndarray, R: np.ndarray,
                t: np.ndarray, width: int, height: int, pad: tuple[int, int] = (0, 0)
                ) -> tuple[np.ndarray, np.ndarray]:
    """(mask (H + 2 pad_y, W + 2 pad_x) bool, projected vertices (N, 3) [u, v, z]) of a mesh
    at pose (R, t). `pad` widens the canvas on every side (frame pixel (0, 0) is mask pixel
    (pad_y, pad_x)), so the part of a silhouette outside the frame is counted too, as BOP
    counts it (its toolkit renders into a canvas 3x the image: pad = (W, H)).

    The silhouette is the union of the projected triangles, sampled at pixel centres (integer
    coordinates, cam_K's convention): a pixel is in when its centre lies in or on a
    front-facing triangle, as a renderer's one sample at the centre finds it (the instance
    pass; the BOP toolkit's renderer with cx, cy + 0.5). For a closed mesh the front-facing
    triangles already cover the silhouette, which halves the work.
    """
    uvz = project(K, R, t, np.asarray(vertices, dtype=np.float64))
    px, py = pad
    width, height = width + 2 * px, height + 2 * py
    faces = np.asarray(faces)
    front = uvz[:, 2] > 1e-3
    tri = uvz[faces]  # (F, 3, 3)
    ok = front[faces].all(axis=1)
    e1, e2 = tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2]
    area2 = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    # image y points down, so counter-clockwise model winding shows as positive area
    facing = area2 > 0
    if facing.any() and (~facing & ok).any():
        ok &= facing
    return fill_triangles(tri[ok, :, :2] + [px, py], height, width), uvz


def fill_triangles(uv: np.ndarray, height: int, width: int) -> np.ndarray:
    """(height, width) bool: the pixels whose centre (integer coordinates) lies in or on a
    triangle of uv (F, 3, 2). Per triangle and pixel row, the span of centres between the
    row's crossings of its edges; the spans of all triangles are joined by one running sum
    per row."""
    mask = np.zeros((height, width), bool)
    if not len(uv):
        return mask
    v = uv[..., 1]
    y0 = np.maximum(np.ceil(v.min(axis=1)), 0)
    y1 = np.minimum(np.floor(v.max(axis=1)), height - 1)
    n = np.maximum(y1 - y0 + 1, 0).astype(np.int64)
    keep = n > 0
    uv, y0, n = uv[keep], y0[keep].astype(np.int64), n[keep]
    if not len(uv):
        return mask
    tri = np.repeat(np.arange(len(uv)), n)  # one entry per (triangle, row)
    y = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(y0, n)).astype(float)
    lo, hi = np.full(len(y), np.inf), np.full(len(y), -np.inf)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        pa, pb = uv[tri, a], uv[tri, b]
        ua, va, ub, vb = pa[:, 0], pa[:, 1], pb[:, 0], pb[:, 1]
        cross = (y >= np.minimum(va, vb)) & (y <= np.maximum(va, vb))
        flat = va == vb  # a horizontal edge on the row: both its ends
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(flat, ua, ua + (y - va) * (ub - ua) / (vb - va))
        lo = np.where(cross, np.minimum(lo, np.where(flat, np.minimum(ua, ub), x)), lo)
        hi = np.where(cross, np.maximum(hi, np.where(flat, np.maximum(ua, ub), x)), hi)
    x0 = np.maximum(np.ceil(lo), 0)
    x1 = np.minimum(np.floor(hi), width - 1)
    ok = x1 >= x0
    if not ok.any():
        return mask
    rows, x0, x1 = y[ok].astype(np.int64), x0[ok].astype(np.int64), x1[ok].astype(np.int64)
    r0, c0 = rows.min(), x0.min()  # only the spans' window is summed
    run = np.zeros((rows.max() - r0 + 1, x1.max() - c0 + 2), np.int32)
    np.add.at(run, (rows - r0, x0 - c0), 1)
    np.add.at(run, (rows - r0, x1 + 1 - c0), -1)
    mask[r0:r0 + run.shape[0], c0:c0 + run.shape[1] - 1] = np.cumsum(run, axis=1)[:, :-1] > 0
    return mask


def bbox_of_mask(mask: np.ndarray, offset: tuple[int, int] = (0, 0)) -> list[int]:
    """BOP's box of a mask's pixels: [x_min, y_min, x_max - x_min, y_max - y_min] (its
    misc.calc_2d_bbox), minus `offset` (a padded canvas); [-1, -1, -1, -1] when empty."""
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return [-1, -1, -1, -1]
    return [int(xs.min()) - offset[0], int(ys.min()) - offset[1], int(xs.max() - xs.min()),
            int(ys.max() - ys.min())]


def bbox_of_points(uv: np.ndarray) -> list[float]:
    """[x, y, w, h] of projected points, unclipped floats (what the crop window is cut by)."""
    x0, y0 = uv[:, 0].min(), uv[:, 1].min()
    x1, y1 = uv[:, 0].max(), uv[:, 1].max()
    return [float(x0), float(y0), float(x1 - x0), float(y1 - y0)]


def crop_affine(x0: float, y0: float, side: float, size: int) -> np.ndarray:
    """3x3 map from frame pixels to crop pixels (centres at integers in both)."""
    s = size / side
    return np.array([[s, 0.0, s * (0.5 - x0) - 0.5], [0.0, s, s * (0.5 - y0) - 0.5],
                     [0.0, 0.0, 1.0]])


@dataclass
class Crop:
    crop_box: list[float]  # x0, y0, x1, y1 in frame pixels
    crop_K: np.ndarray  # 3x3
    rgb: np.ndarray  # (S, S, 3) uint8
    mask: np.ndarray  # (S, S) bool
    depth: np.ndarray  # (S, S) float32 metres


def crop_window(box_xywh: list[float], width: int, height: int,
                cfg: CropConfig) -> tuple[float, float, float]:
    """(x0, y0, side) of the square crop window of an unclipped projected bbox."""
    x, y, w, h = box_xywh
    side = max(w, h, 1.0) * (1.0 + cfg.context_margin)
    cx, cy = x + w / 2.0, y + h / 2.0
    return _inside(cx - side / 2.0, side, width), _inside(cy - side / 2.0, side, height), side


def make_crop(rgb: np.ndarray, depth: np.ndarray, visible: np.ndarray, K: np.ndarray,
              box_xywh: list[float], cfg: CropConfig) -> Crop:
    H, W = rgb.shape[:2]
    x0, y0, side = crop_window(box_xywh, W, H, cfg)
    A = crop_affine(x0, y0, side, cfg.size)
    M = A[:2]
    S = cfg.size
    # inside the frame, bilinear taps just past its edge repeat the edge pixel; a window that
    # leaves the frame is padded with 0
    fits = 0.0 <= x0 and x0 + side <= W and 0.0 <= y0 and y0 + side <= H
    rgb_c = cv2.warpAffine(rgb, M, (S, S), flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE if fits else cv2.BORDER_CONSTANT,
                           borderValue=0)
    mask_c = cv2.warpAffine(visible.astype(np.uint8), M, (S, S), flags=cv2.INTER_NEAREST,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    depth_c = cv2.warpAffine(depth.astype(np.float32), M, (S, S), flags=cv2.INTER_NEAREST,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return Crop([float(x0), float(y0), float(x0 + side), float(y0 + side)], A @ K,
                rgb_c, mask_c, depth_c)


def crop_camera(cam: dict, K: np.ndarray, box_xywh: list[float], cfg: CropConfig
                ) -> tuple[list[float], np.ndarray, dict]:
    """(crop_box, crop_K, camera record) of the crop window `make_crop` would cut for this
    box: the frame camera's pose with intrinsics crop_K at S x S (scene.cameras' record)."""
    W, H = cam["width"], cam["height"]
    x0, y0, side = crop_window(box_xywh, W, H, cfg)
    K_c = crop_affine(x0, y0, side, cfg.size) @ K
    record = {**cam, "cam_K": K_c.ravel().tolist(), "width": cfg.size, "height": cfg.size}
    return [float(x0), float(y0), float(x0 + side), float(y0 + side)], K_c, record


def rendered_crop(frame, crop_box: list[float], crop_K: np.ndarray, instance_id: int,
                  width: int, height: int) -> Crop:
    """The Crop of a crop camera's render (`frame`: rgb, depth, instance at S x S): the
    object's visible mask is its id there; crop pixels whose centre maps outside the frame
    camera's width x height are 0 in every pass (what `make_crop` pads with)."""
    S = frame.rgb.shape[0]
    x0, y0, x1, _ = crop_box
    scale = S / (x1 - x0)
    centres = (np.arange(S) + 0.5) / scale - 0.5  # frame coordinate of each crop pixel centre
    in_x = (centres + x0 >= -0.5) & (centres + x0 < width - 0.5)
    in_y = (centres + y0 >= -0.5) & (centres + y0 < height - 0.5)
    inside = in_y[:, None] & in_x[None, :]
    rgb = np.where(inside[..., None], frame.rgb, 0).astype(np.uint8)
    depth = np.where(inside, frame.depth, 0.0).astype(np.float32)
    mask = inside & (frame.instance == instance_id)
    return Crop(list(crop_box), crop_K, rgb, mask, depth)


def _inside(start: float, side: float, extent: int) -> float:
    """Shift a window [start, start + side) to lie within [0, extent] (the frame's area in the
    crop box's pixel-corner coordinates) where it fits; a larger window stays centred."""
    lo, hi = 0.0, extent - side
    if hi < lo:
        return start
    return min(max(start, lo), hi)


def visibility(visible: np.ndarray, amodal: np.ndarray, pad: tuple[int, int] = (0, 0)) -> dict:
    """BOP's visibility fields of one object from its visible mask (H, W) and its whole
    silhouette on a canvas padded by `pad` (amodal_mask): px_count_all counts the silhouette
    outside the frame too, bbox_obj is its unclipped box; `in_frame` is its pixels within."""
    px, py = pad
    H, W = visible.shape
    amodal = amodal.copy()
    amodal[py:py + H, px:px + W] |= visible  # rasterisation may miss a rendered edge pixel
    px_all, px_vis = int(amodal.sum()), int(visible.sum())
    return {"px_count_all": px_all, "px_count_visib": px_vis,
            "in_frame": int(amodal[py:py + H, px:px + W].sum()),
            "visib_fract": float(px_vis / px_all) if px_all else 0.0,
            "bbox_obj": bbox_of_mask(amodal, pad), "bbox_visib": bbox_of_mask(visible)}
