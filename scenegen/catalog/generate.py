"""`scenegen models generate`: a procedural hardware catalog with symmetry known by construction.

Every part is a CSG solid (manifold3d, so watertight) in millimetres, built in a frame whose
Z is its main axis, with ISO / DIN dimensions where the standards give them (nuts ISO 4032,
hex bolts ISO 4017, socket cap screws ISO 4762, washers ISO 7089, M2 to M24) and seeded
random proportions elsewhere. Each builder returns the solid and the generators of its
rotation group as they follow from the construction (an n-fold axis, a half turn about a
perpendicular axis), including what breaks them: a keyway, one off-centre hole, a chamfer on
one face, a flange on one end. The labels are the orders of the closed group, arranged as the
catalog's symmetry frame arranges them (Z the highest order, X a 2-fold axis where there is
one), in the labels format `scenegen build --labels` reads.

Threads (`threads=True`) are single-start helices (a twisted eccentric extrusion) on the
families that have them; by the README's symmetry rule a helix whose depth is well over half a
crop pixel breaks every rotation about the part's axis, and the labels say so.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from itertools import permutations
from pathlib import Path

import numpy as np

from ..posemath.rotations import axis_angle_matrix
from ..posemath.symmetry import (
    INF,
    PROXY_ORDER,
    axis_order,
    closure,
    frame_key,
    is_valid,
    order_rank,
    orders_to_ints,
)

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


# ---- families ----------------------------------------------------------------------------
# Each: (rng, size, threads) -> Part. Generators: (axis, order); INF for a round axis.

def _size(rng, lo="M3", hi="M24"):
    keys = list(ISO)
    return keys[int(rng.integers(keys.index(lo), keys.index(hi) + 1))]


def hex_nut(rng, threads):
    size = _size(rng)
    d, _, s, m, *_ = ISO[size]
    variant = str(rng.choice(["plain", "chamfered", "one_chamfer", "flanged", "nylon_insert",
                              "castle"]))
    nut = hex_af(s, m, -m / 2)
    gens = [(Z, 6), (X, 2)]
    rc = s / math.sqrt(3)
    if variant in ("chamfered", "one_chamfer"):
        nut = nut ^ chamfer_cone(rc, m, m / 2, up=True)
        if variant == "chamfered":
            nut = nut ^ chamfer_cone(rc, m, -m / 2, up=False)
        else:
            gens = [(Z, 6)]
    elif variant == "flanged":
        nut = nut + cyl(s * 0.7, m * 0.25, -m / 2 - m * 0.25)
        gens = [(Z, 6)]
    elif variant == "nylon_insert":
        nut = nut + cyl(s * 0.45, m * 0.45, m / 2)
        gens = [(Z, 6)]
    elif variant == "castle":
        top = hex_af(s, m * 0.5, m / 2)
        for k in range(3):  # 6 slots through the flats' centres
            top = top - box(s * 2, d * 0.35, m * 0.4, at=(0, 0, m / 2 + m * 0.3)).rotate(
                (0, 0, 30 + 60 * k))
        nut = nut + top
        gens = [(Z, 6)]
    nut = nut - cyl(d / 2, 1000, -500)
    return Part(nut, gens, "hex_nut", variant, {"size": size})


def square_nut(rng, threads):
    size = _size(rng, "M3", "M16")
    d, _, s, m, *_ = ISO[size]
    nut = prism(4, s / math.sqrt(2), m * 0.8, -m * 0.4, phase=math.pi / 4) - cyl(d / 2, 1000, -500)
    return Part(nut, [(Z, 4), (X, 2)], "square_nut", "plain", {"size": size})


def washer(rng, threads):
    size = _size(rng)
    d, *_ = ISO[size]
    d1, d2, h = ISO[size][5:8]
    variant = str(rng.choice(["plain", "fender", "split_lock"]))
    if variant == "fender":
        d2 = d2 * float(rng.uniform(1.8, 2.6))
    ring = cyl(d2 / 2, h, -h / 2) - cyl(d1 / 2, 1000, -500)
    gens = [(Z, INF), (X, 2)]
    if variant == "split_lock":
        ring = ring - box(d2, d2 * 0.08, h * 4, at=(d2 / 2, 0, 0))  # the gap on +X
        gens = [(X, 2)]
    return Part(ring, gens, "washer", variant, {"size": size, "od": round(d2, 3)})


def _shank(d, pitch, length, z0, threads):
    if threads:
        return thread(d / 2, max(pitch * 0.6, d * 0.08), max(pitch, d * 0.3), length, z0)
    return cyl(d / 2, length, z0)


def hex_bolt(rng, threads):
    size = _size(rng, "M4", "M24")
    d, pitch, s, _, k, *_ = ISO[size]
    length = d * float(rng.choice([2.5, 3, 4, 5, 6]))
    bolt = hex_af(s, k, length) + _shank(d, pitch, length, 0.0, threads)
    return Part(bolt, [] if threads else [(Z, 6)], "hex_bolt", "threaded" if threads else "plain",
                {"size": size, "length": length})


def socket_cap_screw(rng, threads):
    size = _size(rng, "M3", "M20")
    d, pitch, *_ = ISO[size]
    dk, kh, ss = ISO[size][8:11]
    length = d * float(rng.choice([2, 3, 4, 5]))
    head = cyl(dk / 2, kh, length) - hex_af(ss, kh, length + kh * 0.45)
    screw = head + _shank(d, pitch, length, 0.0, threads)
    return Part(screw, [] if threads else [(Z, 6)], "socket_cap_screw",
                "threaded" if threads else "plain", {"size": size, "length": length})


def set_screw(rng, threads):
    size = _size(rng, "M4", "M20")
    d, pitch, *_ = ISO[size]
    ss = ISO[size][10] * 0.6
    length = d * float(rng.uniform(1.0, 2.5))
    screw = _shank(d, pitch, length, -length / 2, threads) - hex_af(ss, length, length * 0.1)
    return Part(screw, [] if threads else [(Z, 6)], "set_screw",
                "threaded" if threads else "plain", {"size": size, "length": round(length, 3)})


def dowel_pin(rng, threads):
    d = float(rng.choice([2, 3, 4, 5, 6, 8, 10, 12]))
    length = d * float(rng.uniform(3, 8))
    c = d * 0.1
    pin = (cyl(d / 2 - c, c, -length / 2, r_top=d / 2) + cyl(d / 2, length - 2 * c, -length / 2 + c)
           + cyl(d / 2, c, length / 2 - c, r_top=d / 2 - c))
    return Part(pin, [(Z, INF), (X, 2)], "dowel_pin", "chamfered", {"d": d, "length": round(length, 3)})


def clevis_pin(rng, threads):
    d = float(rng.choice([4, 5, 6, 8, 10, 12]))
    length = d * float(rng.uniform(3, 6))
    pin = cyl(d / 2, length, 0) + cyl(d * 0.8, d * 0.35, length)
    pin = pin - cyl(d * 0.15, 1000, -500).rotate((0, 90, 0)).translate((0, 0, d * 0.6))
    return Part(pin, [(Z, 2)], "clevis_pin", "cross_hole", {"d": d, "length": round(length, 3)})


def spacer(rng, threads):
    od = float(rng.uniform(6, 30))
    length = od * float(rng.uniform(0.3, 3))
    variant = str(rng.choice(["plain", "flanged"]))
    s = cyl(od / 2, length, -length / 2)
    gens = [(Z, INF), (X, 2)]
    if variant == "flanged":
        s = s + cyl(od * 0.85, length * 0.15 + 1, -length / 2 - length * 0.15 - 1)
        gens = [(Z, INF)]
    s = s - cyl(od * float(rng.uniform(0.2, 0.4)), 1000, -500)
    return Part(s, gens, "spacer", variant, {"od": round(od, 3), "length": round(length, 3)})


def l_bracket(rng, threads):
    w, t = float(rng.uniform(15, 40)), float(rng.uniform(2, 6))
    a = float(rng.uniform(25, 60))
    equal = bool(rng.random() < 0.5)
    b = a if equal else a * float(rng.uniform(1.3, 2.0))
    legs = box(a, w, t, at=(a / 2, 0, t / 2)) + box(t, w, b, at=(t / 2, 0, b / 2))
    hole = cyl(w * 0.15, 1000, -500, seg=32)
    legs = legs - hole.translate((a * 0.6, 0, 0))
    legs = legs - hole.rotate((0, 90, 0)).translate((0, 0, a * 0.6 if equal else b * 0.6))
    gens = [(np.array([1.0, 0, 1.0]) / math.sqrt(2), 2)] if equal else []
    return Part(legs, gens, "l_bracket", "equal" if equal else "unequal",
                {"a": round(a, 3), "b": round(b, 3), "width": round(w, 3)})


def u_bracket(rng, threads):
    w, t = float(rng.uniform(15, 40)), float(rng.uniform(2, 5))
    base, hgt = float(rng.uniform(25, 60)), float(rng.uniform(10, 40))
    u = (box(base, w, t, at=(0, 0, t / 2)) + box(t, w, hgt, at=(-base / 2 + t / 2, 0, hgt / 2))
         + box(t, w, hgt, at=(base / 2 - t / 2, 0, hgt / 2)))
    hole = cyl(w * 0.15, 1000, -500, seg=32)
    variant = str(rng.choice(["two_holes", "one_hole"]))
    if variant == "two_holes":
        u = u - hole.translate((base * 0.25, 0, 0)) - hole.translate((-base * 0.25, 0, 0))
        gens = [(Z, 2)]
    else:
        u = u - hole.translate((base * 0.2, w * 0.15, 0))
        gens = []
    return Part(u, gens, "u_bracket", variant, {"base": round(base, 3), "height": round(hgt, 3)})


def t_bracket(rng, threads):
    w, t = float(rng.uniform(15, 30)), float(rng.uniform(2, 5))
    bar, stem = float(rng.uniform(40, 80)), float(rng.uniform(20, 50))
    tb = box(bar, w, t, at=(0, 0, t / 2)) + box(w, stem, t, at=(0, -stem / 2 - w / 2 + 0.01, t / 2))
    hole = cyl(w * 0.18, 1000, -500, seg=32)
    tb = tb - hole.translate((bar * 0.35, 0, 0)) - hole.translate((-bar * 0.35, 0, 0))
    tb = tb - hole.translate((0, -stem * 0.7, 0))
    # flat: a half turn about its in-plane axis of mirror symmetry (Y) maps it onto itself
    return Part(tb, [(Y, 2)], "t_bracket", "holes",
                {"bar": round(bar, 3), "stem": round(stem, 3)})


def plate(rng, threads):
    t = float(rng.uniform(2, 8))
    variant = str(rng.choice(["rect_grid", "square_four", "odd_hole"]))
    if variant == "square_four":
        a = float(rng.uniform(30, 80))
        p = box(a, a, t) - _grid(a * 0.35, a * 0.35, a * 0.06)
        gens = [(Z, 4), (X, 2)]
    else:
        a, b = float(rng.uniform(40, 90)), float(rng.uniform(20, 35))
        p = box(a, b, t) - _grid(a * 0.38, b * 0.3, b * 0.08)
        gens = [(Z, 2), (X, 2)]
        if variant == "odd_hole":
            p = p - cyl(b * 0.12, 1000, -500, seg=32).translate((a * 0.12, b * 0.15, 0))
            gens = []
    return Part(p, gens, "plate", variant, {"t": round(t, 3)})


def _grid(hx, hy, r):
    holes = None
    for sx in (-1, 1):
        for sy in (-1, 1):
            h = cyl(r, 1000, -500, seg=32).translate((sx * hx, sy * hy, 0))
            holes = h if holes is None else holes + h
    return holes


def spur_gear(rng, threads):
    n = int(rng.integers(12, 61))
    module = float(rng.uniform(0.8, 2.5))
    r = module * n / 2
    width = float(rng.uniform(4, 15))
    g = _toothed(n, r, module, width)
    variant = str(rng.choice(["plain", "lightening", "keyway", "hub", "two_holes"]))
    bore = r * 0.25
    g = g - cyl(bore, 1000, -500)
    gens = [(Z, n), (X, 2)]
    if variant == "lightening":
        k = int(rng.choice([3, 4, 5, 6]))
        g = bolt_circle(g, k, r * 0.55, r * 0.15)
        gens = [(Z, math.gcd(n, k)), (X, 2)]
    elif variant == "keyway":  # a deep keyway on +X: only the half turn about X remains
        g = g - box(bore * 1.6, bore * 0.6, 1000, at=(bore, 0, 0))
        gens = [(X, 2)]
    elif variant == "hub":
        g = g + cyl(bore * 1.8, width * 0.6, width / 2) - cyl(bore, 1000, -500)
        gens = [(Z, n)]
    elif variant == "two_holes":  # two small mounting holes on X: a few tenths of a percent
        # of the surface that a camera sees; they leave the half turns only
        g = bolt_circle(g, 2, r * 0.55, r * float(rng.uniform(0.018, 0.026)))
        gens = [(Z, math.gcd(n, 2)), (X, 2)]
    return Part(g, gens, "spur_gear", variant, {"teeth": n, "module": round(module, 3)})


def sprocket(rng, threads):
    n = int(rng.integers(10, 41))
    pitch = float(rng.uniform(6, 13))
    r = pitch / (2 * math.sin(math.pi / n))  # pitch circle
    width = float(rng.uniform(3, 8))
    s = cyl(r + pitch * 0.3, width, -width / 2)
    for k in range(n):  # roller seats between the teeth; a tooth is on +X
        a = 2 * math.pi * (k + 0.5) / n
        s = s - cyl(pitch * 0.31, 1000, -500, seg=32).translate((r * math.cos(a), r * math.sin(a), 0))
    s = s - cyl(r * 0.2, 1000, -500)
    return Part(s, [(Z, n), (X, 2)], "sprocket", "plain", {"teeth": n, "pitch": round(pitch, 3)})


def _toothed(n, r, depth, width):
    """Trapezoid teeth around a circle of radius r, a tooth centred on +X."""
    m3 = _m3()
    pts = []
    prof = ((-1.0, r - depth), (-0.55, r), (-0.3, r + depth * 0.8), (0.3, r + depth * 0.8),
            (0.55, r))
    for k in range(n):
        a = 2 * math.pi * k / n
        w = math.pi / n
        for f, rr in prof:
            pts.append((rr * math.cos(a + f * w), rr * math.sin(a + f * w)))
    return m3.Manifold.extrude(m3.CrossSection([pts]), width).translate((0, 0, -width / 2))


def pipe_flange(rng, threads):
    k = int(rng.choice([3, 4, 5, 6, 8, 12]))
    od = float(rng.uniform(40, 120))
    t = od * float(rng.uniform(0.08, 0.15))
    f = cyl(od / 2, t, -t / 2)
    variant = str(rng.choice(["flat", "raised_hub"]))
    gens = [(Z, k), (X, 2)]
    if variant == "raised_hub":
        f = f + cyl(od * 0.3, t * 1.5, t / 2)
        gens = [(Z, k)]
    f = f - cyl(od * 0.22, 1000, -500)
    f = bolt_circle(f, k, od * 0.38, od * 0.05)
    return Part(f, gens, "pipe_flange", variant, {"holes": k, "od": round(od, 3)})


def pipe_fitting(rng, threads):
    r = float(rng.uniform(5, 15))
    arm = r * float(rng.uniform(2, 4))
    variant = str(rng.choice(["elbow", "tee", "cross", "coupling"]))
    def tube(length):
        return cyl(r, length, 0)

    def bore(length):
        return cyl(r * 0.7, length + 0.02, -0.01)

    def rx(m):  # +Z -> +X
        return m.rotate((0, 90, 0))

    def ry(m):  # +Z -> +Y
        return m.rotate((-90, 0, 0))

    ball = _m3().Manifold.sphere(r, SEG)
    if variant == "elbow":
        body = rx(tube(arm)) + ry(tube(arm)) + ball - rx(bore(arm)) - ry(bore(arm)) \
            - _m3().Manifold.sphere(r * 0.7, SEG)
        gens = [(np.array([1.0, 1.0, 0]) / math.sqrt(2), 2)]
    elif variant == "tee":
        body = rx(tube(2 * arm)).translate((-arm, 0, 0)) + tube(arm)
        body = body - rx(bore(2 * arm)).translate((-arm, 0, 0)) - bore(arm)
        gens = [(Z, 2)]
    elif variant == "cross":
        body = rx(tube(2 * arm)).translate((-arm, 0, 0)) + ry(tube(2 * arm)).translate((0, -arm, 0))
        body = body - rx(bore(2 * arm)).translate((-arm, 0, 0)) - ry(bore(2 * arm)).translate(
            (0, -arm, 0))
        gens = [(Z, 4), (X, 2)]
    else:
        body = cyl(r, 2 * arm, -arm) + cyl(r * 1.25, arm * 0.5, -arm * 0.25) - cyl(r * 0.7, 1000, -500)
        gens = [(Z, INF), (X, 2)]
    return Part(body, gens, "pipe_fitting", variant, {"r": round(r, 3), "arm": round(arm, 3)})


def wing_nut(rng, threads):
    size = _size(rng, "M4", "M12")
    d = ISO[size][0]
    hub = cyl(d * 1.2, d * 1.4, 0, r_top=d * 1.0)
    m3 = _m3()
    wing = m3.Manifold.hull(box(d * 0.4, d * 0.35, d * 0.6, at=(d * 1.1, 0, d * 0.3))
                            + box(d * 0.4, d * 0.35, d * 0.3, at=(d * 2.6, 0, d * 2.0)))
    nut = hub + wing + wing.rotate((0, 0, 180)) - cyl(d / 2, 1000, -500)
    return Part(nut, [(Z, 2)], "wing_nut", "plain", {"size": size})


def eye_bolt(rng, threads):
    size = _size(rng, "M6", "M20")
    d, pitch = ISO[size][:2]
    length = d * float(rng.uniform(2, 4))
    ring_r = d * 1.2
    m3 = _m3()
    ring = m3.Manifold.revolve(m3.CrossSection.circle(d * 0.4, 32).translate((ring_r, 0)), SEG)
    ring = ring.rotate((90, 0, 0)).translate((0, 0, length + ring_r + d * 0.2))
    bolt = _shank(d, pitch, length, 0.0, threads) + cyl(d * 0.9, d * 0.3, length) + ring
    return Part(bolt, [] if threads else [(Z, 2)], "eye_bolt", "threaded" if threads else "plain",
                {"size": size, "length": round(length, 3)})


def knob(rng, threads):
    k = int(rng.choice([5, 6, 7, 8, 10, 12]))
    r = float(rng.uniform(10, 25))
    h = r * float(rng.uniform(0.5, 1.0))
    body = cyl(r, h, 0)
    body = bolt_circle(body, k, r * 1.05, r * 0.22)  # grip flutes cut into the rim
    body = body + cyl(r * 0.5, h * 0.4, h, r_top=r * 0.3) - cyl(r * 0.15, h * 0.8, -0.01)
    return Part(body, [(Z, k)], "knob", "fluted", {"flutes": k, "r": round(r, 3)})


FAMILIES = {f.__name__: f for f in (hex_nut, square_nut, washer, hex_bolt, socket_cap_screw,
                                      set_screw, dowel_pin, clevis_pin, spacer, l_bracket,
                                      u_bracket, t_bracket, plate, spur_gear, sprocket,
                                      pipe_flange, pipe_fitting, wing_nut, eye_bolt, knob)}


# ---- labels from the construction ----------------------------------------------------------

def frame_orders(generators: list) -> list[int]:
    """Orders (X, Y, Z; 0 = infinite) of the group the generators close to, arranged as the
    catalog's symmetry frame: Z the axis of highest order, X a 2-fold axis orthogonal to it
    where there is one."""
    return symmetry_frame(generators)[0]


def symmetry_frame(generators: list) -> tuple[list[int], np.ndarray]:
    """(orders as frame_orders gives them, (3, 3) rows: the frame's X, Y, Z axes in the
    construction's coordinates, right-handed; they pass through the surface's centroid)."""
    mats = [axis_angle_matrix(np.asarray(a, float),
                              2 * math.pi / (PROXY_ORDER if math.isinf(n) else n))
            for a, n in generators if math.isinf(n) or n > 1]
    if not mats:
        return [1, 1, 1], np.eye(3)
    G = closure(mats)
    inf_axes = {tuple(np.round(a / np.linalg.norm(a), 9)) for a, n in generators if math.isinf(n)}
    # candidate axes: every group element's rotation axis
    axes = []
    for g in G:
        w, v = np.linalg.eig(g)
        i = int(np.argmin(np.abs(w - 1)))
        a = np.real(v[:, i])
        a = a / np.linalg.norm(a)
        if not any(abs(abs(a @ b) - 1) < 1e-6 for b in axes):
            axes.append(a)

    def order(a):
        if any(abs(abs(np.array(b) @ a) - 1) < 1e-6 for b in inf_axes):
            return INF
        return axis_order(G, a)

    orders = [(order(a), a) for a in axes if order(a) > 1]
    if not orders:
        return [1, 1, 1], np.eye(3)
    oz, z = max(orders, key=lambda t: order_rank(t[0]))
    perp = [(o, a) for o, a in orders if abs(a @ z) < 1e-6]
    if perp:
        ox, x = max(perp, key=lambda t: order_rank(t[0]))
        y = np.cross(z, x)
        oy = order(y) if any(abs(abs(a @ y) - 1) < 1e-6 for _, a in orders) else 1
    else:
        ox, oy = 1, 1
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
    frame = [x, y, z]
    perm = max(permutations(range(3)), key=lambda p: frame_key([(ox, oy, oz)[k] for k in p]))
    out = tuple((ox, oy, oz)[k] for k in perm)  # the estimator's arrangement
    if not is_valid(out):
        raise ValueError(f"construction generators give an invalid triple {out}")
    F = np.array([frame[k] for k in perm], dtype=np.float64)
    if np.linalg.det(F) < 0:
        F[1] = -F[1]  # a right-handed frame; an axis's sign does not change its order
    return orders_to_ints(out), F


# ---- the command -----------------------------------------------------------------------------

FORMATS = ("stl", "ply", "obj", "off", "glb")


def generate(count: int, seed: int, out: str | Path, threads: bool = False,
             formats: tuple[str, ...] = ("stl",), random_orientation: bool = False,
             families: list[str] | None = None, progress: bool = True) -> Path:
    """Write `count` parts (mm) and OUT/symmetry_labels.json; deterministic from the seed.

    Part i is family i mod F, its variant and dimensions drawn from a generator seeded with
    [seed, i]; its file format is formats[i mod len(formats)]. `random_orientation` turns each
    part by a random rotation before writing (the labels are about the symmetry frame, which
    ingest recovers). Returns the labels file.
    """
    import trimesh
    from tqdm import tqdm

    from ..errors import ConfigError
    from ..posemath.rotations import random_rotations

    out = Path(out)
    names = families or list(FAMILIES)
    unknown = [n for n in names if n not in FAMILIES]
    if unknown:
        raise ConfigError(f"--families: unknown {', '.join(unknown)}; choose from "
                          f"{', '.join(FAMILIES)}")
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ConfigError(f"--formats: unknown {', '.join(bad)}; choose from {', '.join(FORMATS)}")
    if count < 1:
        raise ConfigError(f"--count {count}: must be at least 1")
    out.mkdir(parents=True, exist_ok=True)
    labels = {}
    for i in tqdm(range(count), desc="generate", unit="part", disable=not progress, leave=False):
        rng = np.random.default_rng([seed, i])
        part = FAMILIES[names[i % len(names)]](rng, threads)
        mesh = part.solid.to_mesh()
        tm = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts),
                             process=False)
        # every symmetry fixes the surface's centroid: the frame's origin, on its axes
        centre = (tm.triangles_center * tm.area_faces[:, None]).sum(axis=0) / tm.area
        T = np.eye(4)
        if random_orientation:
            T[:3, :3] = random_rotations(rng, 1)[0]
            T[:3, 3] = rng.uniform(-20, 20, size=3)
            tm.apply_transform(T)
        fmt = formats[i % len(formats)]
        name = f"{i:05d}_{part.family}_{part.variant}.{fmt}"
        tm.export(out / name)
        orders, F = symmetry_frame(part.generators)
        to_sym = np.eye(4)
        to_sym[:3, :3], to_sym[:3, 3] = F, -F @ centre
        to_sym = to_sym @ np.linalg.inv(T)  # file coordinates -> construction -> symmetry frame
        labels[name] = {"sym_orders": orders, "units": "mm",
                        "source_to_symmetry": [round(float(v), 12) + 0.0 for v in to_sym.ravel()],
                        "family": part.family, "variant": part.variant, "params": part.params,
                        "watertight": bool(tm.is_watertight)}
    path = out / "symmetry_labels.json"
    doc = {"about": f"scenegen models generate --count {count} --seed {seed}"
                    f"{' --threads' if threads else ''}: symmetry orders by construction "
                    "(X, Y, Z about the symmetry frame: Z the highest order, X a 2-fold axis "
                    "where there is one; 0 = infinite). Every triple is a closed group. "
                    "source_to_symmetry: 4x4 row-major, the symmetry frame's coordinates (mm) "
                    "of a point given in the file's own coordinates: its rows are the frame's "
                    "X, Y, Z axes, its origin on them.",
           "models": labels}
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return path
