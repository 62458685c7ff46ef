"""Procedural Blender node graphs for the material library (templates: wood, metal, leather).

CAD models have no UVs: every texture is a 3D procedural evaluated in object coordinates
(`Texture Coordinate > Object`), which is seamless over the whole model whatever its topology.
Per-instance jitter (colour gain and hue, roughness, pattern scale, texture-space offset)
comes from the scene spec, so it is seeded.
"""

from __future__ import annotations

import colorsys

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
    else:
        raise ValueError(f"material {entry['id']}: unknown template {template!r}")
    return mat


def _wood(nt, bsdf, e: dict, j: dict) -> None:
    vec = _coords(nt, j, (e["ring_scale"], e["ring_scale"], e["ring_scale"] * 0.15))
    wave = nt.nodes.new("ShaderNodeTexWave")
    wave.wave_type = "RINGS"
    wave.rings_direction = "Z"
    wave.inputs["Scale"].default_value = 1.0
    wave.inputs["Distortion"].default_value = e["distortion"]
    wave.inputs["Detail"].default_value = 3.0
    nt.links.new(vec, wave.inputs["Vector"])
    grain = nt.nodes.new("ShaderNodeTexNoise")
    grain.inputs["Scale"].default_value = e["grain_scale"]
    grain.inputs["Detail"].default_value = 4.0
    nt.links.new(vec, grain.inputs["Vector"])
    mix = nt.nodes.new("ShaderNodeMath")
    mix.operation = "MULTIPLY_ADD"
    nt.links.new(grain.outputs["Fac"], mix.inputs[0])
    mix.inputs[1].default_value = 0.35
    nt.links.new(wave.outputs["Fac"], mix.inputs[2])
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = _color(e["color_dark"], j)
    ramp.color_ramp.elements[1].color = _color(e["color_light"], j)
    ramp.color_ramp.elements[0].position = 0.25
    ramp.color_ramp.elements[1].position = 0.95
    nt.links.new(mix.outputs[0], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = _rough(e["roughness"], j)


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
