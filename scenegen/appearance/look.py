"""The scene's look beyond the paper's: the seeded draws of each appearance factor.

`scene.look` names a recipe, "paper" (the recipe's one look: a wooden table, one point
light, a plain world, the library's 21 object materials, an ideal camera) or "varied"; each
factor's section ([lighting], [surfaces], [finishes], [sensor], [clutter]) may override it
with its own `mode` and sets its ranges. A factor in "paper" mode draws nothing and leaves
the scene as the paper makes it, so the paper look is byte-identical to the data built before these factors
existed. A "varied" factor draws from its own generator, seeded [dataset seed, scene index,
2, factor], so turning one factor on changes no other draw, and writes what it drew into the
scene spec's "look" (recorded in scenes/shard-*.parquet with the rest of the spec).

Where the ranges come from (each is a config value, with its rule, in config/sections.py; only the
azimuth of the world's bright side, 0 to 360 degrees, is not):
- lights: 1 to 4 of point (bulbs), area (ceiling panels, 0.3 to 1.2 m: 600 x 600 mm LED
  panels and 1.2 m troffers), spot (track lights, 30 to 70 degree cones) and sun (a window,
  0.5 to 10 degrees: a clear sun to a hazy one); colour temperature 2700 K (warm white LED,
  incandescent) to 6500 K (daylight, D65), EN 12464-1's workshop range being 4000 to 5000 K;
  total power the paper's 60 to 300 W scaled by 2^U(-1, 1) (two stops of exposure: wider
  clips white boards under several lights, as a camera's auto-exposure would not);
- world: a sky-to-ground gradient (no download) of strength 0.05 to 0.8 and a random
  direction of its bright side, tinted 5000 to 9000 K (overcast to blue sky);
- surfaces: steel plate (plain, painted, galvanised), rubber and ESD mats, painted MDF,
  cardboard, concrete, plastic bin floors, felt (materials/table_surfaces.json), and the
  paper's woods for a share of scenes; wear from none to `wear_max` (0.5: a bench in daily
  use, a quarter of it under dust, oil and swarf) in patches 3 to 15 cm, with sliding scuffs;
- finishes: the finishes hardware ships in (materials/finishes.json): zinc clear and yellow
  chromate, black oxide, stainless, brass, bronze, anodised aluminium in six colours,
  hot-dip galvanised, powder coat, nylon and other plastics in their usual colours; roughness
  and tint jittered within each as the library's materials are; grime (oil, fingerprints) on
  `grime_fraction` of the parts (0.3), smudges 4 to 15 mm (a fingertip's print), up to
  `grime_max`;
- clutter: 1 to 4 distractors, boxes, cylinders, spheres and capsules 2 to 8 cm (the size of
  the parts around them), in the library's object materials and finishes;
- sensor: f/2.8 to f/16 focused at the target, on a 2/3-inch sensor 8.45 mm wide (a common
  machine-vision sensor, Sony IMX250: 2448 px of 3.45 um; the frame's pixels are that width
  over the frame's width), exposure error +-0.5 EV, auto white balance error 5 % (sigma, R and
  B), shot noise of a 2,000 to 20,000 electron full well (small CMOS pixels to the IMX250's
  about 10,000) and read noise up to 0.5 % of full scale (a camera at high gain), JPEG at
  quality 60 to 95 for half the scenes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from ..config import LOOK_FACTORS as FACTORS
from . import library
from .rig import KINDS, Light, PaperLight, World


class Sensor(TypedDict):
    """look["sensor"]: the camera a scene's crops are seen through (appearance/sensor.py)."""

    fstop: float
    sensor_width_m: float
    exposure_ev: float
    wb_r: float
    wb_b: float
    noise_gain: float  # 1 / full well: shot-noise variance per unit of signal
    noise_read: float
    jpeg_quality: int  # 0: no JPEG
    seed: int  # the noise's own generator


class Distractor(TypedDict):
    """One of spec["distractors"] (scene/distractors.py makes its shape)."""

    distractor_index: int
    kind: str  # box | cylinder | sphere | capsule
    size_m: list[float]
    material_id: str
    material_jitter: dict


class Look(TypedDict, total=False):
    """spec["look"]: what each varied factor drew (a factor in paper mode draws nothing).
    The surfaces and finishes draws also set the spec's `table_material_id` and objects'
    `material_id`, where the paper look's draws are."""

    lights: list[dict]  # rig.Light.to_spec() each
    world: dict  # rig.World.to_spec()
    surface: str
    surface_wear: float
    finishes: list[str]
    grime: list[float]
    sensor: Sensor
    clutter: list[str]  # the distractors' kinds


def varied(cfg) -> list[str]:
    return [f for f in FACTORS if cfg.factor_mode(f) == "varied"]


def _rng(seed: int, index: int, factor: str) -> np.random.Generator:
    return np.random.default_rng([seed, index, 2, FACTORS.index(factor)])


def blackbody_rgb(kelvin: float) -> list[float]:
    """Linear Rec.709 / sRGB colour of a black body at `kelvin` (1667 to 25000 K), luminance
    1: the CIE 1931 chromaticity of Kang et al. (2002)'s fit to the Planckian locus, then
    XYZ (Y = 1) to linear sRGB (IEC 61966-2-1), negatives clipped."""
    t = float(np.clip(kelvin, 1667.0, 25000.0))
    if t <= 4000.0:
        x = -0.2661239e9 / t ** 3 - 0.2343589e6 / t ** 2 + 0.8776956e3 / t + 0.179910
    else:
        x = -3.0258469e9 / t ** 3 + 2.1070379e6 / t ** 2 + 0.2226347e3 / t + 0.240390
    if t <= 2222.0:
        y = -1.1063814 * x ** 3 - 1.34811020 * x ** 2 + 2.18555832 * x - 0.20219683
    elif t <= 4000.0:
        y = -0.9549476 * x ** 3 - 1.37418593 * x ** 2 + 2.09137015 * x - 0.16748867
    else:
        y = 3.0817580 * x ** 3 - 5.87338670 * x ** 2 + 3.75112997 * x - 0.37001483
    X, Y, Z = x / y, 1.0, (1.0 - x - y) / y
    rgb = [3.2406 * X - 1.5372 * Y - 0.4986 * Z, -0.9689 * X + 1.8758 * Y + 0.0415 * Z,
           0.0557 * X - 0.2040 * Y + 1.0570 * Z]
    return [round(max(c, 0.0), 5) for c in rgb]


def paper_light(cfg, rng: np.random.Generator) -> PaperLight:
    """The paper's one point light, drawn from the scene's own generator (scene/sample.py,
    between the table and the cameras), and its plain world's strength: the spec's `light`
    (rig.rig_of makes the rig of it)."""
    lc = cfg.light
    return {"position": [float(rng.uniform(-lc.xy_range_m, lc.xy_range_m)),
                         float(rng.uniform(-lc.xy_range_m, lc.xy_range_m)),
                         float(rng.uniform(lc.z_min_m, lc.z_max_m))],
            "power_w": float(rng.uniform(lc.power_min_w, lc.power_max_w)),
            "ambient_strength": float(lc.ambient_strength)}


@dataclass(frozen=True)
class Draws:
    """What the varied factors drew for a scene: the spec's `look`, and what they put in
    place of the paper's draws: the table's material and jitter (surfaces), each object's
    material and jitter (finishes), the distractors (clutter); None where a factor drew
    nothing. `apply` puts them in a spec."""

    look: Look
    table: tuple[str, dict] | None = None
    objects: list[tuple[str, dict]] | None = None
    distractors: list[Distractor] | None = None

    def apply(self, spec: dict) -> dict:
        """`spec` with the draws in it (a new dict; `spec` is left as it was)."""
        out = {**spec}
        if self.table is not None:
            out["table_material_id"], out["table_jitter"] = self.table
        if self.objects is not None:
            out["objects"] = [{**o, "material_id": m, "material_jitter": j}
                              for o, (m, j) in zip(spec["objects"], self.objects)]
        if self.distractors is not None:
            out["distractors"] = self.distractors
        if self.look:
            out["look"] = self.look
        return out


def draw(cfg, seed: int, index: int, spec: dict) -> Draws:
    """Every varied factor's draws for scene `index` (nothing for the paper look), from the
    factor's own generator; `spec` (the paper's draws) is read, never changed."""
    look: Look = {}
    if cfg.factor_mode("lighting") == "varied":
        lights, world = _lights(cfg, _rng(seed, index, "lighting"))
        look["lights"], look["world"] = [lt.to_spec() for lt in lights], world.to_spec()
    lib = library.library()
    table = objects = distractors = None
    if cfg.factor_mode("surfaces") == "varied":
        table = _surface(cfg.surfaces, lib, _rng(seed, index, "surfaces"),
                         (spec["table_material_id"], spec["table_jitter"]))
        look["surface"], look["surface_wear"] = table[0], table[1].get("wear", 0.0)
    if cfg.factor_mode("finishes") == "varied":
        objects = _finishes(cfg.finishes, lib, _rng(seed, index, "finishes"),
                            [(o["material_id"], o["material_jitter"]) for o in spec["objects"]])
        look["finishes"] = [m for m, _ in objects]
        look["grime"] = [j.get("wear", 0.0) for _, j in objects]
    if cfg.factor_mode("sensor") == "varied":
        look["sensor"] = _sensor(cfg.sensor, _rng(seed, index, "sensor"))
    if cfg.factor_mode("clutter") == "varied":
        distractors = _distractors(cfg.clutter, lib, _rng(seed, index, "clutter"))
        look["clutter"] = [d["kind"] for d in distractors]
    return Draws(look, table, objects, distractors)


def _surface(sc, lib, rng: np.random.Generator, paper: tuple[str, dict]) -> tuple[str, dict]:
    """The table's material and jitter: a surface of the library for 1 - wood_fraction of
    the scenes (else the paper's wood), worn in patches."""
    mat_id, jitter = paper
    if rng.uniform() >= sc.wood_fraction:
        mat = lib.surfaces[int(rng.integers(len(lib.surfaces)))]
        mat_id, jitter = mat["id"], library.jitter(rng)
    wear = round(float(rng.uniform(0.0, sc.wear_max)), 4)
    if wear > 0.0:
        jitter = {**jitter, "wear": wear, "scuffs": True, "wear_size_m": round(float(
            rng.uniform(sc.wear_size_min_m, sc.wear_size_max_m)), 4)}
    return mat_id, jitter


def _finishes(fc, lib, rng: np.random.Generator, paper: list[tuple[str, dict]]
              ) -> list[tuple[str, dict]]:
    """Each object's material and jitter: a finish of the library for 1 - library_fraction
    of them (else the paper's draw), with grime on grime_fraction."""
    out = []
    for mat_id, jitter in paper:
        if rng.uniform() >= fc.library_fraction:
            mat = lib.finishes[int(rng.integers(len(lib.finishes)))]
            mat_id, jitter = mat["id"], library.jitter(rng)
        if rng.uniform() < fc.grime_fraction:
            jitter = {**jitter, "grime": True,
                      "wear": round(float(rng.uniform(0.0, fc.grime_max)), 4),
                      "wear_size_m": round(float(rng.uniform(fc.grime_size_min_m,
                                                             fc.grime_size_max_m)), 4)}
        out.append((mat_id, jitter))
    return out


def sensor_of(spec: dict) -> Sensor | None:
    """The camera a scene's crops are seen through ([sensor] varied), or None (ideal)."""
    return spec.get("look", {}).get("sensor")


DISTRACTOR_KINDS = ("box", "cylinder", "sphere", "capsule")


def _distractors(cc, lib, rng: np.random.Generator) -> list[Distractor]:
    """Simple shapes with a material of the library each (scene/distractors.py makes them)."""
    mats = lib.objects + lib.finishes
    out = []
    for k in range(int(rng.integers(cc.count_min, cc.count_max + 1))):
        kind = DISTRACTOR_KINDS[int(rng.integers(len(DISTRACTOR_KINDS)))]
        size = [round(float(v), 4) for v in rng.uniform(cc.size_min_m, cc.size_max_m, 3)]
        mat = mats[int(rng.integers(len(mats)))]
        out.append({"distractor_index": k, "kind": kind, "size_m": size,
                    "material_id": mat["id"], "material_jitter": library.jitter(rng)})
    return out


def _lights(cfg, rng: np.random.Generator) -> tuple[list[Light], World]:
    lc, base = cfg.lighting, cfg.light
    n = int(rng.integers(lc.lights_min, lc.lights_max + 1))
    total = float(rng.uniform(base.power_min_w, base.power_max_w)
                  * 2.0 ** rng.uniform(-lc.exposure_ev, lc.exposure_ev))
    share = rng.dirichlet(np.ones(n))
    lights = []
    kinds = lc.kinds.split(",")  # (the config's: its order is the draws')
    for k in range(n):  # the draws' order is the data's: never reorder them
        kind = kinds[int(rng.integers(len(kinds)))]
        kelvin = float(rng.uniform(lc.temperature_min_k, lc.temperature_max_k))
        power = round(total * float(share[k]), 3)
        position = (round(float(rng.uniform(-base.xy_range_m, base.xy_range_m)), 4),
                    round(float(rng.uniform(-base.xy_range_m, base.xy_range_m)), 4),
                    round(float(rng.uniform(base.z_min_m, base.z_max_m)), 4))
        target = (*(round(float(v), 4)
                    for v in rng.uniform(-lc.target_range_m, lc.target_range_m, 2)), 0.0)
        own = KINDS[kind].draw(lc, rng)
        lights.append(Light(kind, position, power, tuple(blackbody_rgb(kelvin)), round(kelvin, 1),
                            target, **own))
    kelvin = float(rng.uniform(lc.world_temperature_min_k, lc.world_temperature_max_k))
    strength = round(float(rng.uniform(lc.world_strength_min, lc.world_strength_max)), 4)
    azimuth = round(float(rng.uniform(0.0, 360.0)), 2)
    elevation = round(float(rng.uniform(lc.world_elevation_min_deg, lc.world_elevation_max_deg)), 2)
    world = World("gradient", strength, tuple(blackbody_rgb(kelvin)), round(kelvin, 1),
                  azimuth, elevation,
                  round(float(rng.uniform(lc.world_ground_min, lc.world_ground_max)), 4))
    return lights, world


def _sensor(sc, rng: np.random.Generator) -> Sensor:
    full_well = math.exp(rng.uniform(math.log(sc.full_well_min_e), math.log(sc.full_well_max_e)))
    out = {"fstop": round(float(math.exp(rng.uniform(math.log(sc.fstop_min),
                                                     math.log(sc.fstop_max)))), 3),
           "sensor_width_m": sc.sensor_width_mm * 1e-3,
           "exposure_ev": round(float(rng.uniform(-sc.exposure_error_ev, sc.exposure_error_ev)), 4),
           "wb_r": round(float(math.exp(rng.normal(0.0, sc.white_balance_error))), 4),
           "wb_b": round(float(math.exp(rng.normal(0.0, sc.white_balance_error))), 4),
           "noise_gain": round(1.0 / full_well, 7),
           "noise_read": round(float(rng.uniform(0.0, sc.read_noise_max)), 5),
           "jpeg_quality": 0, "seed": int(rng.integers(0, 2 ** 31 - 1))}
    if rng.uniform() < sc.jpeg_fraction:
        out["jpeg_quality"] = int(rng.integers(sc.jpeg_quality_min, sc.jpeg_quality_max + 1))
    return out
