"""Reading Cycles' multi-layer pass EXR back: RGB, z-depth and object index.

Blender writes one part per pass (`ViewLayer.Combined`, `ViewLayer.Depth`,
`ViewLayer.Object Index`); the OpenEXR package reads them without Blender.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

CLIP_END = 20.0  # camera clip distance, metres: depth at or beyond it is "no hit"


def srgb(linear: np.ndarray) -> np.ndarray:
    """8-bit sRGB of scene-linear RGB (what a frame's rgb is)."""
    c = np.clip(linear, 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return (s * 255.0 + 0.5).astype(np.uint8)


def _channels(path: str | Path) -> dict[str, np.ndarray]:
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        chans = {}
        for part in f.parts:
            for name, ch in part.channels.items():
                chans[f"{part.name}.{name}"] = ch.pixels
    return chans


LOW_DISK_BYTES = 256 * 1024 * 1024  # a pass file Cycles could not finish on a disk this full


def _pick(chans: dict, path, *suffixes) -> np.ndarray:
    for k, v in chans.items():
        if any(k.endswith(s) for s in suffixes):
            return v
    raise KeyError(f"{path}: no channel ending in {suffixes}; have {sorted(chans)}")


@contextmanager
def _written_whole(path):
    """Reading a pass file inside: one that fails to read (OpenEXR cannot open it, or it is
    short of channels) on a disk with under LOW_DISK_BYTES free is raised as what it is, a
    full disk (ENOSPC: the build stops on it, workers.DISK_ERRNOS), not as a scene's error.
    Blender reports nothing when it cannot finish writing the file."""
    try:
        yield
    except (KeyError, RuntimeError) as exc:
        import errno
        import shutil

        folder = Path(path).parent
        try:
            free = shutil.disk_usage(folder).free
        except OSError:
            raise exc from None
        if free >= LOW_DISK_BYTES:
            raise
        raise OSError(errno.ENOSPC, f"No space left on device: Cycles could not finish the pass "
                                    f"file {path} ({free // 2**20} MB free in {folder}); free "
                                    f"space there, or point TMPDIR at a larger disk, and re-run",
                      str(path)) from exc


def read_exr_normals(path: str | Path) -> np.ndarray:
    """(H, W, 3) world-space shading normals from the Normal pass."""
    with _written_whole(path):
        chans = _channels(path)
        normal = np.stack([_pick(chans, path, f"Normal.{c}") for c in "XYZ"], axis=-1)
    return normal.astype(np.float32)


def read_exr(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rgb uint8 sRGB, depth float32 metres with 0 = no hit, instance ids int32, linear
    float32 RGB as Cycles rendered it, unclipped) from a pass EXR."""
    with _written_whole(path):
        chans = _channels(path)

        def pick(*suffixes):
            return _pick(chans, path, *suffixes)

        rgb = np.stack([pick("Combined.R"), pick("Combined.G"), pick("Combined.B")], axis=-1)
        depth = np.asarray(pick("Depth.Z", "Depth.V"), dtype=np.float32)
        idx = np.asarray(pick("IndexOB.X", "Object Index.X", "IndexOB.V"), dtype=np.float32)
    depth = np.where(np.isfinite(depth) & (depth < CLIP_END * 0.999), depth, 0.0)
    return (srgb(rgb), depth.astype(np.float32), np.rint(idx).astype(np.int32),
            np.asarray(rgb, dtype=np.float32))
