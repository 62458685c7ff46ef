"""Distractors ([clutter]): simple shapes settled with the parts, never cropped.

Each distractor of a spec (`spec["distractors"]`, drawn by appearance/look.py) is a box,
cylinder, sphere or capsule of its drawn size, centred on its origin. Its render mesh and its
collision shape (the same convex solid) are written once per shape into OUT/distractors/,
named by the shape, so every shard of a dataset shares them.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

import numpy as np

FOLDER = "distractors"


def key(d: dict) -> str:
    """The shape's name: kind and size."""
    blob = json.dumps([d["kind"], d["size_m"]], separators=(",", ":"))
    return f"distractor-{d['kind']}-{hashlib.sha1(blob.encode()).hexdigest()[:10]}"


def mesh(d: dict):
    """The trimesh solid: box of size_m, cylinder and capsule of radius size_m[0] / 2 and
    height size_m[2], sphere of radius size_m[0] / 2 (made once per shape and process;
    placement, mass and the files all ask for it)."""
    return _solid(d["kind"], tuple(d["size_m"]))


@functools.lru_cache(maxsize=256)
def _solid(kind: str, size: tuple[float, float, float]):
    import trimesh

    a, b, c = size
    if kind == "box":
        return trimesh.creation.box((a, b, c))
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=a / 2, height=c, sections=32)
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=a / 2)
    if kind == "capsule":
        return trimesh.creation.capsule(height=c, radius=a / 2, count=[16, 16])
    raise ValueError(f"distractor kind {kind!r}: not one of box, cylinder, sphere, capsule")


def files(d: dict, root: Path) -> tuple[Path, Path]:
    """(render mesh .ply, collision shape .obj) of the shape under root/distractors/, written
    atomically the first time."""
    folder = Path(root) / FOLDER
    ply, obj = folder / f"{key(d)}.ply", folder / f"{key(d)}.obj"
    if not (ply.exists() and obj.exists()):
        folder.mkdir(parents=True, exist_ok=True)
        m = mesh(d)
        for path, kind in ((ply, "ply"), (obj, "obj")):
            tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
            m.export(tmp, file_type=kind)
            os.replace(tmp, path)
    return ply, obj


def radius(d: dict) -> float:
    """The bounding sphere's radius (placement keeps these apart)."""
    return 0.5 * float(np.linalg.norm(mesh(d).extents))


def volume(d: dict) -> float:
    return float(abs(mesh(d).volume))
