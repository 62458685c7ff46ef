"""Procedural Blender node graphs for the material library (templates: wood, metal, leather).

CAD models have no UVs: every texture is a 3D procedural evaluated in object coordinates
(`Texture Coordinate > Object`), which is seamless over the whole model whatever its topology.
Per-instance jitter (colour gain and hue, roughness, pattern scale, texture-space offset)
comes from the scene spec, so it is seeded.
"""

from __future__ import annotations

import colorsys
import math

import bpy


def _color(rgb, jitter: dict) -> tuple[float, float, float, float]:
    h, s, v = colorsys.rgb_to_hsv(*[max(0.0, min(1.0, c)) for c in rgb])
    h = (h + jitter.get("hue_shift", 0.0)) % 1.0
    v = max(0.0, min(1.0, v * jitter.get("color_gain", 1.0)))
    r, g, b = colorsys.hsv_to_rgb(h, s, v)
    return (r, g, b, 1.0)


def _rough(value: float, jitter: dict) -> float:
    return max(0.02, min(1.0, value + jitter.get("roughness_offset", 0.0)))


def _coords(nt, jitter: dict, scale: tuple[float, float, float]):
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    k = jitter.get("scale_factor", 1.0)
    mp.inputs["Scale"].default_value = (scale[0] * k, scale[1] * k, scale[2] * k)
    seed = int(jitter.get("seed", 0))
    mp.inputs["Location"].default_value = ((seed % 997) * 0.37, (seed % 991) * 0.53,
                                           (seed % 983) * 0.29)
    nt.links.new(tc.outputs["Object"], mp.inputs["Vector"])
    return mp.outputs["Vector"]


def build(entry: dict, jitter: dict, name: str) -> bpy.types.Material:
    """A new Blender material for a library entry."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    template = entry["template"]
    if template == "wood":
        _wood(nt, bsdf, entry, jitter)
    elif template == "metal":
        _metal(nt, bsdf, entry, jitter)
    elif template == "leather":
        _leather(nt, bsdf, entry, jitter)
    elif template == "plastic":
        _plastic(nt, bsdf, entry, jitter)
    else:
        raise ValueError(f"material {entry['id']}: unknown template {template!r}")
    if jitter.get("wear", 0.0) > 0.0:
        _wear(nt, bsdf, jitter)
    return mat


DIRT_RGB = (0.08, 0.074, 0.066, 1.0)  # dust, oil and swarf: a dark, nearly neutral grey
DIRT_ROUGHNESS = 0.85
GRIME_ROUGHNESS = 0.6  # an oil film: hazed, not matte


def _wear(nt, bsdf, j: dict) -> None:
    """Wear and dirt over any template (the varied look's [surfaces] wear, [finishes] grime):
    blotches of `wear_size_m` where a low-frequency noise passes a threshold that falls as
    `wear` (0 to 1) rises, so more of the surface is covered and more strongly: there the
    colour goes towards dirt, the roughness towards a dull film's and the metal towards a
    dielectric (dust). `grime` (a part's oil and fingerprints): a thin film instead, the
    metal kept, the colour darkened less, the gloss hazed. `scuffs`: fine streaks along one
    direction (a bench's sliding marks) that roughen the finish without darkening it.
    Object coordinates, offset by the seed."""
    a = float(j["wear"])
    film = bool(j.get("grime"))
    vec, mask = _wear_mask(nt, a, float(j.get("wear_size_m", 0.05)), int(j.get("seed", 0)),
                           film)
    nt.links.new(_mixed(nt, bsdf, mask, "Base Color", "RGBA", DIRT_RGB, 6, 7, 2),
                 bsdf.inputs["Base Color"])
    rough = _mixed(nt, bsdf, mask, "Roughness", "FLOAT",
                   GRIME_ROUGHNESS if film else DIRT_ROUGHNESS, 2, 3, 0)
    if j.get("scuffs"):
        rough = _scuffed(nt, vec, rough, a)
    nt.links.new(rough, bsdf.inputs["Roughness"])
    if not film:
        nt.links.new(_mixed(nt, bsdf, mask, "Metallic", "FLOAT",
                            0.3 * bsdf.inputs["Metallic"].default_value, 2, 3, 0),
                     bsdf.inputs["Metallic"])


def _wear_mask(nt, a: float, size: float, seed: int, film: bool):
    """(object coordinates at the blotches' scale offset by the seed, the wear mask: soft
    patches where a low-frequency noise passes a threshold falling with `a`, uneven inside;
    half as strong for a film)."""
    seed += 7919
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Scale"].default_value = (1.0 / size,) * 3
    mp.inputs["Location"].default_value = ((seed % 997) * 0.41, (seed % 991) * 0.57,
                                           (seed % 983) * 0.23)
    nt.links.new(tc.outputs["Object"], mp.inputs["Vector"])
    n = _noise(nt, mp.outputs["Vector"], 1.0, 5.0, 0.6, distortion=0.3)
    low = 0.58 - 0.16 * a
    ramp = nt.nodes.new("ShaderNodeMapRange")  # soft-edged patches, never opaque
    ramp.inputs["From Min"].default_value, ramp.inputs["From Max"].default_value = low, low + 0.3
    ramp.inputs["To Max"].default_value = 0.15 + 0.5 * a
    nt.links.new(n, ramp.inputs["Value"])
    fine = _noise(nt, mp.outputs["Vector"], 12.0, 3.0, 0.6)  # dust is uneven inside a patch
    mask = _math(nt, "MULTIPLY", ramp.outputs["Result"], _math(nt, "MULTIPLY_ADD", fine, 0.8, 0.6))
    if film:
        mask = _math(nt, "MULTIPLY", mask, 0.5)
    return mp.outputs["Vector"], mask


def _mixed(nt, bsdf, mask, name: str, data_type: str, b, a_i: int, b_i: int, out_i: int):
    """The BSDF input `name` (its link or its value) mixed towards `b` by `mask`."""
    sock = bsdf.inputs[name]
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = data_type
    nt.links.new(mask, mix.inputs[0])
    if sock.is_linked:
        nt.links.new(sock.links[0].from_socket, mix.inputs[a_i])
    else:
        mix.inputs[a_i].default_value = sock.default_value
    mix.inputs[b_i].default_value = b
    return mix.outputs[out_i]


def _scuffed(nt, vec, rough, a: float):
    """`rough` raised by fine streaks along one direction (a bench's sliding marks)."""
    streak = _stretched(nt, vec, 8.0, 0.25, 8.0)
    lines = nt.nodes.new("ShaderNodeMapRange")
    lines.inputs["From Min"].default_value, lines.inputs["From Max"].default_value = 0.6, 0.7
    lines.inputs["To Max"].default_value = 0.3 * a
    nt.links.new(_noise(nt, streak, 1.0, 3.0, 0.5), lines.inputs["Value"])
    return _math(nt, "MINIMUM", _math(nt, "ADD", rough, lines.outputs["Result"]), 1.0)


def _math(nt, op: str, a, b=None, c=None):
    """A Math node: inputs are sockets or numbers; returns its output socket."""
    n = nt.nodes.new("ShaderNodeMath")
    n.operation = op
    for k, v in enumerate((a, b, c)):
        if v is None:
            continue
        if isinstance(v, (int, float)):
            n.inputs[k].default_value = float(v)
        else:
            nt.links.new(v, n.inputs[k])
    return n.outputs[0]


def _noise(nt, vec, scale: float, detail: float, roughness: float = 0.5, distortion: float = 0.0):
    n = nt.nodes.new("ShaderNodeTexNoise")
    n.inputs["Scale"].default_value = scale
    n.inputs["Detail"].default_value = detail
    n.inputs["Roughness"].default_value = roughness
    n.inputs["Distortion"].default_value = distortion
    nt.links.new(vec, n.inputs["Vector"])
    return n.outputs[0]


def _stretched(nt, vec, sx: float, sy: float, sz: float):
    m = nt.nodes.new("ShaderNodeMapping")
    m.inputs["Scale"].default_value = (sx, sy, sz)
    nt.links.new(vec, m.inputs["Vector"])
    return m.outputs["Vector"]


def _wood(nt, bsdf, e: dict, j: dict) -> None:
    """Sawn boards: rings around a log axis below the surface, seen as arcs and stripes,
    fine grain streaked along the board, colour and ring offset varying board to board,
    dark seams between boards, a little bump. Board direction from the jitter (rotation
    about Z); all in object coordinates (metres). The graph is wired top to bottom by the
    helpers below, in this order."""
    vec, y, w, board, rnd = _boards(nt, e, j)
    ring = _rings(nt, vec, board, w, rnd, e)
    grain_vec = _stretched(nt, vec, 2.0, e["grain_scale"], e["grain_scale"])
    grain = _noise(nt, grain_vec, 1.0, 2.0, 0.6)
    tone = _math(nt, "MULTIPLY_ADD", ring, 0.65, _math(nt, "MULTIPLY", grain, 0.35))
    board_tone = _board_tone(nt, tone, rnd, e, j)
    # seams: a thin dark line where y is a multiple of the board width
    t = _math(nt, "PINGPONG", _math(nt, "DIVIDE", y, w), 0.5)  # 0 at a seam, 0.5 mid-board
    seam = _math(nt, "GREATER_THAN", t, e.get("seam_width_m", 0.0015) / w)  # 0 on a seam
    shade = nt.nodes.new("ShaderNodeMix")
    shade.data_type = "RGBA"
    shade.blend_type = "MULTIPLY"
    nt.links.new(_math(nt, "SUBTRACT", 1.0, seam), shade.inputs[0])
    nt.links.new(board_tone, shade.inputs[6])
    shade.inputs[7].default_value = (0.25, 0.2, 0.15, 1.0)
    nt.links.new(shade.outputs[2], bsdf.inputs["Base Color"])
    rough = _math(nt, "MULTIPLY_ADD", grain, 0.2, _rough(e["roughness"], j) - 0.1)
    nt.links.new(rough, bsdf.inputs["Roughness"])
    if not e.get("bump_strength"):
        return
    # a bump costs about 7% of a preview frame here: only the weathered finishes have one
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = e["bump_strength"]
    bump.inputs["Distance"].default_value = 0.0005
    # the bump's height is evaluated three times per shading point: keep it to the seams
    # (no texture inside it: the grain shows through colour and roughness)
    nt.links.new(seam, bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])


def _boards(nt, e: dict, j: dict):
    """The boards' coordinates (object space, turned by the jitter's seed about Z): (vector,
    its Y across the boards, the board width, the board's number, three random values per
    board)."""
    seed = int(j.get("seed", 0))
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    angle = math.radians(e.get("board_angle_deg", 0.0) + (seed % 4) * 45.0 * e.get("turn", 1.0))
    mp.inputs["Rotation"].default_value = (0.0, 0.0, angle)
    k = j.get("scale_factor", 1.0)
    mp.inputs["Scale"].default_value = (k, k, k)
    nt.links.new(tc.outputs["Object"], mp.inputs["Vector"])
    vec = mp.outputs["Vector"]
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(vec, sep.inputs["Vector"])
    y = sep.outputs["Y"]
    w = float(e.get("plank_width_m", 1e3))
    board = _math(nt, "FLOOR", _math(nt, "DIVIDE", y, w))
    wn = nt.nodes.new("ShaderNodeTexWhiteNoise")  # three random values per board
    wn.noise_dimensions = "1D"
    nt.links.new(_math(nt, "ADD", board, (seed % 1009) * 0.731), wn.inputs["W"])
    rgb = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(wn.outputs["Color"], rgb.inputs["Color"])
    return vec, y, w, board, (rgb.outputs[0], rgb.outputs[1], rgb.outputs[2])


def _rings(nt, vec, board, w: float, rnd, e: dict):
    """Growth rings (0..1, sharp at the latewood) of each board's log."""
    # the log's axis runs along the board (X) at (y_c, z_c): below the top, off-centre, and a
    # little tilted to the board face, so the rings it cuts show as the arches
    # ("cathedrals") of flat-sawn boards instead of straight stripes
    y_c = _math(nt, "MULTIPLY_ADD", rnd[0], w * 1.6, _math(nt, "MULTIPLY_ADD", board, w, -w * 0.3))
    z_c = _math(nt, "MULTIPLY_ADD", rnd[1], -e.get("log_depth_m", 0.25), -0.03)
    centre = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(y_c, centre.inputs["Y"])
    nt.links.new(z_c, centre.inputs["Z"])
    rel = nt.nodes.new("ShaderNodeVectorMath")
    rel.operation = "SUBTRACT"
    nt.links.new(vec, rel.inputs[0])
    nt.links.new(centre.outputs["Vector"], rel.inputs[1])
    tilt = nt.nodes.new("ShaderNodeMapping")
    tilt.inputs["Rotation"].default_value = (0.0, e.get("tilt", 0.06), 0.0)
    nt.links.new(rel.outputs["Vector"], tilt.inputs["Vector"])
    # Wave RINGS about X: fract(scale * 20 / (2 pi) * |(y, z)| + distortion * noise)
    wave = nt.nodes.new("ShaderNodeTexWave")
    wave.wave_type = "RINGS"
    wave.rings_direction = "X"
    wave.wave_profile = "SAW"
    wave.inputs["Scale"].default_value = e["ring_density"] * 2 * math.pi / 20.0
    wave.inputs["Distortion"].default_value = e["distortion"] * math.pi
    wave.inputs["Detail"].default_value = 1.0
    wave.inputs["Detail Scale"].default_value = 0.3
    nt.links.new(tilt.outputs["Vector"], wave.inputs["Vector"])
    return _math(nt, "POWER", wave.outputs[0], e.get("latewood_sharpness", 3.0))


def _board_tone(nt, tone, rnd, e: dict, j: dict):
    """The wood's colour of `tone` (light to dark), each board a little brighter or darker,
    warmer or cooler."""
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = _color(e["color_light"], j)
    ramp.color_ramp.elements[1].color = _color(e["color_dark"], j)
    ramp.color_ramp.elements[0].position = 0.15
    ramp.color_ramp.elements[1].position = 0.9
    nt.links.new(tone, ramp.inputs["Fac"])
    var = float(e.get("board_variation", 0.2))  # board-to-board brightness
    board_tone = nt.nodes.new("ShaderNodeMix")
    board_tone.data_type = "RGBA"
    board_tone.blend_type = "MULTIPLY"
    board_tone.inputs[0].default_value = 1.0
    nt.links.new(ramp.outputs["Color"], board_tone.inputs[6])
    gain = _math(nt, "MULTIPLY_ADD", rnd[2], 2 * var, 1.0 - var)
    comb = nt.nodes.new("ShaderNodeCombineColor")
    for k in range(3):  # a warmer or cooler board: the red channel moves a little more
        nt.links.new(_math(nt, "MULTIPLY_ADD", rnd[0], 0.06 * (1 - k), gain) if k == 0 else gain,
                     comb.inputs[k])
    nt.links.new(comb.outputs["Color"], board_tone.inputs[7])
    return board_tone.outputs[2]


def _metal(nt, bsdf, e: dict, j: dict) -> None:
    s = e["noise_scale"]
    vec = _coords(nt, j, (s, s, s * 40.0) if e.get("brushed") else (s, s, s))
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 1.0
    noise.inputs["Detail"].default_value = 6.0
    nt.links.new(vec, noise.inputs["Vector"])
    rough = nt.nodes.new("ShaderNodeMapRange")
    base = _rough(e["roughness"], j)
    rough.inputs["To Min"].default_value = max(0.01, base - 0.12)
    rough.inputs["To Max"].default_value = min(1.0, base + 0.12)
    nt.links.new(noise.outputs["Fac"], rough.inputs["Value"])
    nt.links.new(rough.outputs["Result"], bsdf.inputs["Roughness"])
    bsdf.inputs["Metallic"].default_value = 1.0
    bsdf.inputs["Base Color"].default_value = _color(e["base_color"], j)
    if e.get("brushed"):  # turned / brushed: highlights stretched along circles about Z
        bsdf.inputs["Anisotropic"].default_value = 0.7
        tan = nt.nodes.new("ShaderNodeTangent")
        tan.direction_type = "RADIAL"
        tan.axis = "Z"
        nt.links.new(tan.outputs["Tangent"], bsdf.inputs["Tangent"])


def _plastic(nt, bsdf, e: dict, j: dict) -> None:
    """Moulded plastic or rubber: a flat colour, a faint moulding texture, dielectric gloss.
    `color_variation` v (the varied look's concrete, board, mats; absent in the paper's
    materials): the colour times (1 + v (noise - 1/2)) at two scales, blotches 20x the
    texture's size and the texture's own speckle."""
    vec = _coords(nt, j, (e.get("noise_scale", 300.0),) * 3)
    n = _noise(nt, vec, 1.0, 4.0)
    bsdf.inputs["Base Color"].default_value = _color(e["base_color"], j)
    v = float(e.get("color_variation", 0.0))
    if v:
        blotch = _math(nt, "MULTIPLY_ADD", _noise(nt, vec, 0.05, 6.0, 0.6), v, 1.0 - v / 2)
        speck = _math(nt, "MULTIPLY_ADD", n, v, 1.0 - v / 2)
        scaled = nt.nodes.new("ShaderNodeVectorMath")
        scaled.operation = "SCALE"
        scaled.inputs[0].default_value = _color(e["base_color"], j)[:3]
        nt.links.new(_math(nt, "MULTIPLY", blotch, speck), scaled.inputs["Scale"])
        nt.links.new(scaled.outputs["Vector"], bsdf.inputs["Base Color"])
    nt.links.new(_math(nt, "MULTIPLY_ADD", n, 0.1, _rough(e["roughness"], j) - 0.05),
                 bsdf.inputs["Roughness"])
    bsdf.inputs["Specular IOR Level"].default_value = e.get("specular", 0.5)
    if e.get("bump_strength"):
        bump = nt.nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = e["bump_strength"]
        nt.links.new(n, bump.inputs["Height"])
        nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])


def _leather(nt, bsdf, e: dict, j: dict) -> None:
    s = e["grain_scale"]
    vec = _coords(nt, j, (s, s, s))
    vor = nt.nodes.new("ShaderNodeTexVoronoi")
    vor.inputs["Scale"].default_value = 1.0
    nt.links.new(vec, vor.inputs["Vector"])
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = e["bump_strength"]
    nt.links.new(vor.outputs["Distance"], bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    bsdf.inputs["Base Color"].default_value = _color(e["base_color"], j)
    bsdf.inputs["Roughness"].default_value = _rough(e["roughness"], j)
