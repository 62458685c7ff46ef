"""The catalog's wider families: hinges, pulls, casters, clamps, springs, pulleys, bearings,
bushings, collars, couplings, keys and keyed shafts, retaining rings, pins, rivets, inserts,
standoffs, hose clamps, T-slot nuts and extrusions, pipe wyes, caps and reducers, valves,
hooks, chain links, O-rings, levers, hex keys, U-bolts, acorn nuts, tooth lock washers, rod
ends, hand wheels, racks, timing pulleys, carriage bolts and thumb screws.

Each builder is (rng, threads) -> Part, as in catalog/generate/__init__.py: millimetres, the
proportions drawn within what is made (ISO / DIN sizes where a table is short), and the
generators of its rotation group as they follow from the construction, with what breaks
them: a hinge's odd knuckle count leaves the half turn about the in-plane axis across its
knuckles (an even count, the half turn about its normal), a caster's swivel offset leaves
none, a keyway or set-screw hole on +X leaves the half turn about X, a helix of symmetric
ends has the half turn about the radius through its middle (a finite helix is never without
it).
"""

from __future__ import annotations

import math

import numpy as np

from ...posemath.symmetry import INF
from .solids import (
    ISO,
    SEG,
    Part,
    X,
    Z,
    _m3,
    _shank,
    _size,
    bolt_circle,
    box,
    cyl,
    hex_af,
    prism,
)


def _u(rng, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _pick(rng, options):
    return options[int(rng.integers(len(options)))]


def _r(v: float) -> float:
    return round(float(v), 3)


def _transported_rings(p: np.ndarray, radius: float, seg: int, closed: bool) -> np.ndarray:
    """(len(p) * seg, 3) the wire's cross-section rings, each of `seg` points at `radius`
    around the path's point, the normal carried along by parallel transport."""
    if closed:
        t = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    else:
        t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0][2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(t[0], ref)
    normal /= np.linalg.norm(normal)
    ang = 2 * np.pi * np.arange(seg) / seg
    verts = []
    for i in range(len(p)):
        normal = normal - t[i] * (normal @ t[i])
        normal /= np.linalg.norm(normal)
        b = np.cross(t[i], normal)
        verts.append(p[i] + radius * (np.cos(ang)[:, None] * normal + np.sin(ang)[:, None] * b))
    return np.concatenate(verts)


def sweep(path, radius: float, seg: int = 24, closed: bool = False):
    """A round wire of `radius` along `path` ((N, 3) mm), its cross-sections carried along by
    parallel transport; open ends are capped flat."""
    m3 = _m3()
    p = np.asarray(path, dtype=np.float64)
    n = len(p)
    verts = _transported_rings(p, radius, seg, closed)
    faces = []
    rings = n if closed else n - 1
    for i in range(rings):
        a0, a1 = i * seg, ((i + 1) % n) * seg
        for k in range(seg):
            k1 = (k + 1) % seg
            faces += [(a0 + k, a0 + k1, a1 + k1), (a0 + k, a1 + k1, a1 + k)]  # outward
    if not closed:
        c0, c1 = len(verts), len(verts) + 1
        verts = np.vstack([verts, p[0], p[-1]])
        last = (n - 1) * seg
        for k in range(seg):
            k1 = (k + 1) % seg
            faces += [(c0, k1, k), (c1, last + k, last + k1)]
    faces = np.asarray(faces, dtype=np.uint32)
    tri = verts[faces]
    if np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                 tri[:, 0]).sum() < 0:  # inward: flip (the divergence theorem's volume sign)
        faces = faces[:, ::-1].copy()
    mesh = m3.Mesh(vert_properties=verts.astype(np.float32), tri_verts=faces)
    return m3.Manifold(mesh)


def revolve(profile, seg: int = SEG):
    """A solid of revolution about Z of the closed (r, z) polygon `profile`."""
    m3 = _m3()
    return m3.Manifold.revolve(m3.CrossSection([[(float(r), float(z)) for r, z in profile]]), seg)


def _dome(R: float, height: float):
    """A spherical cap of base radius R and `height` on z = 0 (a rivet's or carriage bolt's
    head)."""
    rs = (R * R + height * height) / (2 * height)  # the sphere through the base circle
    cap = _m3().Manifold.sphere(rs, SEG).translate((0, 0, height - rs))
    return cap ^ box(4 * rs, 4 * rs, height, at=(0, 0, height / 2))


def _helix(R: float, pitch_of, turns: float, steps_per_turn: int = 48) -> np.ndarray:
    """Points of a helix of radius R about Z over t in [-T, T], T = pi * turns, its height
    z(t) the integral of pitch_of(t) / (2 pi) (pitch_of even in t: z is odd, and the helix
    has the half turn about X)."""
    T = math.pi * turns
    ts = np.linspace(-T, T, int(steps_per_turn * turns) + 1)
    dz = np.array([pitch_of(t) for t in ts]) / (2 * math.pi)
    z = np.concatenate([[0.0], np.cumsum((dz[1:] + dz[:-1]) / 2 * np.diff(ts))])
    z -= (z[0] + z[-1]) / 2  # z odd in t
    return np.column_stack([R * np.cos(ts), R * np.sin(ts), z])


# ---- hinges, pulls, casters, clamps --------------------------------------------------------

def hinge(rng, threads):
    """A butt hinge lying open: two leaves, knuckles along Y alternating between them, a pin.
    Odd knuckles: the half turn about X (across the knuckles, in the plane); even (a lift-off
    hinge): the half turn about Z (the normal)."""
    length = _u(rng, 25, 100)
    width = length * _u(rng, 0.3, 0.6)
    t = _u(rng, 1.0, 3.0)
    r = t * _u(rng, 1.2, 1.7)
    n = int(_pick(rng, [3, 4, 5, 6, 7]))
    # the gaps between knuckles and the notch a leaf leaves round the other's knuckles:
    # what tells the leaves apart, wide enough for a crop to see (a pixel is ~1 % of it)
    gap, clear = length * 0.015, length * 0.025
    seg_len = length / n
    body = cyl(r * 0.45, length, -length / 2).rotate((-90, 0, 0))  # the pin, along +Y
    x0 = r + clear
    for side in (-1, 1):
        leaf = box(width, length, t, at=(side * (x0 + width / 2), 0, 0))
        for k in range(2 if length > 50 else 1):  # screw holes, symmetric in y
            for sy in ((-1, 1) if k else (0,)):
                y = sy * length * 0.3
                leaf = leaf - cyl(t * 1.1, 1000, -500, seg=32).translate(
                    (side * (x0 + width * 0.55), y, 0))
        body = body + leaf
    for k in range(n):
        y0 = -length / 2 + k * seg_len + (gap / 2 if k else 0)
        y1 = -length / 2 + (k + 1) * seg_len - (gap / 2 if k < n - 1 else 0)
        knuckle = cyl(r, y1 - y0, 0).rotate((-90, 0, 0)).translate((0, y0, 0))
        side = -1 if k % 2 == 0 else 1
        bridge = box(x0 + 0.5, y1 - y0, t, at=(side * (x0 + 0.5) / 2, (y0 + y1) / 2, 0))
        body = body + knuckle + bridge
    gens = [(X, 2)] if n % 2 else [(Z, 2)]
    return Part(body, gens, "hinge", f"{n}_knuckles", {"length": _r(length), "knuckles": n})


def drawer_pull(rng, threads):
    """A bar or bow pull on two posts: the half turn about the vertical (Z)."""
    span = _u(rng, 60, 200)
    height = _u(rng, 20, 40)
    rb = _u(rng, 3, 7)
    variant = str(_pick(rng, ["bar", "bow"]))
    posts = None
    for sx in (-1, 1):
        post = cyl(rb * 1.2, height, 0) - cyl(rb * 0.5, rb * 2, -0.01)  # a tapped blind hole
        post = post.translate((sx * span / 2, 0, 0))
        posts = post if posts is None else posts + post
    if variant == "bar":
        overhang = span * _u(rng, 0.05, 0.2)
        bar = cyl(rb, span + 2 * overhang, -(span / 2 + overhang)).rotate((0, 90, 0))
        body = posts + bar.translate((0, 0, height))
    else:
        s = np.linspace(-1, 1, 61)
        path = np.column_stack([s * span / 2, np.zeros_like(s),
                                height + height * 0.6 * (1 - s ** 2)])
        body = posts + sweep(path, rb)
    return Part(body, [(Z, 2)], "drawer_pull", variant,
                {"span": _r(span), "height": _r(height)})


def caster(rng, threads):
    """A plate caster: top plate with four holes, fork, wheel on an axle along X. Rigid: the
    half turn about Z; swivel (the wheel trails the kingpin): none."""
    R = _u(rng, 15, 50)
    W = R * _u(rng, 0.35, 0.6)
    a = R * _u(rng, 1.4, 2.0)
    t = _u(rng, 2, 4)
    variant = str(_pick(rng, ["rigid", "swivel"]))
    offset = 0.0 if variant == "rigid" else R * _u(rng, 0.3, 0.6)
    plate = box(a, a, t, at=(0, 0, -t / 2))
    for sx in (-1, 1):
        for sy in (-1, 1):
            plate = plate - cyl(a * 0.05, 1000, -500, seg=32).translate((sx * a * 0.36,
                                                                         sy * a * 0.36, 0))
    zc = -t - R * 1.15
    fork = None
    for sx in (-1, 1):
        leg = box(t, R * 1.2, -zc + R * 0.3, at=(sx * (W / 2 + t), offset / 2, (zc - R * 0.3) / 2))
        fork = leg if fork is None else fork + leg
    wheel = cyl(R, W, -W / 2).rotate((0, 90, 0)) - cyl(R * 0.15, 1000, -500).rotate((0, 90, 0))
    tread = cyl(R * 0.8, W * 1.1, -W * 0.55).rotate((0, 90, 0))  # the hub stands proud
    axle = cyl(R * 0.15, W + 4 * t, -(W + 4 * t) / 2).rotate((0, 90, 0))
    body = plate + fork + (wheel + tread + axle).translate((0, offset, zc))
    if variant == "swivel":
        body = body + cyl(a * 0.3, t, -2 * t)  # the swivel race under the plate
    gens = [(Z, 2)] if variant == "rigid" else []
    return Part(body, gens, "caster", variant, {"wheel_r": _r(R), "offset": _r(offset)})


def c_clamp(rng, threads):
    """A C-clamp: frame, screw through the top jaw, a T-handle on top: no rotation."""
    opening = _u(rng, 25, 100)
    depth = opening * _u(rng, 0.6, 1.0)
    t = opening * _u(rng, 0.12, 0.2)
    w = t * _u(rng, 0.6, 1.0)
    frame = (box(depth + t, w, t, at=(-depth / 2, 0, opening / 2 + t / 2))
             + box(depth + t, w, t, at=(-depth / 2, 0, -opening / 2 - t / 2))
             + box(t, w, opening + 2 * t, at=(-depth, 0, 0)))
    d = t * 0.45
    screw = cyl(d / 2, opening * 1.2, -opening / 2 + 2)
    pad = cyl(d * 1.2, d * 0.6, -opening / 2 + 2 - d * 0.6)
    handle = cyl(d * 0.35, t * 3, -t * 1.5).rotate((0, 90, 0)).translate(
        (0, 0, opening * 0.7 + 2))
    body = frame + screw + pad + handle
    return Part(body, [], "c_clamp", "t_handle", {"opening": _r(opening), "depth": _r(depth)})


# ---- springs ---------------------------------------------------------------------------

def compression_spring(rng, threads):
    """A helical compression spring, open or closed ends: the half turn about the radius
    through its middle (X)."""
    R = _u(rng, 3, 20)
    wire = R * _u(rng, 0.06, 0.25)
    coils = _u(rng, 3, 12)
    pitch = wire * 2 * _u(rng, 1.3, 3.0)
    variant = str(_pick(rng, ["open_ends", "closed_ends"]))
    T = math.pi * coils
    end = 2 * math.pi * 0.9  # closed ends: the last turn closes down to the wire's diameter

    def pitch_of(t):
        if variant == "open_ends" or abs(t) < T - end:
            return pitch
        return 2.05 * wire + (pitch - 2.05 * wire) * (T - abs(t)) / end

    body = sweep(_helix(R, pitch_of, coils), wire)
    return Part(body, [(X, 2)], "compression_spring", variant,
                {"r": _r(R), "wire": _r(wire), "coils": _r(coils)})


def torsion_spring(rng, threads):
    """A close-wound torsion spring with two straight legs along the end tangents: the half
    turn about X, as the helix."""
    R = _u(rng, 3, 15)
    wire = R * _u(rng, 0.08, 0.22)
    coils = _u(rng, 2, 8)
    leg = R * _u(rng, 1.5, 4.0)
    h = _helix(R, lambda t: 2.1 * wire, coils)
    t0, t1 = h[1] - h[0], h[-1] - h[-2]
    t0, t1 = t0 / np.linalg.norm(t0), t1 / np.linalg.norm(t1)
    k = np.linspace(0, 1, 9)[1:, None]
    path = np.vstack([(h[0] - k * leg * t0)[::-1], h, h[-1] + k * leg * t1])
    return Part(sweep(path, wire), [(X, 2)], "torsion_spring", "straight_legs",
                {"r": _r(R), "wire": _r(wire), "coils": _r(coils), "leg": _r(leg)})


# ---- pulleys, bearings, bushings, collars, couplings -------------------------------------

def v_pulley(rng, threads):
    R = _u(rng, 15, 80)
    W = R * _u(rng, 0.25, 0.5)
    depth = W * _u(rng, 0.35, 0.5)
    rb = R * _u(rng, 0.12, 0.25)
    g_top, g_bot = W * 0.7, W * 0.7 - 2 * depth * math.tan(math.radians(19))
    variant = str(_pick(rng, ["plain", "hub", "set_screw", "keyway", "hub_set_screw"]))
    body = revolve([(rb, -W / 2), (R, -W / 2), (R, -g_top / 2), (R - depth, -g_bot / 2),
                    (R - depth, g_bot / 2), (R, g_top / 2), (R, W / 2), (rb, W / 2)])
    gens = [(Z, INF), (X, 2)]
    if "hub" in variant:
        body = body + cyl(rb * 2.0, W * 0.6, W / 2) - cyl(rb, 1000, -500)
        gens = [(Z, INF)]
    if "set_screw" in variant:
        z = W / 2 + W * 0.3 if variant == "hub_set_screw" else 0.0
        body = body - cyl(rb * 0.3, R * 2, 0, seg=32).rotate((0, 90, 0)).translate((0, 0, z))
        gens = [] if variant == "hub_set_screw" else [(X, 2)]
    if variant == "keyway":
        body = body - box(rb * 0.8, rb * 0.5, 1000, at=(rb, 0, 0))
        gens = [(X, 2)]
    return Part(body, gens, "v_pulley", variant, {"r": _r(R), "width": _r(W)})


def ball_bearing(rng, threads):
    """A deep-groove ball bearing: shielded (a solid ring, faces recessed) or open (n balls
    seen between the rings)."""
    bore = _u(rng, 5, 40)
    od = bore * _u(rng, 1.8, 2.8)
    B = (od - bore) * _u(rng, 0.35, 0.55)
    variant = str(_pick(rng, ["shielded", "open"]))
    gap = (od - bore) / 2 * 0.4
    r_mid = (od + bore) / 4
    if variant == "shielded":
        body = cyl(od / 2, B, -B / 2) - cyl(bore / 2, 1000, -500)
        recess = B * 0.06
        for zsign in (-1, 1):
            ring = cyl(r_mid + gap * 0.8, recess * 2, -recess) - cyl(r_mid - gap * 0.8, 10, -5)
            body = body - ring.translate((0, 0, zsign * B / 2))
        return Part(body, [(Z, INF), (X, 2)], "ball_bearing", variant, {"bore": _r(bore)})
    outer = cyl(od / 2, B, -B / 2) - cyl(r_mid + gap / 2, 1000, -500)
    inner = cyl(r_mid - gap / 2, B, -B / 2) - cyl(bore / 2, 1000, -500)
    rb = gap * 0.62
    n = int(max(6, min(16, math.floor(2 * math.pi * r_mid / (2.3 * rb)))))
    balls = None
    for k in range(n):
        a = 2 * math.pi * k / n
        ball = _m3().Manifold.sphere(rb, 32).translate((r_mid * math.cos(a), r_mid * math.sin(a), 0))
        balls = ball if balls is None else balls + ball
    return Part(outer + inner + balls, [(Z, n), (X, 2)], "ball_bearing", variant,
                {"bore": _r(bore), "balls": n})


def flanged_bushing(rng, threads):
    d = _u(rng, 4, 40)
    od = d * _u(rng, 1.15, 1.5)
    length = d * _u(rng, 0.6, 2.0)
    fd = od * _u(rng, 1.3, 1.8)
    ft = (od - d) * _u(rng, 0.6, 1.2)
    variant = str(_pick(rng, ["flanged", "flanged_grooved"]))
    body = cyl(od / 2, length, 0) + cyl(fd / 2, ft, -ft) - cyl(d / 2, 1000, -500)
    gens = [(Z, INF)]
    if variant == "flanged_grooved":  # an oil groove along the bore on +X
        body = body - box(d * 0.1, d * 0.15, 1000, at=(d / 2, 0, 0))
        gens = []
    return Part(body, gens, "flanged_bushing", variant, {"d": _r(d), "length": _r(length)})


def shaft_collar(rng, threads):
    d = _u(rng, 4, 50)
    od = d * _u(rng, 1.7, 2.3)
    w = d * _u(rng, 0.35, 0.6) + 3
    variant = str(_pick(rng, ["set_screw", "one_piece_clamp", "two_piece_clamp"]))
    body = cyl(od / 2, w, -w / 2) - cyl(d / 2, 1000, -500)
    hole = w * 0.25
    if variant == "set_screw":
        body = body - cyl(hole, od, 0, seg=32).rotate((0, 90, 0))
        gens = [(X, 2)]
    else:
        sides = (1,) if variant == "one_piece_clamp" else (1, -1)
        for sx in sides:
            body = body - box(od, d * 0.08 + 0.5, 1000, at=(sx * od / 2, 0, 0))
            body = body - cyl(hole, 1000, -500, seg=32).rotate((-90, 0, 0)).translate(
                (sx * (d / 2 + (od - d) / 4), 0, 0))
        gens = [(X, 2)] if len(sides) == 1 else [(Z, 2), (X, 2)]
    return Part(body, gens, "shaft_collar", variant, {"d": _r(d), "od": _r(od)})


def rigid_coupling(rng, threads):
    d = _u(rng, 4, 30)
    od = d * _u(rng, 1.8, 2.5)
    length = od * _u(rng, 1.2, 2.2)
    variant = str(_pick(rng, ["set_screws", "keyed", "jaw"]))
    if variant == "jaw":  # one half of a jaw coupling: a hub with n jaws on its top face
        n = int(_pick(rng, [2, 3, 4]))
        body = cyl(od / 2, length / 2, 0)
        jaw_h = length * 0.25
        m3 = _m3()
        for k in range(n):
            a0 = 2 * math.pi * k / n
            pts = [(0.0, 0.0)] + [(od / 2 * math.cos(a0 + f * math.pi / n),
                                   od / 2 * math.sin(a0 + f * math.pi / n))
                                  for f in np.linspace(-0.5, 0.5, 9)]
            body = body + m3.Manifold.extrude(m3.CrossSection([pts]), jaw_h).translate(
                (0, 0, length / 2))
        body = body - cyl(d / 2, 1000, -500)
        return Part(body, [(Z, n)], "rigid_coupling", variant, {"d": _r(d), "jaws": n})
    body = cyl(od / 2, length, -length / 2) - cyl(d / 2, 1000, -500)
    for z in (-length / 4, length / 4):
        body = body - cyl(d * 0.2, od, 0, seg=32).rotate((0, 90, 0)).translate((0, 0, z))
    if variant == "keyed":
        body = body - box(d * 0.5, d * 0.3, 1000, at=(d / 2, 0, 0))
    return Part(body, [(X, 2)], "rigid_coupling", variant, {"d": _r(d), "length": _r(length)})


# ---- keys, shafts, rings, pins, rivets -----------------------------------------------------

def parallel_key(rng, threads):
    """DIN 6885 (its b x h table): form A rounded ends, form B square ends; the three half
    turns, and the quarter turns about its length where the section is square (form B)."""
    b, h = _pick(rng, [(2, 2), (3, 3), (4, 4), (5, 5), (6, 6), (8, 7), (10, 8), (12, 8),
                       (14, 9), (16, 10)])
    b, h = float(b), float(h)
    length = b * _u(rng, 2.5, 8)
    variant = str(_pick(rng, ["form_a", "form_b"]))
    gens = [(Z, 2), (X, 2)]
    if variant == "form_a":
        body = box(length - b, b, h) + cyl(b / 2, h, -h / 2).translate((length / 2 - b / 2, 0, 0)) \
            + cyl(b / 2, h, -h / 2).translate((-length / 2 + b / 2, 0, 0))
    else:
        body = box(length, b, h)
        if b == h:  # a square section: the quarter turns about its length too
            gens = [(X, 4), (Z, 2)]
    return Part(body, gens, "parallel_key", variant,
                {"b": b, "h": _r(h), "length": _r(length)})


def woodruff_key(rng, threads):
    """DIN 6888: a disc segment: the half turn about the axis through its flat's middle."""
    D = _u(rng, 8, 45)
    b = D * _u(rng, 0.12, 0.25)
    h = D * _u(rng, 0.35, 0.45)
    disc = cyl(D / 2, b, -b / 2).rotate((90, 0, 0))  # in the XZ plane, thickness along Y
    body = disc ^ box(D * 2, b * 2, h, at=(0, 0, -D / 2 + h / 2))
    return Part(body, [(Z, 2)], "woodruff_key", "plain", {"d": _r(D), "b": _r(b)})


def keyed_shaft(rng, threads):
    d = _u(rng, 5, 40)
    length = d * _u(rng, 3, 10)
    variant = str(_pick(rng, ["centred_keyway", "end_keyway", "flat", "two_flats"]))
    body = cyl(d / 2, length, -length / 2)
    kw = d * 0.25
    if variant == "centred_keyway":
        slot = length * _u(rng, 0.3, 0.6)
        body = body - box(kw * 2, kw, slot, at=(d / 2, 0, 0))
        gens = [(X, 2)]
    elif variant == "end_keyway":
        slot = length * _u(rng, 0.2, 0.4)
        body = body - box(kw * 2, kw, slot, at=(d / 2, 0, length / 2 - slot / 2 + 0.01))
        gens = []
    else:
        sides = (1,) if variant == "flat" else (1, -1)
        for sx in sides:
            body = body - box(d * 0.3, d * 2, length * 2, at=(sx * (d / 2 - d * 0.1 + d * 0.15), 0, 0))
        gens = [(X, 2)] if variant == "flat" else [(Z, 2), (X, 2)]
    return Part(body, gens, "keyed_shaft", variant, {"d": _r(d), "length": _r(length)})


def retaining_ring(rng, threads):
    """DIN 471 / 472 circlips: a split ring with two lugs beside the gap (on +X): the half
    turn about X."""
    d = _u(rng, 8, 60)
    s = d * _u(rng, 0.04, 0.08)
    t = max(0.6, d * _u(rng, 0.02, 0.04))
    variant = str(_pick(rng, ["external", "internal"]))
    ring = cyl(d / 2 + s, t, -t / 2) - cyl(d / 2, 1000, -500)
    ring = ring - box(d, s * 2.5, 10, at=(d / 2, 0, 0))
    for sy in (-1, 1):
        a = math.radians(12) * sy
        rr = d / 2 + (s * 1.2 if variant == "external" else -s * 0.2)
        lug = cyl(s * 1.4, t, -t / 2) - cyl(s * 0.6, 10, -5, seg=32)
        ring = ring + lug.translate((rr * math.cos(a), rr * math.sin(a), 0))
    return Part(ring, [(X, 2)], "retaining_ring", variant, {"d": _r(d), "t": _r(t)})


def spring_pin(rng, threads):
    """ISO 8752 slotted spring pin: a split tube chamfered at both ends (slot on +X)."""
    d = float(_pick(rng, [2, 2.5, 3, 4, 5, 6, 8, 10, 12]))
    length = d * _u(rng, 2, 8)
    wall = d * 0.12
    c = d * 0.12
    tube = (cyl(d / 2 - c, c, -length / 2, r_top=d / 2) + cyl(d / 2, length - 2 * c, -length / 2 + c)
            + cyl(d / 2, c, length / 2 - c, r_top=d / 2 - c))
    body = tube - cyl(d / 2 - wall, 1000, -500) - box(d, d * 0.15, 1000, at=(d / 2, 0, 0))
    return Part(body, [(X, 2)], "spring_pin", "slotted", {"d": d, "length": _r(length)})


def taper_pin(rng, threads):
    """ISO 2339 taper pin, 1:50: a long cone frustum with crowned ends."""
    d = float(_pick(rng, [2, 3, 4, 5, 6, 8, 10, 12]))
    length = d * _u(rng, 4, 12)
    d2 = d + length / 50
    body = cyl(d / 2, length, -length / 2, r_top=d2 / 2)
    return Part(body, [(Z, INF)], "taper_pin", "1_50", {"d": d, "length": _r(length)})


def rivet(rng, threads):
    d = float(_pick(rng, [2, 2.4, 3, 3.2, 4, 4.8, 5, 6, 8]))
    length = d * _u(rng, 1.5, 5)
    variant = str(_pick(rng, ["round_head", "countersunk", "flat_head", "blind"]))
    shank = cyl(d / 2, length, -length)
    if variant == "round_head":
        body = shank + _dome(d * 0.9, d * 0.55)
    elif variant == "countersunk":
        body = shank + cyl(d / 2, d * 0.5, -d * 0.5, r_top=d)
    elif variant == "flat_head":
        body = shank + cyl(d, d * 0.3, 0)
    else:  # a blind (pop) rivet: hollow body, flange, the mandrel's stem standing out
        body = shank + cyl(d, d * 0.3, 0) - cyl(d * 0.3, length * 0.8, -length * 0.8 + 0.3 * d)
        body = body + cyl(d * 0.27, length * 1.2, 0.1)
    return Part(body, [(Z, INF)], "rivet", variant, {"d": d, "length": _r(length)})


# ---- inserts, standoffs, clamps, slots --------------------------------------------------

def threaded_insert(rng, threads):
    size = _size(rng, "M2", "M12")
    d = ISO[size][0]
    od = d * _u(rng, 1.4, 1.8)
    length = d * _u(rng, 1.2, 2.5)
    variant = str(_pick(rng, ["knurled", "hex", "flanged_knurled"]))
    if variant == "hex":
        body = hex_af(od, length, -length / 2) - cyl(d / 2, 1000, -500)
        return Part(body, [(Z, 6), (X, 2)], "threaded_insert", variant, {"size": size})
    n = int(_pick(rng, [8, 10, 12, 14, 16]))
    body = cyl(od / 2, length, -length / 2)
    body = bolt_circle(body, n, od / 2, od * 0.06)  # straight knurl: n grooves
    body = body - cyl(d / 2, 1000, -500)
    gens = [(Z, n), (X, 2)]
    if variant == "flanged_knurled":
        body = body + cyl(od * 0.65, length * 0.12, length / 2) - cyl(d / 2, 1000, -500)
        gens = [(Z, n)]
    return Part(body, gens, "threaded_insert", variant, {"size": size, "grooves": n})


def standoff(rng, threads):
    size = _size(rng, "M2", "M8")
    d, pitch, s = ISO[size][:3]
    length = d * _u(rng, 2, 8)
    variant = str(_pick(rng, ["female_female", "male_female", "round_female"]))
    if variant == "round_female":
        body = cyl(s / 2, length, -length / 2) - cyl(d / 2, 1000, -500)
        return Part(body, [(Z, INF), (X, 2)], "standoff", variant, {"size": size,
                                                                   "length": _r(length)})
    body = hex_af(s, length, -length / 2)
    if variant == "female_female":
        body = body - cyl(d / 2, 1000, -500)
        return Part(body, [(Z, 6), (X, 2)], "standoff", variant, {"size": size,
                                                                 "length": _r(length)})
    stud = length * _u(rng, 0.3, 0.6)
    body = body - cyl(d / 2, length * 0.6, length / 2 - length * 0.6 + 0.01)
    body = body + _shank(d, pitch, stud, -length / 2 - stud, threads)
    return Part(body, [] if threads else [(Z, 6)], "standoff", variant,
                {"size": size, "length": _r(length)})


def hose_clamp(rng, threads):
    """Worm-drive (a screw housing on +X, its screw along Y, head on +Y: none) or ear clamp
    (one ear on +X: the half turn about X)."""
    d = _u(rng, 12, 90)
    w = _u(rng, 5, 12)
    t = _u(rng, 0.5, 1.0)
    variant = str(_pick(rng, ["worm_drive", "ear"]))
    band = cyl(d / 2 + t, w, -w / 2) - cyl(d / 2, 1000, -500)
    if variant == "ear":
        ear = box(w * 0.5, w * 0.9, w, at=(d / 2 + w * 0.25, 0, 0)) \
            - box(w * 0.5 - 2 * t, w * 0.9 - 2 * t, w * 2, at=(d / 2 + w * 0.25 - t, 0, 0))
        return Part(band + ear, [(X, 2)], "hose_clamp", variant, {"d": _r(d), "width": _r(w)})
    housing = box(w * 0.9, w * 1.6, w * 1.1, at=(d / 2 + w * 0.45, 0, 0))
    screw = cyl(w * 0.3, w * 2.4, -w * 1.2).rotate((-90, 0, 0)).translate((d / 2 + w * 0.45, 0, 0))
    head = hex_af(w * 0.9, w * 0.5, 0).rotate((-90, 0, 0)).translate((d / 2 + w * 0.45,
                                                                        w * 1.2, 0))
    return Part(band + housing + screw + head, [], "hose_clamp", variant,
                {"d": _r(d), "width": _r(w)})


def t_slot_nut(rng, threads):
    size = _size(rng, "M3", "M12")
    d = ISO[size][0]
    b1 = d * _u(rng, 1.6, 2.4)
    b2 = b1 * _u(rng, 0.45, 0.65)
    h1, h2 = d * _u(rng, 0.4, 0.7), d * _u(rng, 0.3, 0.6)
    length = b1 * _u(rng, 1.0, 2.0)
    variant = str(_pick(rng, ["block", "roll_in"]))
    body = box(length, b1, h1, at=(0, 0, h1 / 2)) + box(length, b2, h2, at=(0, 0, h1 + h2 / 2))
    if variant == "roll_in":  # the flange's lower edges rounded along X
        body = body ^ cyl(b1 * 0.62, length * 2, -length).rotate((0, 90, 0)).translate(
            (0, 0, b1 * 0.62 - h1 * 0.05))
    body = body - cyl(d / 2, 1000, -500)
    return Part(body, [(Z, 2)], "t_slot_nut", variant, {"size": size, "length": _r(length)})


def _slot_profile(a: float, cells: int):
    """A T-slot aluminium profile's cross-section solid (1 mm long, z from -0.5 to 0.5): a
    (cells x a) by a rectangle, a T-slot in the middle of each a-wide face segment (an
    opening 0.25 a wide, then a dovetailed cavity widening from 0.2 a to 0.55 a, as real
    profiles have: the cavities of two faces never meet, a web stays between them at each
    corner), a centre bore per cell."""
    m3 = _m3()
    half = a / 2
    y_in, y_mid = half - 0.32 * a, half - 0.16 * a
    slot = [(-0.1 * a, y_in), (0.1 * a, y_in), (0.275 * a, y_mid), (0.125 * a, y_mid),
            (0.125 * a, half + 1), (-0.125 * a, half + 1), (-0.125 * a, y_mid),
            (-0.275 * a, y_mid)]
    cavity = m3.Manifold.extrude(m3.CrossSection([slot]), 2.0).translate((0, 0, -1.0))
    body = box(a * cells, a, 1.0)
    for k in range(cells):
        cx = -(cells - 1) * a / 2 + k * a
        for turn in (0, 180):  # the long faces, +Y and -Y
            body = body - cavity.rotate((0, 0, turn)).translate((cx, 0, 0))
        body = body - cyl(a * 0.12, 2, -1, seg=32).translate((cx, 0, 0))
    for sx, turn in ((1, -90), (-1, 90)):  # the short faces, +X and -X
        body = body - cavity.rotate((0, 0, turn)).translate((sx * (cells - 1) * a / 2, 0, 0))
    return body


def t_slot_extrusion(rng, threads):
    """A cut length of 20 / 30 / 40 mm T-slot profile, square (the quarter turns about its
    length) or double (two cells: the half turns)."""
    a = float(_pick(rng, [20, 30, 40]))
    variant = str(_pick(rng, ["square", "double"]))
    length = a * _u(rng, 1.0, 5.0)
    prof = _slot_profile(a, 1 if variant == "square" else 2)
    body = prof.scale((1.0, 1.0, length))
    gens = [(Z, 4), (X, 2)] if variant == "square" else [(Z, 2), (X, 2)]
    return Part(body, gens, "t_slot_extrusion", variant, {"a": a, "length": _r(length)})


# ---- pipes and valves ------------------------------------------------------------------

def pipe_wye(rng, threads):
    """Three arms at 120 degrees in a plane (an arm on +X): the three-fold axis and the half
    turns about each arm."""
    r = _u(rng, 5, 15)
    arm = r * _u(rng, 2, 4)
    m3 = _m3()
    body = m3.Manifold.sphere(r, SEG)
    bore = m3.Manifold.sphere(r * 0.7, SEG)
    for k in range(3):
        body = body + cyl(r, arm, 0).rotate((0, 90, 0)).rotate((0, 0, 120 * k))
        bore = bore + cyl(r * 0.7, arm + 0.02, -0.01).rotate((0, 90, 0)).rotate((0, 0, 120 * k))
    return Part(body - bore, [(Z, 3), (X, 2)], "pipe_wye", "equal", {"r": _r(r), "arm": _r(arm)})


def pipe_cap(rng, threads):
    r = _u(rng, 6, 30)
    h = r * _u(rng, 0.8, 1.6)
    variant = str(_pick(rng, ["round_cap", "hex_plug", "square_plug"]))
    if variant == "round_cap":
        body = cyl(r, h, 0) - cyl(r * 0.8, h * 0.85, -0.01)
        return Part(body, [(Z, INF)], "pipe_cap", variant, {"r": _r(r)})
    n = 6 if variant == "hex_plug" else 4
    head = prism(n, r * 1.15, h * 0.35, h * 0.65, phase=0.0 if n == 6 else math.pi / 4)
    body = cyl(r * 0.85, h * 0.65, 0) + head
    return Part(body, [(Z, n)], "pipe_cap", variant, {"r": _r(r)})


def pipe_reducer(rng, threads):
    r1 = _u(rng, 8, 30)
    r2 = r1 * _u(rng, 0.45, 0.8)
    length = r1 * _u(rng, 1.5, 3.0)
    variant = str(_pick(rng, ["concentric", "hex_bushing"]))
    if variant == "concentric":
        body = (cyl(r1, length * 0.3, 0) + cyl(r1, length * 0.4, length * 0.3, r_top=r2)
                + cyl(r2, length * 0.3, length * 0.7))
        body = body - (cyl(r1 * 0.85, length * 0.3 + 0.01, -0.01)
                       + cyl(r1 * 0.85, length * 0.4, length * 0.3, r_top=r2 * 0.85)
                       + cyl(r2 * 0.85, length * 0.31, length * 0.7))
        return Part(body, [(Z, INF)], "pipe_reducer", variant, {"r1": _r(r1), "r2": _r(r2)})
    body = cyl(r1 * 0.9, length * 0.5, 0) + hex_af(r1 * 2.1, length * 0.2, length * 0.5) \
        - cyl(r2, 1000, -500)
    return Part(body, [(Z, 6)], "pipe_reducer", variant, {"r1": _r(r1), "r2": _r(r2)})


def ball_valve(rng, threads):
    """A two-piece ball valve along X with a lever handle on its stem: no rotation."""
    r = _u(rng, 6, 20)
    length = r * _u(rng, 4, 6)
    body = cyl(r * 1.6, length * 0.5, -length * 0.25).rotate((0, 90, 0))
    for sx in (-1, 1):
        end = hex_af(r * 2.4, length * 0.25, 0).rotate((0, sx * 90, 0))
        body = body + end.translate((sx * length * 0.25, 0, 0))
    body = body - cyl(r * 0.8, 1000, -500).rotate((0, 90, 0))
    stem = cyl(r * 0.35, r * 1.4, r * 1.4)
    lever = box(length * 0.9, r * 0.5, r * 0.25, at=(length * 0.35, 0, r * 2.9))
    return Part(body + stem + lever, [], "ball_valve", "lever", {"r": _r(r), "length": _r(length)})


# ---- hooks, links, rings, levers -----------------------------------------------------

def s_hook(rng, threads):
    """Two opposite hooks of one wire in a plane: the half turn about its normal (Z)."""
    R = _u(rng, 6, 25)
    wire = R * _u(rng, 0.1, 0.22)
    sweep_deg = _u(rng, 250, 300)
    th = np.linspace(-math.pi / 2, -math.pi / 2 + math.radians(sweep_deg), 64)
    upper = np.column_stack([R * np.cos(th), R + R * np.sin(th), 0 * th])  # from the origin
    path = np.vstack([(-upper)[::-1], upper[1:]])  # the lower hook: the upper turned about Z
    return Part(sweep(path, wire), [(Z, 2)], "s_hook", "open", {"r": _r(R), "wire": _r(wire)})


def chain_link(rng, threads):
    a = _u(rng, 4, 15)  # inner half width
    straight = a * _u(rng, 0.8, 2.5)
    wire = a * _u(rng, 0.3, 0.6)
    s = np.linspace(0, math.pi, 33)[:-1]
    R = a + wire
    top = np.column_stack([R * np.cos(s), straight / 2 + R * np.sin(s), 0 * s])
    side1 = np.column_stack([np.full(8, -R), np.linspace(straight / 2, -straight / 2, 9)[:-1],
                             np.zeros(8)])
    bottom = -top
    side2 = -side1
    path = np.vstack([top, side1, bottom, side2])
    return Part(sweep(path, wire, closed=True), [(Z, 2), (X, 2)], "chain_link", "oval",
                {"a": _r(a), "straight": _r(straight), "wire": _r(wire)})


def o_ring(rng, threads):
    d = _u(rng, 5, 80)
    cs = max(1.0, d * _u(rng, 0.04, 0.15))
    variant = str(_pick(rng, ["round", "square", "grommet"]))
    m3 = _m3()
    if variant == "round":
        body = m3.Manifold.revolve(m3.CrossSection.circle(cs / 2, 32).translate((d / 2 + cs / 2, 0)),
                                   SEG)
    elif variant == "square":
        body = cyl(d / 2 + cs, cs, -cs / 2) - cyl(d / 2, 1000, -500)
    else:  # a rubber grommet: a spool, groove in the middle
        g = cs * 1.2
        body = revolve([(d / 2, -g - cs), (d / 2 + 2 * cs, -g - cs), (d / 2 + 2 * cs, -g),
                        (d / 2 + cs * 0.8, -g), (d / 2 + cs * 0.8, g), (d / 2 + 2 * cs, g),
                        (d / 2 + 2 * cs, g + cs), (d / 2, g + cs)])
    return Part(body, [(Z, INF), (X, 2)], "o_ring", variant, {"d": _r(d), "cs": _r(cs)})


def lever(rng, threads):
    """A flat lever: the hull of two bosses of different sizes, a hole in each (the half turn
    about its length, X); with a grip knob on one end: none."""
    length = _u(rng, 30, 150)
    r1 = length * _u(rng, 0.1, 0.2)
    r2 = r1 * _u(rng, 0.4, 0.8)
    t = _u(rng, 3, 8)
    m3 = _m3()
    plate = m3.Manifold.hull(cyl(r1, t, -t / 2).translate((-length / 2, 0, 0))
                             + cyl(r2, t, -t / 2).translate((length / 2, 0, 0)))
    plate = plate - cyl(r1 * 0.45, 100, -50).translate((-length / 2, 0, 0)) \
        - cyl(r2 * 0.4, 100, -50).translate((length / 2, 0, 0))
    variant = str(_pick(rng, ["plain", "knob"]))
    if variant == "knob":
        plate = plate + cyl(r2 * 0.9, length * 0.25, t / 2).translate((length / 2 - r2 * 0.3, 0, 0))
        return Part(plate, [], "lever", variant, {"length": _r(length)})
    return Part(plate, [(X, 2)], "lever", variant, {"length": _r(length)})


def hex_key(rng, threads):
    s = float(_pick(rng, [1.5, 2, 2.5, 3, 4, 5, 6, 8, 10]))
    long_arm = s * _u(rng, 8, 14)
    short_arm = long_arm * _u(rng, 0.25, 0.45)
    a = hex_af(s, long_arm, 0)
    b = hex_af(s, short_arm, 0).rotate((0, 90, 0)).translate((0, 0, long_arm - s / 2))
    return Part(a + b, [], "hex_key", "l_key", {"s": s, "long": _r(long_arm)})


def u_bolt(rng, threads):
    size = _size(rng, "M5", "M16")
    d, pitch = ISO[size][:2]
    a = d * _u(rng, 1.5, 6)  # half the inner width
    legs = a * _u(rng, 1.2, 3)
    R = a + d / 2
    s = np.linspace(0, math.pi, 41)
    arc = np.column_stack([R * np.cos(s), np.zeros_like(s), legs + R * np.sin(s)])
    body = sweep(arc, d / 2)
    for sx in (-1, 1):  # the legs; threaded: two helices of one hand, phases unmatched: none
        cut = legs * 0.5 if threads else 0.0
        leg = cyl(d / 2, legs - cut + 0.01, cut)
        if threads:
            leg = leg + _shank(d, pitch, cut, 0.0, True)
        body = body + leg.translate((sx * R, 0, 0))
    return Part(body, [] if threads else [(Z, 2)], "u_bolt",
                "threaded" if threads else "plain", {"size": size, "a": _r(a)})


def acorn_nut(rng, threads):
    size = _size(rng, "M3", "M20")
    d, _, s, m, *_ = ISO[size]
    m3 = _m3()
    dome = m3.Manifold.sphere(s * 0.45, SEG) ^ box(s * 2, s * 2, s, at=(0, 0, s / 2))
    body = hex_af(s, m, -m) + dome - cyl(d / 2, m * 1.4, -m - 0.01)
    return Part(body, [(Z, 6)], "acorn_nut", "domed", {"size": size})


def star_washer(rng, threads):
    size = _size(rng, "M3", "M16")
    d1, d2, h = ISO[size][5:8]
    n = int(_pick(rng, [8, 9, 10, 12, 14]))
    variant = str(_pick(rng, ["external", "internal"]))
    m3 = _m3()
    if variant == "external":
        ring = cyl(d2 * 0.4, h, -h / 2) - cyl(d1 / 2, 1000, -500)
        r_in, r_out = d2 * 0.38, d2 * 0.55
    else:
        ring = cyl(d2 / 2, h, -h / 2) - cyl(d1 / 2 + (d2 - d1) * 0.3, 1000, -500)
        r_in, r_out = d1 / 2 + (d2 - d1) * 0.32, d1 / 2
    w = math.pi / n * 0.55
    for k in range(n):
        a = 2 * math.pi * k / n
        pts = [(r_in * math.cos(a - w), r_in * math.sin(a - w)),
               (r_out * math.cos(a - w * 0.6), r_out * math.sin(a - w * 0.6)),
               (r_out * math.cos(a + w * 0.6), r_out * math.sin(a + w * 0.6)),
               (r_in * math.cos(a + w), r_in * math.sin(a + w))]
        if variant == "internal":
            pts = pts[::-1]
        ring = ring + m3.Manifold.extrude(m3.CrossSection([pts]), h).translate((0, 0, -h / 2))
    return Part(ring, [(Z, n), (X, 2)], "star_washer", variant, {"size": size, "teeth": n})


def rod_end(rng, threads):
    size = _size(rng, "M5", "M20")
    d, pitch = ISO[size][:2]
    eye_r = d * _u(rng, 1.2, 1.6)
    bore = eye_r * 0.55
    width = d * _u(rng, 0.8, 1.2)
    length = d * _u(rng, 2, 4)
    eye = cyl(eye_r, width, -width / 2).rotate((90, 0, 0)) - cyl(bore, 100, -50).rotate((90, 0, 0))
    eye = eye.translate((0, 0, length + eye_r * 0.8))
    neck = cyl(d * 0.75, eye_r, length)
    shank = _shank(d, pitch, length, 0.0, threads)
    return Part(eye + neck + shank, [] if threads else [(Z, 2)], "rod_end",
                "threaded" if threads else "plain", {"size": size, "length": _r(length)})


def hand_wheel(rng, threads):
    """A spoked hand wheel: rim, hub, n spokes in one plane (a spoke on +X); with a revolving
    handle on the rim: none."""
    R = _u(rng, 30, 120)
    rim = R * _u(rng, 0.06, 0.1)
    n = int(_pick(rng, [3, 4, 5, 6]))
    hub_r = R * 0.18
    m3 = _m3()
    body = m3.Manifold.revolve(m3.CrossSection.circle(rim, 32).translate((R, 0)), SEG)
    body = body + cyl(hub_r, hub_r * 1.4, -hub_r * 0.7) - cyl(hub_r * 0.45, 1000, -500)
    for k in range(n):
        body = body + cyl(rim * 0.7, R - hub_r * 0.8, hub_r * 0.8, seg=32).rotate(
            (0, 90, 0)).rotate((0, 0, 360.0 * k / n))
    variant = str(_pick(rng, ["plain", "handle"]))
    if variant == "handle":
        a = math.pi / n  # between two spokes
        body = body + cyl(rim * 0.9, R * 0.4, 0).translate((R * math.cos(a), R * math.sin(a), 0))
        return Part(body, [], "hand_wheel", variant, {"r": _r(R), "spokes": n})
    return Part(body, [(Z, n), (X, 2)], "hand_wheel", variant, {"r": _r(R), "spokes": n})


def gear_rack(rng, threads):
    """A straight rack, n teeth centred on its length, two mounting holes: the half turn
    about the normal to its toothed face (Z)."""
    module = _u(rng, 1, 3)
    n = int(rng.integers(8, 30))
    p = math.pi * module
    length = n * p
    b, h = _u(rng, 8, 20), _u(rng, 8, 20)
    m3 = _m3()
    body = box(length, b, h, at=(0, 0, -h / 2))
    for k in range(n):
        x = -length / 2 + (k + 0.5) * p
        pts = [(x - p * 0.3, 0.0), (x + p * 0.3, 0.0), (x + p * 0.15, 2.2 * module),
               (x - p * 0.15, 2.2 * module)]
        tooth = m3.Manifold.extrude(m3.CrossSection([pts]), b).rotate((90, 0, 0)).translate(
            (0, b / 2, 0))
        body = body + tooth
    for sx in (-1, 1):
        body = body - cyl(b * 0.18, 1000, -500, seg=32).rotate((90, 0, 0)).translate(
            (sx * length * 0.3, 0, -h / 2))
    return Part(body, [(Z, 2)], "gear_rack", "straight", {"module": _r(module), "teeth": n})


def timing_pulley(rng, threads):
    n = int(rng.integers(12, 48))
    pitch = float(_pick(rng, [2.0, 3.0, 5.0]))  # GT2 / HTD 3M / 5M
    R = n * pitch / (2 * math.pi)
    width = pitch * _u(rng, 2, 4)
    variant = str(_pick(rng, ["two_flanges", "flange_and_hub"]))
    body = cyl(R, width, -width / 2)
    body = bolt_circle(body, n, R, pitch * 0.28)
    bore = max(2.5, R * 0.3)
    fl = R + pitch * 0.8
    body = body + cyl(fl, pitch * 0.3, width / 2)
    gens = [(Z, n)]
    if variant == "two_flanges":
        body = body + cyl(fl, pitch * 0.3, -width / 2 - pitch * 0.3)
        gens = [(Z, n), (X, 2)]
    else:
        body = body + cyl(R * 0.8, width * 0.8, -width / 2 - width * 0.8)
    body = body - cyl(bore, 1000, -500)
    return Part(body, gens, "timing_pulley", variant, {"teeth": n, "pitch": pitch})


def carriage_bolt(rng, threads):
    size = _size(rng, "M5", "M16")
    d, pitch = ISO[size][:2]
    length = d * float(_pick(rng, [3, 4, 5, 6, 8]))
    head = _dome(d * 1.3, d * 0.55)
    neck = box(d, d, d * 0.6, at=(0, 0, -d * 0.3))
    shank = _shank(d, pitch, length, -length - d * 0.6, threads)
    return Part(head + neck + shank, [] if threads else [(Z, 4)], "carriage_bolt",
                "threaded" if threads else "plain", {"size": size, "length": _r(length)})


def thumb_screw(rng, threads):
    size = _size(rng, "M3", "M10")
    d, pitch = ISO[size][:2]
    length = d * _u(rng, 2, 5)
    n = int(_pick(rng, [7, 9, 12, 16, 20]))
    R = d * _u(rng, 1.2, 2.0)
    h = d * _u(rng, 0.6, 1.2)
    head = bolt_circle(cyl(R, h, length), n, R * 1.05, R * 0.16)
    shank = _shank(d, pitch, length, 0.0, threads)
    return Part(head + shank, [] if threads else [(Z, n)], "thumb_screw",
                "threaded" if threads else "knurled", {"size": size, "flutes": n})


WIDER = (hinge, drawer_pull, caster, c_clamp, compression_spring, torsion_spring, v_pulley,
         ball_bearing, flanged_bushing, shaft_collar, rigid_coupling, parallel_key, woodruff_key,
         keyed_shaft, retaining_ring, spring_pin, taper_pin, rivet, threaded_insert, standoff,
         hose_clamp, t_slot_nut, t_slot_extrusion, pipe_wye, pipe_cap, pipe_reducer, ball_valve,
         s_hook, chain_link, o_ring, lever, hex_key, u_bolt, acorn_nut, star_washer, rod_end,
         hand_wheel, gear_rack, timing_pulley, carriage_bolt, thumb_screw)
