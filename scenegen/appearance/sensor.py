"""The camera after the lens: depth of field, exposure and white-balance error, sensor noise
and JPEG, applied to a crop's RGB where a real camera applies them, in that order. Depth and
masks are labels and stay exact (they are never passed through here).

Pure numpy (OpenCV for the blurs and JPEG, imported when used). Every draw comes in the
`params` dict (drawn per scene by appearance/look.py, recorded in the scene's spec) and
the `rng` the caller seeds per crop.

The model, in linear light x in [0, 1] (sRGB decoded):
- depth of field: a thin lens focused at `focus_m` with f-number N and focal length f has a
  circle of confusion of diameter c = (f^2 / N) |d - d_f| / (d (d_f - f)) on the sensor;
  in pixels c / pitch, scaled by the crop's magnification. Each pixel takes the image
  blurred by a Gaussian of sigma = c / 2.4 (a disc's second moment, c^2/16, matched on the
  Gaussian's sigma^2 with a correction for its tails), chosen from a few precomputed levels;
- exposure: x * 2^ev;
- noise: x + sqrt(gain * x + read^2) * N(0, 1), clipped to [0, 1] (shot noise grows with the
  signal, read noise does not);
- white balance: R and B multiplied by their gains (a camera's auto-WB error);
- sRGB encoding, then JPEG at `jpeg_quality` when it is not 0.
"""

from __future__ import annotations

import numpy as np


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    v = np.clip(np.asarray(v, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * v ** (1 / 2.4) - 0.055)


def coc_px(depth: np.ndarray, focus_m: float, fstop: float, focal_px: float,
           pitch_m: float) -> np.ndarray:
    """Circle-of-confusion diameter in pixels of each depth (metres; 0 = no hit: as far as
    the focus is near, i.e. background at the table's far edge is what has no hit here,
    so it takes the largest blur of the crop)."""
    f = focal_px * pitch_m
    d = np.where(depth > 0, depth, np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = (f * f / fstop) * np.abs(d - focus_m) / (d * max(focus_m - f, 1e-9))
    c = np.where(np.isinf(d), (f * f / fstop) / max(focus_m - f, 1e-9), c)
    return c / pitch_m


def depth_of_field(lin: np.ndarray, coc: np.ndarray, levels: int = 6) -> np.ndarray:
    """`lin` (H, W, 3) blurred per pixel by the Gaussian of its CoC (sigma = coc / 2.4),
    from `levels` blur levels spaced in sigma up to the largest CoC (pixels under half a
    pixel of sigma stay sharp)."""
    import cv2

    sigma = coc / 2.4
    top = float(sigma.max()) if sigma.size else 0.0
    if top < 0.5:
        return lin
    steps = np.linspace(0.0, top, levels)
    out = lin.copy()
    level = np.clip(np.rint(sigma / (top / (levels - 1))).astype(int), 0, levels - 1)
    for k in range(1, levels):
        sel = level == k
        if sel.any():
            blurred = cv2.GaussianBlur(lin, (0, 0), sigmaX=float(steps[k]), sigmaY=float(steps[k]))
            out[sel] = blurred[sel]
    return out


def add_noise(lin: np.ndarray, gain: float, read: float, rng: np.random.Generator) -> np.ndarray:
    """Shot plus read noise: variance gain * x + read^2 at linear signal x."""
    std = np.sqrt(np.maximum(gain * lin, 0.0) + read * read)
    return np.clip(lin + std * rng.standard_normal(lin.shape), 0.0, 1.0)


def apply(rgb: np.ndarray, depth: np.ndarray, params: dict, focal_px: float,
          rng: np.random.Generator, pitch_m: float = 0.0) -> np.ndarray:
    """A crop's uint8 RGB (S, S, 3) as the camera of `params` records it; `depth` (metres,
    0 = no hit), `focal_px` (the crop camera's focal length in crop pixels) and `pitch_m`
    (the sensor width one crop pixel spans) place the blur; `focus_m` is the target's
    depth."""
    lin = srgb_to_linear(rgb / 255.0)
    if params.get("fstop") and pitch_m > 0:
        coc = coc_px(depth, params["focus_m"], params["fstop"], focal_px, pitch_m)
        lin = depth_of_field(lin, coc)
    lin = lin * 2.0 ** params.get("exposure_ev", 0.0)
    if params.get("noise_gain", 0.0) or params.get("noise_read", 0.0):
        lin = add_noise(np.clip(lin, 0.0, 1.0), params["noise_gain"], params["noise_read"], rng)
    lin = lin * np.array([params.get("wb_r", 1.0), 1.0, params.get("wb_b", 1.0)])
    out = np.rint(linear_to_srgb(lin) * 255.0).astype(np.uint8)
    q = int(params.get("jpeg_quality", 0))
    if q:
        import cv2

        ok, data = cv2.imencode(".jpg", np.ascontiguousarray(out[:, :, ::-1]),
                                [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    return out
