"""The camera after the lens: depth of field, exposure and white-balance error, sensor noise
and JPEG, applied where a real camera applies them, in that order: to the whole frame at the
frame's (the sensor's) pixels, before anything is cropped from it (`apply_frame`). Where crops
are rendered by their own cameras (render.region = "crop_cameras") there is no frame: each
crop gets the same camera (`apply_crop`), its noise drawn on the frame's pixel grid and
resampled into the crop as a crop of a noisy frame would be; JPEG's 8 x 8 blocks are then
the crop's. Depth and masks are labels and stay exact (they are never passed through here).

The camera works on the render's scene-linear light (unclipped, as a sensor sees it, when
the renderer gives it) and exposes the whole scene once, from its first camera's frame, as a
camera with auto-exposure locked for a sweep around the table would (`meter_ev`: the
log-average luminance to 0.18, Reinhard et al. 2002's middle-grey key); the look's
`exposure_ev` is the meter's error on top. A white board under four lights is then
exposed down, not clipped, as in an auto-exposed photograph.

The camera focuses where its optical axis meets the table (the rig aims every camera at the
table: the oblique ones at its centre), as a centre-point autofocus would; parts nearer or
farther than that are blurred by their circle of confusion.

Pure numpy (OpenCV for the blurs and JPEG, imported when used). Every draw comes in the
`params` dict (drawn per scene by appearance/look.py, recorded in the scene's spec) and
the `rng` the caller seeds per crop.

The model, in linear light x in [0, 1] (sRGB decoded):
- depth of field: a thin lens focused at `focus_m` with f-number N and focal length f has a
  circle of confusion of diameter c = (f^2 / N) |d - d_f| / (d (d_f - f)) on the sensor;
  in pixels c / pitch, scaled by the crop's magnification. Each pixel takes the image
  blurred by a Gaussian of sigma = c / 2.4 (a disc's second moment, c^2/16, matched on the
  Gaussian's sigma^2 with a correction for its tails), chosen from a few precomputed levels;
- exposure: x * 2^(auto_ev + exposure_ev);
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


def autofocus_m(cam: dict) -> float:
    """The distance (camera z, metres) at which the camera's optical axis meets the table
    top (z = 0); a camera whose axis misses the table focuses at 1 m."""
    R = np.asarray(cam["cam_R_w2c"], dtype=np.float64).reshape(3, 3)
    t = np.asarray(cam["cam_t_w2c"], dtype=np.float64)
    centre, axis = -R.T @ t, R.T @ np.array([0.0, 0.0, 1.0])
    if axis[2] >= -1e-6 or centre[2] <= 0:
        return 1.0
    return float(-centre[2] / axis[2])


def depth_of_field(lin: np.ndarray, coc: np.ndarray, levels: int = 6,
                   valid: np.ndarray | None = None) -> np.ndarray:
    """`lin` (H, W, 3) blurred per pixel by the Gaussian of its CoC (sigma = coc / 2.4),
    from `levels` blur levels spaced in sigma up to the largest CoC (pixels under half a
    pixel of sigma stay sharp). `valid` (H, W bool): the pixels that were rendered (the
    crop windows of render.region = "crops"); the blur averages over those only, so the
    black of pixels never rendered does not bleed into the windows."""
    import cv2

    sigma = coc / 2.4
    top = float(sigma.max()) if sigma.size else 0.0
    if top < 0.5:
        return lin
    steps = np.linspace(0.0, top, levels)
    out = lin.copy()
    level = np.clip(np.rint(sigma / (top / (levels - 1))).astype(int), 0, levels - 1)
    w = None if valid is None else valid.astype(np.float32)
    src = lin if w is None else lin * w[:, :, None]
    for k in range(1, levels):
        sel = level == k
        if valid is not None:
            sel &= valid
        if sel.any():
            s = float(steps[k])
            blurred = cv2.GaussianBlur(src, (0, 0), sigmaX=s, sigmaY=s)
            if w is not None:
                blurred = blurred / np.maximum(cv2.GaussianBlur(w, (0, 0), sigmaX=s,
                                                                sigmaY=s), 1e-6)[:, :, None]
            out[sel] = blurred[sel]
    return out


def add_noise(lin: np.ndarray, gain: float, read: float, rng: np.random.Generator,
              normal: np.ndarray | None = None) -> np.ndarray:
    """Shot plus read noise: variance gain * x + read^2 at linear signal x; `normal`, the
    standard normal draws to scale (else drawn from `rng` per value)."""
    std = np.sqrt(np.maximum(gain * lin, 0.0) + read * read)
    if normal is None:
        normal = rng.standard_normal(lin.shape)
    return np.clip(lin + std * normal, 0.0, 1.0)


def frame_grain(A: np.ndarray, size: int, rng: np.random.Generator) -> np.ndarray:
    """Standard normal noise (size, size, 3) drawn per pixel of the frame under a crop and
    resampled into it by the crop's map `A` (3 x 3, frame pixels to crop pixels), bilinear
    as crops are cut from frames: grain of the frame's pixel size, its variance lowered
    where the crop averages frame pixels, as it is in a crop of a noisy frame."""
    import cv2

    inv = np.linalg.inv(A)
    corners = inv @ np.array([[0, size, 0, size], [0, 0, size, size], [1, 1, 1, 1]], float)
    x0, y0 = np.floor(corners[:2].min(axis=1)) - 1
    w, h = (np.ceil(corners[:2].max(axis=1)) + 2 - (x0, y0)).astype(int)
    field = rng.standard_normal((h, w, 3)).astype(np.float32)
    M = (A @ np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]]))[:2]
    return cv2.warpAffine(field, M, (size, size), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REFLECT).astype(np.float64)


MIDDLE_GREY = 0.18


def meter_ev(linear: np.ndarray | None, rgb: np.ndarray | None = None,
             valid: np.ndarray | None = None) -> float:
    """The exposure (EV) that puts the log-average luminance (Rec. 709) of a frame's
    scene-linear RGB at MIDDLE_GREY (from its uint8 sRGB when there is no linear), over the
    `valid` pixels; from -6 EV (darker: the bright scenes that would clip) to +1 EV
    (brighter: a black bench stays dark, as a camera's matrix metering keeps it, instead of
    being lifted to grey)."""
    lin = linear if linear is not None else srgb_to_linear(rgb / 255.0)
    lum = np.asarray(lin, dtype=np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    if valid is not None:
        lum = lum[valid]
    key = float(np.exp(np.mean(np.log(lum + 1e-4)))) if lum.size else MIDDLE_GREY
    return float(np.clip(np.log2(MIDDLE_GREY / key), -6.0, 1.0))


def apply_frame(frame, cam: dict, params: dict, rng: np.random.Generator,
                valid: np.ndarray | None = None) -> np.ndarray:
    """A whole frame's uint8 RGB (H, W, 3) as the camera of `params` records it: focused at
    `autofocus_m(cam)`, one pixel being the sensor's width over the frame's width; `frame`
    has rgb, depth and linear (None: decoded from rgb); `valid`, the pixels rendered (None:
    all)."""
    K = np.asarray(cam["cam_K"], dtype=np.float64).reshape(3, 3)
    return apply(frame.rgb, frame.depth, {**params, "focus_m": autofocus_m(cam)},
                 float(K[0, 0]), rng, pitch_m=params["sensor_width_m"] / cam["width"],
                 valid=valid, linear=frame.linear)


def apply_crop(frame, cam: dict, crop_K: np.ndarray, params: dict,
               rng: np.random.Generator) -> np.ndarray:
    """A crop camera's render (S, S, 3) as `apply_frame` would record its pixels of `cam`'s
    frame: the same focus, the blur scaled by the crop's magnification, the noise on the
    frame's grid (`frame_grain`)."""
    K = np.asarray(cam["cam_K"], dtype=np.float64).reshape(3, 3)
    A = crop_K @ np.linalg.inv(K)
    size = frame.rgb.shape[0]
    return apply(frame.rgb, frame.depth, {**params, "focus_m": autofocus_m(cam)},
                 float(crop_K[0, 0]), rng,
                 pitch_m=params["sensor_width_m"] / cam["width"] / A[0, 0],
                 normal=frame_grain(A, size, rng), linear=frame.linear)


def apply(rgb: np.ndarray, depth: np.ndarray, params: dict, focal_px: float,
          rng: np.random.Generator, pitch_m: float = 0.0, valid: np.ndarray | None = None,
          normal: np.ndarray | None = None, linear: np.ndarray | None = None) -> np.ndarray:
    """uint8 RGB (H, W, 3) as the camera of `params` records it; `depth` (metres, 0 = no
    hit), `focal_px` (focal length in these pixels) and `pitch_m` (the sensor width one of
    these pixels spans) place the blur about `params["focus_m"]`; `valid`, the pixels
    rendered; `normal`, the noise's standard normal draws (else from `rng`); `linear`, the
    scene-linear light `rgb` was encoded from (else `rgb` decoded, clipped as it is)."""
    lin = (np.asarray(linear, dtype=np.float64) if linear is not None
           else srgb_to_linear(rgb / 255.0))
    if params.get("fstop") and pitch_m > 0:
        coc = coc_px(depth, params["focus_m"], params["fstop"], focal_px, pitch_m)
        lin = depth_of_field(lin, coc, valid=valid)
    lin = lin * 2.0 ** (params.get("auto_ev", 0.0) + params.get("exposure_ev", 0.0))
    if params.get("noise_gain", 0.0) or params.get("noise_read", 0.0):
        lin = add_noise(np.clip(lin, 0.0, 1.0), params["noise_gain"], params["noise_read"], rng,
                        normal)
    lin = lin * np.array([params.get("wb_r", 1.0), 1.0, params.get("wb_b", 1.0)])
    out = np.rint(linear_to_srgb(lin) * 255.0).astype(np.uint8)
    q = int(params.get("jpeg_quality", 0))
    if q:
        import cv2

        ok, data = cv2.imencode(".jpg", np.ascontiguousarray(out[:, :, ::-1]),
                                [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    return out
