"""Solids for the generated catalog (catalog/generate/__init__.py, families.py): CSG
primitives on manifold3d (watertight by construction) in millimetres, Z the part's main axis,
the ISO metric size table, and `Part` (a solid and the rotations its construction is
symmetric under)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# ISO metric sizes: d, pitch, nut s (across flats), nut m, bolt head k, washer d1 d2 h,
# socket cap dk k s (socket across flats)
ISO = {
    "M2": (2, 0.4, 4.0, 1.6, 1.4, 2.2, 5.0, 0.3, 3.8, 2.0, 1.5),
    "M3": (3, 0.5, 5.5, 2.4, 2.0, 3.2, 7.0, 0.5, 5.5, 3.0, 2.5),
    "M4": (4, 0.7, 7.0, 3.2, 2.8, 4.3, 9.0, 0.8, 7.0, 4.0, 3.0),
    "M5": (5, 0.8, 8.0, 4.7, 3.5, 5.3, 10.0, 1.0, 8.5, 5.0, 4.0),
    "M6": (6, 1.0, 10.0, 5.2, 4.0, 6.4, 12.0, 1.6, 10.0, 6.0, 5.0),
    "M8": (8, 1.25, 13.0, 6.8, 5.3, 8.4, 16.0, 1.6, 13.0, 8.0, 6.0),
    "M10": (10, 1.5, 16.0, 8.4, 6.4, 10.5, 20.0, 2.0, 16.0, 10.0, 8.0),
    "M12": (12, 1.75, 18.0, 10.8, 7.5, 13.0, 24.0, 2.5, 18.0, 12.0, 10.0),
    "M16": (16, 2.0, 24.0, 14.8, 10.0, 17.0, 30.0, 3.0, 24.0, 16.0, 14.0),
    "M20": (20, 2.5, 30.0, 18.0, 12.5, 21.0, 37.0, 3.0, 30.0, 20.0, 17.0),
    "M24": (24, 3.0, 36.0, 21.5, 15.0, 25.0, 44.0, 4.0, 36.0, 24.0, 19.0),
}
SEG = 64  # segments of a round surface (a 64-gon is round at crop resolution)
Z, X, Y = np.eye(3)[2], np.eye(3)[0], np.eye(3)[1]


def _m3():
    import manifold3d

    return manifold3d


@dataclass
class Part:
    solid: object  # manifold3d.Manifold, mm
    generators: list  # (axis (3,), order) rotations the construction is symmetric under
    family: str
    variant: str
    params: dict


# ---- primitives --------------------------------------------------------------------------

def prism(n: int, circumradius: float, height: float, z0: float = 0.0, phase: float = 0.0):
    m3 = _m3()
    pts = [(circumradius * math.cos(phase + 2 * math.pi * k / n),
            circumradius * math.sin(phase + 2 * math.pi * k / n)) for k in range(n)]
    return m3.Manifold.extrude(m3.CrossSection([pts]), height).translate((0, 0, z0))


def cyl(r: float, h: float, z0: float = 0.0, r_top: float | None = None, seg: int = SEG):
    return _m3().Manifold.cylinder(h, r, r if r_top is None else r_top, seg).translate((0, 0, z0))


def box(x: float, y: float, z: float, at=(0.0, 0.0, 0.0)):
    return _m3().Manifold.cube((x, y, z), True).translate(at)


def hex_af(across_flats: float, height: float, z0: float = 0.0):
    """Hexagon prism by its across-flats width, a vertex on +X."""
    return prism(6, across_flats / math.sqrt(3), height, z0)


def thread(r: float, depth: float, pitch: float, length: float, z0: float = 0.0):
    """A single-start round helical thread: a circle offset by `depth` / 2 from the axis,
    extruded with one turn per pitch."""
    m3 = _m3()
    e = depth / 2.0
    pts = [(e + (r - e) * math.cos(2 * math.pi * k / SEG), (r - e) * math.sin(2 * math.pi * k / SEG))
           for k in range(SEG)]
    turns = length / pitch
    n_div = max(8, int(turns * 24))
    return m3.Manifold.extrude(m3.CrossSection([pts]), length, n_div, 360.0 * turns).translate(
        (0, 0, z0))


def chamfer_cone(r: float, height: float, z_face: float, up: bool):
    """A 30-degree cone that, intersected with a hexagon prism of circumradius r, chamfers
    the face at z_face down to the flats' circle (0.87 r), as nuts are chamfered."""
    r_face = r * 0.85
    h = (r * 3.0 - r_face) * math.tan(math.radians(30))
    if up:  # keeps material below the face, narrowing towards it
        return cyl(r * 3.0, h, z_face - h, r_top=r_face)
    return cyl(r_face, h, z_face, r_top=r * 3.0)


def bolt_circle(solid, n: int, radius: float, hole_r: float, phase: float = 0.0):
    for k in range(n):
        a = phase + 2 * math.pi * k / n
        solid = solid - cyl(hole_r, 1000, -500, seg=32).translate(
            (radius * math.cos(a), radius * math.sin(a), 0))
    return solid




def _size(rng, lo="M3", hi="M24"):
    """An ISO metric size from `lo` to `hi`, uniformly."""
    keys = list(ISO)
    return keys[int(rng.integers(keys.index(lo), keys.index(hi) + 1))]


def _shank(d, pitch, length, z0, threads):
    if threads:
        return thread(d / 2, max(pitch * 0.6, d * 0.08), max(pitch, d * 0.3), length, z0)
    return cyl(d / 2, length, z0)
