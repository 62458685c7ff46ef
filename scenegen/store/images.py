"""Image codecs of the shards.

Schema 2 stores crops as filtered raw arrays ("SGA1"): a 16-byte header, then the pixels.
RGB values are replaced by their difference to the pixel above (mod 256, PNG's "Up" filter),
which Parquet's zstd then compresses about as well as PNG (25.5 KB against 26 KB a crop),
while decoding is a running sum down the rows, vectorised over a whole batch (PNG decoding
costs ~166 us a crop here). Depth is stored unfiltered (zstd already takes it to 4.4 KB),
masks as packed bits. Schema 1 shards hold PNG, and the depth views of schemas 1 and 2 are
16-bit PNG; every decoder here reads both, telling them apart by the first bytes. PNG needs
OpenCV (`pip install "scenegen[png]"`), imported only when a PNG is met: the SGA1 path is
numpy alone, so the reader installs without it.

    header  "<4sccBxII": b"SGA1", dtype (b"B" uint8, b"H" uint16, b"1" bits),
            filter (b"u" difference to the row above, b"n" none), channels, pad, height, width
    payload uint8/uint16 little-endian (H, W[, C]) row-major; bits: numpy.packbits(H*W)

Decoding it without scenegen (numpy only):

    dt, flt, c, h, w = struct.unpack_from("<4sccBxII", buf)[1:]
    a = np.frombuffer(buf, {b"B": np.uint8, b"H": "<u2"}[dt], offset=16).reshape(h, w, c)
    if flt == b"u": a = np.cumsum(a, axis=0, dtype=a.dtype)   # wraps, as encoded
"""

from __future__ import annotations

import struct

import numpy as np

MAGIC = b"SGA1"
HEADER = struct.Struct("<4sccBxII")
_DTYPES = {b"B": np.dtype(np.uint8), b"H": np.dtype("<u2")}
# what decoding a damaged or foreign cell raises: a corrupt PNG or header (ValueError,
# struct.error), an unknown dtype code (KeyError), an empty cell (TypeError), a short body
DECODE_ERRORS = (ValueError, struct.error, KeyError, TypeError, IndexError)


def encode_array(a: np.ndarray, up: bool = True) -> bytes:
    """(H, W) or (H, W, C) uint8 / uint16 -> SGA1 bytes, "Up" filtered if `up`."""
    a = np.ascontiguousarray(a)
    code = {np.dtype(np.uint8): b"B", np.dtype(np.uint16): b"H"}[a.dtype]
    h, w = a.shape[:2]
    c = a.shape[2] if a.ndim == 3 else 1
    if up:
        d = a.copy()
        d[1:] -= a[:-1]  # wraps mod 2^bits
        a = d
    return HEADER.pack(MAGIC, code, b"u" if up else b"n", c, h, w) + a.astype(
        _DTYPES[code], copy=False).tobytes()


def encode_bits(mask: np.ndarray) -> bytes:
    h, w = mask.shape
    return HEADER.pack(MAGIC, b"1", b"n", 1, h, w) + np.packbits(mask.astype(bool)).tobytes()


def is_array(data) -> bool:
    return bytes(data[:4]) == MAGIC


def decode_array(data) -> np.ndarray:
    """SGA1 bytes (or a uint8 numpy row of them) -> the array ((H, W) bool for bits)."""
    return decode_arrays(np.frombuffer(data, np.uint8)[None])[0]


def decode_arrays(rows: np.ndarray, inplace: bool = False) -> np.ndarray:
    """(B, L) uint8 rows of equal SGA1 headers -> (B, H, W[, C]) arrays in one pass.
    `inplace`: `rows` is a scratch copy the filter may be undone in (no further copy)."""
    code, flt, c, h, w = _header(rows[0])
    if len(rows) > 1 and not (rows[:, :HEADER.size] == rows[0, :HEADER.size]).all():
        return np.stack([decode_array(r) for r in rows])
    body = rows[:, HEADER.size:]
    B = len(rows)
    if code == b"1":
        return np.unpackbits(body, axis=1, count=h * w).reshape(B, h, w).view(bool)
    dt = _DTYPES[code]
    shape = (B, h, w, c) if c > 1 else (B, h, w)
    if flt == b"n":
        try:  # a strided view when the rows are aligned (no copy)
            return body.view(dt).reshape(shape)
        except ValueError:
            return np.ascontiguousarray(body).view(dt).reshape(shape)
    if inplace and rows.flags.writeable and dt.itemsize == 1:
        a = body.reshape(B, h, w * c)  # a view of the scratch rows
    else:
        a = np.array(body).view(dt).reshape(B, h, w * c)  # a writable copy
    _unfilter(a)
    return a.reshape(shape)


def _header(row: np.ndarray) -> tuple[bytes, bytes, int, int, int]:
    """(dtype code, filter, channels, height, width) of an SGA1 row's header, or a
    ValueError naming what it is not."""
    magic, code, flt, c, h, w = HEADER.unpack(bytes(row[:HEADER.size]))
    if magic != MAGIC or code not in (b"1", *_DTYPES) or flt not in (b"u", b"n"):
        raise ValueError(f"not a known SGA1 array (magic {magic!r}, dtype {code!r}, filter "
                         f"{flt!r}): written by a newer scenegen?")
    return code, flt, c, h, w


def _unfilter(a: np.ndarray) -> None:
    """The "Up" filter undone in place on (B, H, W * C) rows: a running sum down them."""
    if len(a) == 1:
        a[0] = np.cumsum(a[0], axis=0, dtype=a.dtype)
    else:  # row by row over the whole batch: contiguous adds, ~2x numpy's cumsum here
        for y in range(1, a.shape[1]):
            np.add(a[:, y], a[:, y - 1], out=a[:, y])


def row_shape(row: np.ndarray) -> tuple[tuple[int, ...], np.dtype]:
    """(shape, dtype) that an SGA1 row decodes to, from its header alone (bool for bits)."""
    code, _, c, h, w = _header(row)
    dt = np.dtype(bool) if code == b"1" else _DTYPES[code]
    return ((h, w, c) if c > 1 else (h, w)), dt


def decode_rows(col: np.ndarray, rows: np.ndarray, out: np.ndarray | None = None
                ) -> np.ndarray:
    """Rows `rows` of a column of SGA1 rows ((N, L) uint8, equal headers) decoded to
    (B, H, W[, C]) arrays, written into `out` (a C-contiguous array of that shape and dtype:
    bool for bits) or a new one. Into `out` the pixels are copied from the column straight
    into it and unfiltered there, one pass each, where decoding and then placing them costs
    a copy more. Rows of other headers than the first decode one by one."""
    rows = np.asarray(rows, np.int64)
    head = col[rows[0], :HEADER.size]
    code, flt, c, h, w = _header(head)
    B = len(rows)
    if B > 1 and not (col[rows, :HEADER.size] == head).all():
        got = decode_arrays(col[rows])
        if out is None:
            return got
        out[...] = got
        return out
    body = col[:, HEADER.size:]
    if code == b"1":
        bits = np.unpackbits(body[rows], axis=1, count=h * w).reshape(B, h, w).view(bool)
        if out is None:
            return bits
        out[...] = bits
        return out
    dt = _DTYPES[code]
    shape = (B, h, w, c) if c > 1 else (B, h, w)
    if out is None:  # a fancy-indexed copy (the fastest gather), unfiltered in place
        return decode_arrays(col[rows], inplace=True)
    if out.shape != shape or out.dtype != dt or not out.flags.c_contiguous:
        raise ValueError(f"out: a C-contiguous {dt} array of shape {shape}, not {out.dtype} "
                         f"{out.shape}")
    flat = out.reshape(B, h * w * c).view(np.uint8)
    for j, r in enumerate(rows.tolist()):  # row copies: np.take of a strided view is 3x slower
        flat[j] = body[r]
    if flt == b"u":
        _unfilter(out.reshape(B, h, w * c))
    return out


def _cv2():
    """OpenCV, for PNG only (schema-1 crops, older depth views, thumbnails)."""
    try:
        import cv2
    except ImportError:
        raise ImportError('this dataset holds PNG images (schema 1, or depth views written '
                          'before schema 3), which need OpenCV: pip install "scenegen[png]" '
                          '(or opencv-python-headless)') from None
    return cv2


def encode_png(img: np.ndarray, level: int = 1) -> bytes:
    """PNG bytes. Level 0 (stored) decodes about 2.7x faster than level 1 here, and the
    Parquet column's zstd then compresses it to about the size of a level-1 PNG."""
    cv2 = _cv2()
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, level])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def decode_png(data, flags: int = -1) -> np.ndarray:
    """PNG bytes -> the image as stored (flags: cv2.IMREAD_*, default -1 = UNCHANGED)."""
    cv2 = _cv2()
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise ValueError("corrupt PNG in dataset row")
    return img


def _payload(data):
    """The encoded bytes of a cell: a Hugging Face Image cell ({"bytes", "path"},
    output.images = "png") holds them under "bytes"."""
    return data["bytes"] if isinstance(data, dict) else data


def image_cell(png: bytes) -> dict:
    """PNG bytes as a cell of the Hugging Face `datasets` Image feature (output.images = png)."""
    return {"bytes": png, "path": None}


def png_rgb(rgb: np.ndarray) -> bytes:
    """(S, S, 3) uint8 RGB -> an 8-bit RGB PNG (output.images = png)."""
    return encode_png(np.ascontiguousarray(rgb[:, :, ::-1]))


def png_mask(mask: np.ndarray) -> bytes:
    """(S, S) bool -> an 8-bit PNG, 0 / 255 (output.images = png)."""
    return encode_png(mask.astype(np.uint8) * 255)




def encode_rgb(rgb: np.ndarray) -> bytes:
    """(S, S, 3) uint8 RGB -> SGA1 (schema 2)."""
    return encode_array(rgb)


def decode_rgb(data) -> np.ndarray:
    data = _payload(data)
    if is_array(data):
        return decode_array(data)
    return decode_png(data, 1)[:, :, ::-1].copy()  # schema 1: cv2.IMREAD_COLOR gives BGR


def encode_mask(mask: np.ndarray) -> bytes:
    """(S, S) bool -> SGA1 packed bits (schema 2)."""
    return encode_bits(mask)


def decode_mask(data) -> np.ndarray:
    data = _payload(data)
    if is_array(data):
        return decode_array(data)
    return decode_png(data, 0) > 127  # schema 1: PNG 0 / 255 (0 = cv2.IMREAD_GRAYSCALE)




def depth_to_uint16(depth_m: np.ndarray, scale_mm: float) -> np.ndarray:
    """Metric z-depth as uint16 steps of `scale_mm` (0 = no hit); ValueError where a depth
    is past the 65535 steps (never stored clipped: the config check bounds the rig's depths,
    config.farthest_depth_m, so this is a camera drawn past 4 standard deviations)."""
    steps = np.rint(depth_m * 1000.0 / scale_mm)  # (in the input's dtype, as always)
    if steps.size and steps.max() > 65535:
        raise ValueError(f"a depth of {float(np.max(depth_m)):.3f} m is past the "
                         f"{65535 * scale_mm / 1000:.4f} m that 16-bit depth holds at "
                         f"crops.depth_scale_mm = {scale_mm}: set a larger crops.depth_scale_mm "
                         f"(or bring the cameras closer)")
    return np.clip(steps, 0, 65535).astype(np.uint16)


def decode_depth(data, scale_mm: float) -> np.ndarray:
    data = _payload(data)
    raw = decode_array(data) if is_array(data) else decode_png(data)
    return raw.astype(np.float32) * np.float32(scale_mm / 1000.0)


def encode_unit_depth(n: np.ndarray, up: bool = False) -> bytes:
    """A normalised depth view in [0, 1] -> uint16 SGA1 (value / 65535), "Up"-filtered if
    `up` (depth views since VIEWS_VERSION v2: 12 % fewer bytes after zstd)."""
    return encode_array(unit_to_uint16(n), up=up)




def unit_to_uint16(n: np.ndarray) -> np.ndarray:
    """A normalised depth view in [0, 1] as stored: value / 65535."""
    return np.rint(n * 65535.0).astype(np.uint16)


def decode_raw(data) -> np.ndarray:
    """A cell's array as stored, SGA1 or PNG (a Hugging Face Image cell too): uint16 depth and
    instance ids (an RGB PNG comes back BGR: decode_rgb for colour)."""
    data = _payload(data)
    return decode_array(data) if is_array(data) else decode_png(data)


def decode_unit_depth(data) -> np.ndarray:
    """Schema 3 SGA1, or the 16-bit PNG of schemas 1 and 2 and of output.images = png."""
    raw = decode_raw(data)
    return raw.astype(np.float32) / 65535.0


# Each image column's cell decoded to the array as stored, and that array encoded in either
# layout: the writers (crops/rows.py, pipeline/shard.py, crops/depth_views.py) and
# `scenegen convert` all encode through encode_cell, so a converted file is a built one
_AS_STORED = {"rgb": decode_rgb, "mask_visib": decode_mask}  # the rest: decode_raw (uint16)


def stored_array(name: str, data) -> np.ndarray:
    """The array a cell of image column `name` holds (rgb: RGB; mask_visib: bool; depth,
    instance and depth views: the stored uint16)."""
    return _AS_STORED.get(name, decode_raw)(data)


IMAGE_CELLS = ("rgb", "mask_visib", "depth", "instance")  # of crops, frames, depth views


def recode_row(row: dict, images: str, depth_view: bool = False) -> dict:
    """A row of a crops, frames or (`depth_view`) depth views table with its image cells in
    the `images` layout (the other cells as they are)."""
    return {k: (encode_cell(k, stored_array(k, v), images, up=depth_view)
                if k in IMAGE_CELLS else v) for k, v in row.items()}


def encode_cell(name: str, a: np.ndarray, images: str, up: bool = False):
    """`stored_array`'s array as a cell of `images` ("sga1" or "png") layout; `up`: a
    16-bit SGA1 cell "Up"-filtered (a depth view's since views_key v2; a crop's or a
    frame's depth and ids are not)."""
    if name == "rgb":
        return image_cell(png_rgb(a)) if images == "png" else encode_rgb(a)
    if name == "mask_visib":
        return image_cell(png_mask(a)) if images == "png" else encode_mask(a)
    return image_cell(encode_png(a)) if images == "png" else encode_array(a, up=up)


# output.object_coords (crops/coords.py writes them)
def decode_xyz(data, lo, step: float) -> np.ndarray:
    """A row's xyz cell -> (S, S, 3) float32 model-frame metres, NaN where no hit."""
    return xyz_from_stored(decode_array(data), lo, step)


def decode_normals(data) -> np.ndarray:
    """A row's normals cell -> (S, S, 3) float32 unit normals, 0 where no hit."""
    return normals_from_stored(decode_array(data))


def xyz_from_stored(q: np.ndarray, lo, step) -> np.ndarray:
    """Stored xyz values (..., 3) uint16 -> float32 metres, NaN where 0 (`lo` and `step`
    broadcast against q: (3,) and a scalar for one cell)."""
    out = (np.asarray(lo, np.float64) + (q.astype(np.float64) - 1.0) * step).astype(np.float32)
    out[q[..., 0] == 0] = np.nan
    return out


def normals_from_stored(q: np.ndarray) -> np.ndarray:
    """Stored normal values (..., 3) uint16 -> float32 unit normals, 0 where 0."""
    out = ((q.astype(np.float64) - 1.0) / 32767.0 - 1.0).astype(np.float32)
    out[q[..., 0] == 0] = 0.0
    return out
