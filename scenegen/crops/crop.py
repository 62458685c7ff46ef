"""The cropper: one training sample per visible object per camera (BOP visibility fields).

Visible mask: rendered instance ids. Whole (amodal) silhouette: the normalised mesh projected
with the pose and rasterised (one cv2.fillConvexPoly per front-facing triangle, 4x
supersampled, a pixel in when at least half covered) on a canvas three times the frame, so
its part outside the frame counts, as in BOP. `visib_fract` = px_count_visib / px_count_all
and boxes [x, y, w = x_max - x_min, h = y_max - y_min] in frame pixels, both as the BOP
toolkit computes them: `bbox_obj` of the whole silhouette (not clipped), `bbox_visib` of the
visible mask.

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

SUPERSAMPLE = 4


def amodal_mask(vertices: np.ndarray, faces: np.ndarray, K: np.ndarray, R: np.ndarray,
                t: np.ndarray, width: int, height: int, pad: tuple[int, int] = (0, 0)
                ) -> tuple[np.ndarray, np.ndarray]:
    """(mask (H + 2 pad_y, W + 2 pad_x) bool, projected vertices (N, 3) [u, v, z]) of a mesh
    at pose (R, t). `pad` widens the canvas on every side (frame pixel (0, 0) is mask pixel
    (pad_y, pad_x)), so the part of a silhouette outside the frame is counted too, as BOP
    counts it (its toolkit renders into a canvas 3x the image: pad = (W, H)).

    The silhouette is the union of the projected triangles. cv2.fillPoly over many polygons
    uses an even-odd rule (overlaps cancel), so each triangle is filled on its own; for a
    closed mesh the front-facing ones already cover the silhouette, which halves the work.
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
    mask = np.zeros((height, width), bool)
    if not ok.any():
        return mask, uvz
    uv = tri[ok, :, :2] + [px, py]
    # only the object's bounding box, 4x supersampled: cv2 fills every pixel an edge touches
    # (half a pixel of dilation); at 4x that is 1/8 px, and a pixel is in when >= half covered
    x0 = int(max(np.floor(uv[..., 0].min()), 0))
    y0 = int(max(np.floor(uv[..., 1].min()), 0))
    x1 = int(min(np.ceil(uv[..., 0].max()) + 1, width))
    y1 = int(min(np.ceil(uv[..., 1].max()) + 1, height))
    if x1 <= x0 or y1 <= y0:
        return mask, uvz
    ss = SUPERSAMPLE
    hi = np.zeros(((y1 - y0) * ss, (x1 - x0) * ss), np.uint8)
    sub = (uv - [x0, y0] + 0.5) * ss - 0.5
    pts = np.round(sub * 16.0)
    pts = pts[(np.abs(pts) < 2 ** 27).all(axis=(1, 2))].astype(np.int32)
    for p in pts:
        cv2.fillConvexPoly(hi, p, 1, lineType=cv2.LINE_8, shift=4)
    cover = hi.reshape(y1 - y0, ss, x1 - x0, ss).mean(axis=(1, 3))
    mask[y0:y1, x0:x1] = cover >= 0.5
    return mask, uvz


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
