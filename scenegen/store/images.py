"""Image codecs of the shards: PNG in and out, depth in BOP's uint16 scaled form."""

from __future__ import annotations

import cv2
import numpy as np


def encode_png(img: np.ndarray, level: int = 1) -> bytes:
    """PNG bytes. Level 0 (stored) decodes about 2.7x faster than level 1 here, and the
    Parquet column's zstd then compresses it to about the size of a level-1 PNG."""
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, level])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def decode_png(data: bytes, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise ValueError("corrupt PNG in dataset row")
    return img


def encode_rgb(rgb: np.ndarray) -> bytes:
    """(S, S, 3) uint8 RGB -> PNG (stored)."""
    return encode_png(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), level=0)


def decode_rgb(data: bytes) -> np.ndarray:
    return cv2.cvtColor(decode_png(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def encode_mask(mask: np.ndarray) -> bytes:
    """(S, S) bool -> 8-bit PNG, 0 / 255."""
    return encode_png(mask.astype(np.uint8) * 255)


def decode_mask(data: bytes) -> np.ndarray:
    return decode_png(data, cv2.IMREAD_GRAYSCALE) > 127


def encode_depth(depth_m: np.ndarray, scale_mm: float) -> bytes:
    """Metric z-depth -> 16-bit PNG, mm = value * scale_mm (BOP), 0 = no hit."""
    v = np.clip(np.rint(depth_m * 1000.0 / scale_mm), 0, 65535).astype(np.uint16)
    return encode_png(v, level=0)


def decode_depth(data: bytes, scale_mm: float) -> np.ndarray:
    return decode_png(data).astype(np.float32) * np.float32(scale_mm / 1000.0)


def encode_unit_depth(n: np.ndarray) -> bytes:
    """A normalised depth view in [0, 1] -> 16-bit PNG (value / 65535)."""
    return encode_png(np.rint(n * 65535.0).astype(np.uint16))


def decode_unit_depth(data: bytes) -> np.ndarray:
    return decode_png(data).astype(np.float32) / 65535.0
