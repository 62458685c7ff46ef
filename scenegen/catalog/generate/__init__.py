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

    __init__.py  the catalog: parts, their labels, the files written
    families.py  one builder a family (61 of them)
    solids.py    the CSG solids and the rotation groups the builders compose
"""

from __future__ import annotations

import json
import math
from itertools import permutations
from pathlib import Path

import numpy as np

from ...posemath.rotations import axis_angle_matrix
from ...posemath.symmetry import (
    INF,
    PROXY_ORDER,
    axis_order,
    closure,
    frame_key,
    is_valid,
    order_rank,
    orders_to_ints,
)
from . import families
from .solids import (  # noqa: F401 (re-exported: the families' primitives)
    ISO,
    SEG,
    Part,
    X,
    Y,
    Z,
    _m3,
    _shank,
    _size,
    bolt_circle,
    box,
    chamfer_cone,
    cyl,
    hex_af,
    prism,
    thread,
)

# ---- families ----------------------------------------------------------------------------
# Each: (rng, size, threads) -> Part. Generators: (axis, order); INF for a round axis.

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
    """DIN 557 (m = 0.8 d) or DIN 562 (thin, m = 0.5 d), plain or chamfered on one face."""
    size = _size(rng, "M3", "M24")
    d, _, s, _, *_ = ISO[size]
    variant = str(rng.choice(["din557", "din562", "din557_chamfered"]))
    m = d * (0.5 if variant == "din562" else 0.8)
    nut = prism(4, s / math.sqrt(2), m, -m / 2, phase=math.pi / 4)
    gens = [(Z, 4), (X, 2)]
    if variant == "din557_chamfered":
        nut = nut ^ chamfer_cone(s / math.sqrt(2), m, m / 2, up=True)
        gens = [(Z, 4)]
    nut = nut - cyl(d / 2, 1000, -500)
    return Part(nut, gens, "square_nut", variant, {"size": size})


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


# ISO 888's preferred nominal lengths of bolts and screws, mm
LENGTHS = (4, 5, 6, 8, 10, 12, 14, 16, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 80, 90, 100,
           110, 120, 130, 140, 150, 160, 180, 200, 220, 240)


def _length(rng, d: float, lo: float, hi: float) -> float:
    """A preferred length from lo x d to hi x d."""
    ok = [v for v in LENGTHS if lo * d <= v <= hi * d] or [round(lo * d)]
    return float(ok[int(rng.integers(len(ok)))])


def hex_bolt(rng, threads):
    size = _size(rng, "M4", "M24")
    d, pitch, s, _, k, *_ = ISO[size]
    length = _length(rng, d, 2.5, 10)
    bolt = hex_af(s, k, length) + _shank(d, pitch, length, 0.0, threads)
    return Part(bolt, [] if threads else [(Z, 6)], "hex_bolt", "threaded" if threads else "plain",
                {"size": size, "length": length})


def socket_cap_screw(rng, threads):
    size = _size(rng, "M3", "M20")
    d, pitch, *_ = ISO[size]
    dk, kh, ss = ISO[size][8:11]
    length = _length(rng, d, 2, 8)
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
    span, rise = d * float(rng.uniform(2.2, 3.0)), d * float(rng.uniform(1.5, 2.5))  # DIN 315's
    wing = m3.Manifold.hull(box(d * 0.4, d * 0.35, d * 0.6, at=(d * 1.1, 0, d * 0.3))
                            + box(d * 0.4, d * 0.35, d * 0.3, at=(span, 0, rise)))
    nut = hub + wing + wing.rotate((0, 0, 180)) - cyl(d / 2, 1000, -500)
    return Part(nut, [(Z, 2)], "wing_nut", "plain", {"size": size, "span": round(span, 3)})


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
                                      pipe_flange, pipe_fitting, wing_nut, eye_bolt, knob)
            + families.WIDER}


# ---- labels from the construction ----------------------------------------------------------

def frame_orders(generators: list) -> list[int]:
    """Orders (X, Y, Z; 0 = infinite) of the group the generators close to, arranged as the
    catalog's symmetry frame: Z the axis of highest order, X a 2-fold axis orthogonal to it
    where there is one."""
    return symmetry_frame(generators)[0]


def _rotation_axes(G) -> list:
    """Every distinct rotation axis of the group's elements (unit vectors, one sign)."""
    axes = []
    for g in G:
        w, v = np.linalg.eig(g)
        i = int(np.argmin(np.abs(w - 1)))
        a = np.real(v[:, i])
        a = a / np.linalg.norm(a)
        if not any(abs(abs(a @ b) - 1) < 1e-6 for b in axes):
            axes.append(a)
    return axes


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
    axes = _rotation_axes(G)  # the candidates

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


DRAWS_PER_FAMILY = 8  # redraws of a family before its turn passes to the next


def _distinct(i: int, seed: int, names: list[str], threads: bool, seen: set[str]):
    """(part, mesh, its generator) for part i: family i mod F drawn from [seed, i], redrawn
    from [seed, i, attempt] while its mesh is one an earlier part has (a family of a few
    standard sizes runs out of them: after DRAWS_PER_FAMILY tries the next family takes the
    turn). Adds the mesh's digest to `seen`."""
    import hashlib

    import trimesh

    for attempt in range(DRAWS_PER_FAMILY * len(names)):
        rng = np.random.default_rng([seed, i] if attempt == 0 else [seed, i, attempt])
        part = FAMILIES[names[(i + attempt // DRAWS_PER_FAMILY) % len(names)]](rng, threads)
        mesh = part.solid.to_mesh()
        verts = np.asarray(mesh.vert_properties)[:, :3]
        faces = np.asarray(mesh.tri_verts)
        digest = hashlib.sha256(np.ascontiguousarray(verts, dtype=np.float32).tobytes()
                                + np.ascontiguousarray(faces, dtype=np.int64).tobytes()).hexdigest()
        if digest not in seen:
            seen.add(digest)
            return part, trimesh.Trimesh(verts, faces, process=False), rng
    raise ValueError(f"part {i}: every family drawn gave a shape made before; the families "
                     f"{', '.join(names)} have fewer distinct shapes than --count asks")


MAX_COUNT = 1_000_000
PART_BYTES = 100_000  # measured: 61 parts of every family as STL, 5.9 MB (96 kB a part)


def _check_room(out: Path, count: int) -> None:
    """ConfigError when the disk OUT is on has less free space than `count` parts need."""
    import shutil

    from ...errors import ConfigError

    parent = out
    while not parent.exists():
        parent = parent.parent
    free = shutil.disk_usage(parent).free
    need = count * PART_BYTES
    if need > free:
        raise ConfigError(f"--count {count}: needs about {need / 1e9:.1f} GB in {out} (about "
                          f"{PART_BYTES // 1000} kB a part), and its disk has "
                          f"{free / 1e9:.1f} GB free; free space, or ask for fewer parts")


def _check_args(count: int, seed: int, names: list[str], formats) -> None:
    from ...errors import ConfigError

    unknown = [n for n in names if n not in FAMILIES]
    if unknown:
        raise ConfigError(f"--families: unknown {', '.join(unknown)}; choose from "
                          f"{', '.join(FAMILIES)}")
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise ConfigError(f"--formats: unknown {', '.join(bad)}; choose from {', '.join(FORMATS)}")
    if not formats:
        raise ConfigError(f"--formats: no format given; choose from {', '.join(FORMATS)} "
                          f"(comma-separated)")
    if seed < 0:
        raise ConfigError(f"--seed {seed}: a seed is a whole number >= 0")
    if count < 1:
        raise ConfigError(f"--count {count}: must be at least 1")
    if count > MAX_COUNT:
        raise ConfigError(f"--count {count}: at most {MAX_COUNT:,} parts a folder (about "
                          f"{MAX_COUNT * PART_BYTES / 1e9:.0f} GB); generate several folders "
                          f"with other --seed values")


def _write_part(out: Path, i: int, part, tm, rng, fmt: str, random_orientation: bool):
    """Part i's file (turned at random when asked; GLB in metres) and its label entry:
    (file name, label)."""
    from ...posemath.rotations import random_rotations

    # every symmetry fixes the surface's centroid: the frame's origin, on its axes
    centre = (tm.triangles_center * tm.area_faces[:, None]).sum(axis=0) / tm.area
    T = np.eye(4)
    if random_orientation:
        T[:3, :3] = random_rotations(rng, 1)[0]
        T[:3, 3] = rng.uniform(-20, 20, size=3)
        tm.apply_transform(T)
    name = f"{i:05d}_{part.family}_{part.variant}.{fmt}"
    orders, F = symmetry_frame(part.generators)
    to_sym = np.eye(4)
    to_sym[:3, :3], to_sym[:3, 3] = F, -F @ centre
    to_sym = to_sym @ np.linalg.inv(T)  # file coordinates -> construction -> symmetry frame
    units = "mm"
    if fmt == "glb":  # glTF is in metres by its specification: write metres
        tm.apply_scale(0.001)
        to_sym[:3, 3] *= 0.001
        units = "m"
    tm.export(out / name)
    return name, {"sym_orders": orders, "units": units,
                  "source_to_symmetry": [round(float(v), 12) + 0.0 for v in to_sym.ravel()],
                  "family": part.family, "variant": part.variant, "params": part.params,
                  "watertight": bool(tm.is_watertight)}


def generate(count: int, seed: int, out: str | Path, threads: bool = False,
             formats: tuple[str, ...] = ("stl",), random_orientation: bool = False,
             families: list[str] | None = None, progress: bool = True) -> Path:
    """Write `count` parts (mm) and OUT/symmetry_labels.json; deterministic from the seed.

    Part i is family i mod F, its variant and dimensions drawn from a generator seeded with
    [seed, i] (redrawn while it repeats an earlier part's shape: `_distinct`); its file
    format is formats[i mod len(formats)]. `random_orientation` turns each
    part by a random rotation before writing (the labels are about the symmetry frame, which
    ingest recovers). Returns the labels file.
    """
    from tqdm import tqdm

    out = Path(out)
    names = families or list(FAMILIES)
    _check_args(count, seed, names, formats)
    _check_room(out, count)
    out.mkdir(parents=True, exist_ok=True)
    labels = {}
    seen: set[str] = set()
    for i in tqdm(range(count), desc="generate", unit="part", disable=not progress, leave=False):
        part, tm, rng = _distinct(i, seed, names, threads, seen)
        name, labels[name] = _write_part(out, i, part, tm, rng, formats[i % len(formats)],
                                         random_orientation)
    path = out / "symmetry_labels.json"
    doc = {"about": f"scenegen models generate --count {count} --seed {seed}"
                    f"{' --threads' if threads else ''}: symmetry orders by construction "
                    "(X, Y, Z about the symmetry frame: Z the highest order, X a 2-fold axis "
                    "where there is one; 0 = infinite). Every triple is a closed group. "
                    "source_to_symmetry: 4x4 row-major, the symmetry frame's coordinates (in "
                    "the file's units: mm, metres for GLB as glTF requires) of a point given "
                    "in the file's own coordinates: its rows are the frame's X, Y, Z axes, its "
                    "origin on them.",
           "models": labels}
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return path
