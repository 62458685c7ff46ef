"""The typed configuration: the paper's recipe values are the defaults.

One `Config` (nested dataclasses) describes a dataset. It loads from TOML, takes per-field
overrides (`section.field=value`), prints as TOML and hashes to a short id that is written
into every shard: two datasets with the same hash were made by the same recipe.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from .errors import ConfigError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as a package
    import tomli as tomllib

# Limits the simulator and storage are built for: a scene's objects settle together (contact
# pairs grow with their square); a plan's shards are files in two folders and entries of
# plan.json and manifest.json, read whole by status and finalize.
MAX_OBJECTS = 100
MAX_SHARDS = 100_000

# The table: a 1 m x 1 m slab whose top face is z = 0. Physics and renderer share it.
TABLE_HALF_M = 0.5
TABLE_THICKNESS_M = 0.05


@dataclass(frozen=True)
class Rule:
    """What one config field accepts: a range (ge / gt / le / lt) or a set of choices."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple | None = None

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(_toml_value(c) if isinstance(c, bool) else str(c)
                                         for c in self.choices)
        parts = [f"{op} {_num(v)}" for op, v in ((">=", self.ge), (">", self.gt),
                                                  ("<=", self.le), ("<", self.lt)) if v is not None]
        return " and ".join(parts) or "any value"

    def ok(self, v) -> bool:
        if self.choices is not None:
            return v in self.choices
        return ((self.ge is None or v >= self.ge) and (self.gt is None or v > self.gt)
                and (self.le is None or v <= self.le) and (self.lt is None or v < self.lt))


def _num(v: float) -> str:
    return f"{int(v):,}" if float(v).is_integer() and abs(v) >= 10_000 else f"{v:g}"


def rule(default, added: bool = False, **kw):
    """A dataclass field with its rule next to it: `x: float = rule(1.0, gt=0)`.

    `added=True` marks a field added after data was built without it: while it holds its
    default it is left out of the written config (`to_dict`) and of the hash (`data_dict`),
    so every config that predates it keeps its files and its hash. A new option is this one
    line; nothing else in the config has to know it."""
    return field(default=default, metadata={"rule": Rule(**kw), "added": added})


def _drop_added_defaults(d: dict, section) -> None:
    """Take out of `d` (the dict of dataclass `section`) each `added` field at its default."""
    for f in dataclasses.fields(section):
        if f.metadata.get("added") and f.name in d and d[f.name] == f.default:
            del d[f.name]


LOOKS = ("paper", "varied")
LOOK_FACTORS = ("lighting", "surfaces", "finishes", "sensor", "clutter")  # sections of the look
# every kind of light a rig has (appearance/rig.py KINDS draws each, render/lights.py makes it)
LIGHT_KINDS = ("point", "area", "spot", "sun")
_MODES = (None, "paper", "varied")  # a factor's mode; None: scene.look's
UNITS = ("mm", "cm", "m", "inch")
SCALE_POLICIES = ("fit", "shrink", "none")


@dataclass
class CatalogConfig:
    units: str = rule("mm", choices=UNITS)  # applied where a file declares none (STL, OBJ, ...)
    # "fit": scale every model so its bbox diagonal equals target_diagonal_m;
    # "shrink": keep metric size, scale down only models whose diagonal exceeds max_diagonal_m;
    # "none": keep metric size (still rejected above max_diagonal_m).
    scale_policy: str = rule("fit", choices=SCALE_POLICIES)
    target_diagonal_m: float = rule(0.2, gt=0.0, le=10.0)
    max_diagonal_m: float = rule(0.3, gt=0.0, le=10.0)  # every bbox diagonal under 30 cm (the paper)
    face_budget: int = rule(200_000, ge=100, le=20_000_000)  # render meshes above this are decimated
    # volume / hull volume above this -> the hull is the collision shape
    convex_ratio: float = rule(0.85, gt=0.0, le=1.0)
    vhacd_resolution: int = rule(20_000, ge=1_000, le=64_000_000)
    vhacd_depth: int = rule(10, ge=1, le=32)
    vhacd_timeout_s: float = rule(60.0, gt=0.0, le=86_400.0)  # past this the convex hull is used (noted)
    # every file is read in a supervised worker process: past these limits (or on a crash of
    # the reader) that file is rejected with the reason and the others go on
    reader_timeout_s: float = rule(300.0, gt=0.0, le=86_400.0)
    reader_memory_mb: int = rule(8192, ge=256, le=4_194_304)
    # Symmetry from the geometry (catalog/symmetry.py): a rotation is a symmetry when at most
    # `symmetry_outlier_fraction` of the surface moves farther than `symmetry_tolerance` x the
    # diameter from it (0.5%: about half a pixel of a 128 px crop, which shifts the
    # anti-aliased edge pixels it crosses by half their value) and none of it farther than
    # `symmetry_outlier_max_move` x the diameter.
    estimate_symmetry: bool = rule(True, choices=(True, False))
    align_to_symmetry: bool = rule(True, choices=(True, False))  # re-express in the sym frame
    symmetry_tolerance: float = rule(0.005, gt=0.0, lt=0.2)
    symmetry_outlier_fraction: float = rule(0.005, ge=0.0, lt=0.5)
    # ... and no part of it, of any area, moves farther than this x the diameter (about 2
    # crop pixels: a visible feature, a pair of bolt holes, breaks the symmetry)
    symmetry_outlier_max_move: float = rule(0.015, gt=0.0, lt=0.5)
    symmetry_max_order: int = rule(60, ge=2, le=360)
    symmetry_samples: int = rule(2000, ge=100, le=1_000_000)  # surface points moved by each rotation
    # ... and points on the sharp edges (hole rims, sockets, keyways), by length: a feature a
    # crop resolves but too small a share of the area for the surface points to find it
    symmetry_edge_samples: int = rule(2000, ge=0, le=1_000_000)
    symmetry_dense_samples: int = rule(40_000, ge=1000, le=10_000_000)  # points distances are measured to

    RELATIONS: ClassVar = [("target_diagonal_m <= max_diagonal_m",
                            lambda c: c.target_diagonal_m <= c.max_diagonal_m)]


@dataclass
class SceneConfig:
    objects_min: int = rule(3, ge=1, le=MAX_OBJECTS)
    objects_max: int = rule(8, ge=1, le=MAX_OBJECTS)
    spawn_half_extent_m: float = rule(0.3, gt=0.0, le=TABLE_HALF_M)  # initial x, y in U(-h, h)
    spawn_z_min_m: float = rule(0.02, ge=0.0, le=10.0)  # above the object's bounding radius
    spawn_z_max_m: float = rule(0.30, ge=0.0, le=10.0)
    placement_tries: int = rule(50, ge=1, le=10_000)  # per object, before it is dropped from the scene
    # the appearance recipe: "paper" (the recipe's one look) or "varied"; each factor's
    # section ([lighting], [surfaces], [finishes], [sensor], [clutter]) may set its own mode
    look: str = rule("paper", choices=LOOKS)

    RELATIONS: ClassVar = [("objects_min <= objects_max", lambda c: c.objects_min <= c.objects_max),
                           ("spawn_z_min_m <= spawn_z_max_m",
                            lambda c: c.spawn_z_min_m <= c.spawn_z_max_m)]


@dataclass
class PhysicsConfig:
    time_step_s: float = rule(1.0 / 240.0, gt=0.0, le=0.1)
    substeps: int = rule(1, ge=1, le=100)
    density_kg_m3: float = rule(2700.0, gt=0.0, le=100_000.0)
    lateral_friction: float = rule(0.6, ge=0.0, le=10.0)
    rolling_friction: float = rule(0.001, ge=0.0, le=10.0)
    spinning_friction: float = rule(0.001, ge=0.0, le=10.0)
    restitution: float = rule(0.05, ge=0.0, le=1.0)
    linear_damping: float = rule(0.04, ge=0.0, le=10.0)
    angular_damping: float = rule(0.04, ge=0.0, le=10.0)
    rest_linear_speed_m_s: float = rule(5e-3, gt=0.0, le=10.0)
    rest_angular_speed_rad_s: float = rule(5e-2, gt=0.0, le=100.0)
    rest_window_s: float = rule(0.25, gt=0.0, le=600.0)
    time_limit_s: float = rule(4.0, gt=0.0, le=600.0)
    penetration_tolerance_m: float = rule(0.004, ge=0.0, le=0.1)
    max_restarts: int = rule(5, ge=0, le=1000)

    RELATIONS: ClassVar = [("rest_window_s <= time_limit_s",
                            lambda c: c.rest_window_s <= c.time_limit_s)]


@dataclass
class CameraConfig:
    n_oblique: int = rule(15, ge=0, le=1000)
    n_overhead: int = rule(2, ge=0, le=1000)
    radius_mean_m: float = rule(0.75, gt=0.0, le=10.0)  # mu
    height_mean_m: float = rule(0.50, gt=0.0, le=10.0)
    height_std_m: float = rule(0.10, ge=0.0, le=10.0)
    distance_std_m: float = rule(0.10, ge=0.0, le=10.0)
    min_height_m: float = rule(0.10, ge=0.0, le=10.0)  # redraw below this (looking along the table)
    min_distance_m: float = rule(0.05, ge=0.0, le=10.0)  # redraw horizontal distances closer than this
    overhead_xy_m: float = rule(0.05, ge=0.0, le=TABLE_HALF_M)
    hfov_deg: float = rule(55.0, gt=0.0, lt=180.0)  # fx = fy = (W / 2) / tan(hfov / 2)

    RELATIONS: ClassVar = [
        ("n_oblique + n_overhead >= 1 (at least one camera)",
         lambda c: c.n_oblique + c.n_overhead >= 1),
        ("height_mean_m < radius_mean_m (distance is sqrt(mu^2 - h^2))",
         lambda c: c.height_mean_m < c.radius_mean_m)]


@dataclass
class LightConfig:
    xy_range_m: float = rule(1.0, ge=0.0, le=100.0)  # point light x, y in U(-r, r)
    z_min_m: float = rule(0.6, gt=0.0, le=100.0)
    z_max_m: float = rule(1.6, gt=0.0, le=100.0)
    power_min_w: float = rule(60.0, ge=0.0, le=1e6)
    power_max_w: float = rule(300.0, gt=0.0, le=1e6)
    ambient_strength: float = rule(0.15, ge=0.0, le=100.0)  # weak world light so shadows are not black

    RELATIONS: ClassVar = [("z_min_m <= z_max_m", lambda c: c.z_min_m <= c.z_max_m),
                           ("power_min_w <= power_max_w", lambda c: c.power_min_w <= c.power_max_w)]




@dataclass
class LightingConfig:
    """[lighting]: a rig of mixed lights and a gradient world instead of the paper's one point
    light and plain world (scenegen/appearance/look.py says where the ranges come from)."""

    mode: str | None = rule(None, choices=_MODES)
    lights_min: int = rule(1, ge=1, le=16)
    lights_max: int = rule(4, ge=1, le=16)
    temperature_min_k: float = rule(2700.0, ge=1700.0, le=25000.0)
    temperature_max_k: float = rule(6500.0, ge=1700.0, le=25000.0)
    exposure_ev: float = rule(1.0, ge=0.0, le=10.0)  # total power x 2^U(-ev, ev)
    softness_max_m: float = rule(0.15, gt=0.01, le=2.0)  # point and spot radius (shadow softness)
    world_strength_min: float = rule(0.05, ge=0.0, le=100.0)
    world_strength_max: float = rule(0.8, ge=0.0, le=100.0)
    # each light aims at a point of the table within +-target_range_m of its centre
    target_range_m: float = rule(0.2, ge=0.0, le=0.5, added=True)
    softness_min_m: float = rule(0.01, gt=0.0, le=2.0, added=True)  # point and spot radius
    area_size_min_m: float = rule(0.3, gt=0.0, le=10.0, added=True)  # 600 mm LED panel ...
    area_size_max_m: float = rule(1.2, gt=0.0, le=10.0, added=True)  # ... to 1.2 m troffer
    spot_cone_min_deg: float = rule(30.0, gt=0.0, le=180.0, added=True)  # track lights
    spot_cone_max_deg: float = rule(70.0, gt=0.0, le=180.0, added=True)
    sun_angle_min_deg: float = rule(0.5, gt=0.0, le=90.0, added=True)  # a clear sun ...
    sun_angle_max_deg: float = rule(10.0, gt=0.0, le=90.0, added=True)  # ... to a hazy one
    world_temperature_min_k: float = rule(5000.0, ge=1700.0, le=25000.0, added=True)  # overcast
    world_temperature_max_k: float = rule(9000.0, ge=1700.0, le=25000.0, added=True)  # blue sky
    world_elevation_min_deg: float = rule(10.0, ge=-90.0, le=90.0, added=True)  # bright side
    world_elevation_max_deg: float = rule(90.0, ge=-90.0, le=90.0, added=True)
    world_ground_min: float = rule(0.1, ge=0.0, le=1.0, added=True)  # ground / sky colour
    world_ground_max: float = rule(0.5, ge=0.0, le=1.0, added=True)
    # the kinds a light is drawn from, comma-separated (appearance/rig.py KINDS has each
    # kind's draw and render/lights.py its Blender object): a kind added there is drawn only
    # where a config names it, so every existing config keeps its hash and its data
    kinds: str = rule(",".join(LIGHT_KINDS), added=True)

    RELATIONS: ClassVar = [
        (f"every one of kinds is a light kind ({', '.join(LIGHT_KINDS)}) and none twice",
         lambda c: bool(c.kinds.split(",")) and set(c.kinds.split(",")) <= set(LIGHT_KINDS)
         and len(set(c.kinds.split(","))) == len(c.kinds.split(","))),
        ("lights_min <= lights_max", lambda c: c.lights_min <= c.lights_max),
        ("softness_min_m <= softness_max_m", lambda c: c.softness_min_m <= c.softness_max_m),
        ("area_size_min_m <= area_size_max_m", lambda c: c.area_size_min_m <= c.area_size_max_m),
        ("spot_cone_min_deg <= spot_cone_max_deg",
         lambda c: c.spot_cone_min_deg <= c.spot_cone_max_deg),
        ("sun_angle_min_deg <= sun_angle_max_deg",
         lambda c: c.sun_angle_min_deg <= c.sun_angle_max_deg),
        ("world_temperature_min_k <= world_temperature_max_k",
         lambda c: c.world_temperature_min_k <= c.world_temperature_max_k),
        ("world_elevation_min_deg <= world_elevation_max_deg",
         lambda c: c.world_elevation_min_deg <= c.world_elevation_max_deg),
        ("world_ground_min <= world_ground_max", lambda c: c.world_ground_min <= c.world_ground_max),
        ("temperature_min_k <= temperature_max_k",
         lambda c: c.temperature_min_k <= c.temperature_max_k),
        ("world_strength_min <= world_strength_max",
         lambda c: c.world_strength_min <= c.world_strength_max)]


@dataclass
class SurfacesConfig:
    """[surfaces]: steel, mats, board, concrete, bins, felt under the parts, besides wood."""

    mode: str | None = rule(None, choices=_MODES)
    wood_fraction: float = rule(0.3, ge=0.0, le=1.0)  # varied: scenes that keep the paper's wood
    wear_max: float = rule(0.5, ge=0.0, le=1.0)  # dirt and scuffs, U(0, wear_max) per scene
    wear_size_min_m: float = rule(0.03, gt=0.0, le=1.0, added=True)  # its patches
    wear_size_max_m: float = rule(0.15, gt=0.0, le=1.0, added=True)

    RELATIONS: ClassVar = [("wear_size_min_m <= wear_size_max_m",
                            lambda c: c.wear_size_min_m <= c.wear_size_max_m)]


@dataclass
class FinishesConfig:
    """[finishes]: the finishes hardware ships in (materials/finishes.json) on the parts."""

    mode: str | None = rule(None, choices=_MODES)
    library_fraction: float = rule(0.3, ge=0.0, le=1.0)  # varied: objects keeping the paper's draw
    grime_fraction: float = rule(0.3, ge=0.0, le=1.0)  # parts with grime and fingerprints
    grime_max: float = rule(0.5, ge=0.0, le=1.0)  # their grime, U(0, grime_max)
    grime_size_min_m: float = rule(0.004, gt=0.0, le=0.1, added=True)  # smudges: a fingertip
    grime_size_max_m: float = rule(0.015, gt=0.0, le=0.1, added=True)

    RELATIONS: ClassVar = [("grime_size_min_m <= grime_size_max_m",
                            lambda c: c.grime_size_min_m <= c.grime_size_max_m)]


@dataclass
class ClutterConfig:
    """[clutter]: distractors, simple shapes that are no target (never cropped, not in
    models_info.json), settled with the parts, occluding them and casting shadows."""

    mode: str | None = rule(None, choices=_MODES)
    count_min: int = rule(1, ge=0, le=32)
    count_max: int = rule(4, ge=0, le=32)
    size_min_m: float = rule(0.02, gt=0.0, le=0.3)
    size_max_m: float = rule(0.08, gt=0.0, le=0.3)

    RELATIONS: ClassVar = [("count_min <= count_max", lambda c: c.count_min <= c.count_max),
                           ("size_min_m <= size_max_m", lambda c: c.size_min_m <= c.size_max_m)]


@dataclass
class SensorConfig:
    """[sensor]: depth of field, exposure and white-balance error, noise and JPEG on the crops'
    RGB (depth and masks are labels and stay exact)."""

    mode: str | None = rule(None, choices=_MODES)
    fstop_min: float = rule(2.8, ge=0.5, le=64.0)
    fstop_max: float = rule(16.0, ge=0.5, le=64.0)
    sensor_width_mm: float = rule(8.45, gt=0.0, le=100.0)  # 2/3": 2448 px x 3.45 um (IMX250)
    exposure_error_ev: float = rule(0.5, ge=0.0, le=5.0)
    white_balance_error: float = rule(0.05, ge=0.0, le=1.0)  # sigma of log R and B gains
    full_well_min_e: float = rule(2000.0, ge=1.0, le=1e7)  # shot noise: variance x / full well
    full_well_max_e: float = rule(20000.0, ge=1.0, le=1e7)
    read_noise_max: float = rule(0.005, ge=0.0, le=0.5)  # of full scale
    jpeg_fraction: float = rule(0.5, ge=0.0, le=1.0)
    jpeg_quality_min: int = rule(60, ge=1, le=100)
    jpeg_quality_max: int = rule(95, ge=1, le=100)

    RELATIONS: ClassVar = [
        ("fstop_min <= fstop_max", lambda c: c.fstop_min <= c.fstop_max),
        ("full_well_min_e <= full_well_max_e", lambda c: c.full_well_min_e <= c.full_well_max_e),
        ("jpeg_quality_min <= jpeg_quality_max",
         lambda c: c.jpeg_quality_min <= c.jpeg_quality_max)]


DEVICES = ("CPU", "CUDA", "OPTIX", "HIP", "METAL", "ONEAPI")


@dataclass
class RenderPreset:
    """Every render setting, declared once here with what it accepts. A preset (PRESETS) is a
    set of values for them; [render] in a config overrides any of them by name (RenderConfig,
    made from this class: a new setting is one line here)."""

    width: int = rule(640, ge=8, le=16384)
    height: int = rule(480, ge=8, le=16384)
    spp: int = rule(32, ge=1, le=65536)  # Cycles samples per pixel
    adaptive_threshold: float = rule(0.05, ge=0.0, lt=1.0)  # 0 disables adaptive sampling
    denoise: bool = rule(True, choices=(True, False))
    max_bounces: int = rule(3, ge=0, le=1024)
    threads: int = rule(0, ge=0, le=4096)  # 0: Blender's automatic choice
    # shading normals split where faces meet at more than this (hard CAD edges stay sharp,
    # curved surfaces stay smooth)
    crease_angle_deg: float = rule(30.0, ge=0.0, le=180.0)
    # "crops": Cycles renders only the pixels crops use (a border around the union of the
    # frame's crop windows, plus region_margin_px for the denoiser); camera 0 of each scene
    # stays whole (the scene thumbnail). "frame": every pixel. "crop_cameras": every crop
    # rendered by its own camera at crops.size x crops.size through crop_K (ids and depth of
    # each frame first, 1 sample, to choose the crops; the thumbnail at half size, 8 spp).
    # With output.frames every mode renders whole frames and cuts crops from them.
    region: str = rule("crops", choices=("frame", "crops", "crop_cameras"))
    region_margin_px: int = rule(16, ge=0, le=1024)
    # windows are joined when that saves more than this many pixels
    region_merge_px: int = rule(4096, ge=0, le=16384 * 16384)
    persistent_data: bool = rule(True, choices=(True, False))  # keep BVH, shaders per scene
    # OIDN prefilter of the albedo and normal guides
    denoise_prefilter: str = rule("ACCURATE", choices=("NONE", "FAST", "ACCURATE"))
    denoise_passes: str = rule("RGB_ALBEDO_NORMAL", choices=("RGB", "RGB_ALBEDO",
                                                             "RGB_ALBEDO_NORMAL"))
    denoise_quality: str = rule("HIGH", choices=("HIGH", "BALANCED", "FAST"))
    device: str = rule("CPU", choices=DEVICES)  # a device Cycles does not find is an error
    light_tree: bool = rule(False, choices=(True, False))  # helps many lights; the paper has one
    # crop_cameras only: each crop's RGB rendered at round(f x S) and reduced by area to S x S
    # (its mask and depth from a 1-sample ids render at S: exact as at f = 1); 1: off
    crop_supersample: float = rule(1.0, ge=1.0, le=4.0, added=True)


PRESETS: dict[str, RenderPreset] = {
    "preview": RenderPreset(width=320, height=240, spp=8, adaptive_threshold=0.0,
                            denoise=False, max_bounces=2, threads=1, region="frame",
                            light_tree=True),
    # RenderPreset's own defaults, tuned against baseline with benchmarks/throughput.py
    # (docs/PERFORMANCE.md): render only the crop windows, no light tree (one light), 3
    # bounces; 32 spp, adaptive sampling kept (at 32 spp it stops no pixel early here:
    # measured byte-identical at 0.01 and 0.05)
    "default": RenderPreset(),
    "final": RenderPreset(width=640, height=480, spp=128, adaptive_threshold=0.01,
                          denoise=True, max_bounces=8, region="frame", light_tree=True),
    # the recipe other tools use (BlenderProc-style): what `default` is measured against
    "baseline": RenderPreset(width=640, height=480, spp=50, adaptive_threshold=0.01,
                             denoise=True, max_bounces=3, persistent_data=False,
                             region="frame", light_tree=True),
    # cheap crops for learning (the recipe benchmark's train and test sets): every crop by
    # its own camera at crops.size, 2 samples, one bounce, no denoiser; the frames that
    # choose the crops at 160 x 120. Measured on 2 cores at crops.size 64: 0.06 core-s a
    # crop against preview's 0.62 (benchmarks/bench_learn_crops.py)
    "learn": RenderPreset(width=160, height=120, spp=2, adaptive_threshold=0.0, denoise=False,
                          max_bounces=1, threads=1, region="crop_cameras", light_tree=False),
}


def _resolved(self) -> RenderPreset:
    """The preset's values with every override that is not None applied."""
    if self.preset not in PRESETS:
        raise ConfigError(f"render.preset: unknown preset {self.preset!r}; "
                          f"choose one of {', '.join(PRESETS)}")
    base = dataclasses.asdict(PRESETS[self.preset])
    for key in base:
        value = getattr(self, key)
        if value is not None:
            base[key] = value
    return RenderPreset(**base)


# [render]: the preset's name, then every RenderPreset field as an optional override (None
# keeps the preset's value), with the same rule.
RenderConfig = dataclasses.make_dataclass(
    "RenderConfig",
    [("preset", "str", rule("default", choices=tuple(PRESETS)))]
    + [(f.name, f"{f.type} | None", field(default=None, metadata=f.metadata))
       for f in dataclasses.fields(RenderPreset)],
    namespace={"RELATIONS": [
        ("crop_supersample = 1 unless region = crop_cameras (only crop cameras are supersampled)",
         lambda c: c.preset not in PRESETS or c.resolved().crop_supersample == 1.0
         or c.resolved().region == "crop_cameras")],
        "resolved": _resolved,
               "__doc__": "[render]: a preset and per-field overrides of it."})


@dataclass
class CropConfig:
    size: int = rule(128, ge=8, le=4096)
    context_margin: float = rule(0.2, ge=0.0, le=5.0)  # side = longest bbox side * (1 + m)
    min_visib_fract: float = rule(0.1, ge=0.0, le=1.0)
    min_px_visib: int = rule(30, ge=0, le=16384 * 16384)
    depth_scale_mm: float = rule(0.1, ge=0.05, le=100.0)  # stored uint16 * scale = depth in mm (BOP)

    RELATIONS: ClassVar = []


@dataclass
class LabelConfig:
    equal_tolerance_deg: float = rule(1.0, ge=0.0, le=90.0)  # views this near the min: equal
    depth_view_size: int = rule(128, ge=8, le=2048)

    RELATIONS: ClassVar = []


@dataclass
class DatasetConfig:
    seed: int = rule(0, ge=0, le=2**63 - 1)  # stored as int64
    scenes: int = rule(5000, ge=1, le=MAX_SHARDS * 1000)
    shard_size: int = rule(50, ge=1, le=100_000)
    # a shard running longer than this is stopped and recorded as failed; 0: generous auto
    # limit (10 min + 30 s per frame, about 3x the default preset's frame time)
    shard_timeout_s: float = rule(0.0, ge=0.0, le=30 * 86_400.0)

    RELATIONS: ClassVar = [(f"scenes / shard_size <= {MAX_SHARDS:,} shards in one plan (a larger "
                            f"shard_size, or several datasets)",
                            lambda c: -(-c.scenes // c.shard_size) <= MAX_SHARDS)]


@dataclass
class OutputConfig:
    # keep every camera's whole frame (RGB, depth, instance ids) in OUT/frames/, for
    # `scenegen export bop`; renders whole frames (render windows off)
    frames: bool = rule(False, choices=(True, False))
    # how crop images are stored: "sga1" (raw arrays, fastest to read; store/images.py) or
    # "png" (PNG in the Hugging Face `datasets` Image layout: any Parquet tool shows them)
    images: str = rule("sga1", choices=("sga1", "png"), added=True)
    # per-crop maps of the model-frame XYZ and normal of every visible pixel (the xyz and
    # normals columns, ray cast on the mesh: crops/coords.py), what GDR-Net and ZebraPose train on
    object_coords: bool = rule(False, choices=(True, False), added=True)

    RELATIONS: ClassVar = []


# Fields that do not change the data, by section: how many scenes, how long a shard or a
# file reader may take and how much memory a reader may use (a file past them is rejected,
# never read differently), and the threads Cycles renders on (pixels are identical).
_NOT_HASHED = {"dataset": ("scenes", "shard_timeout_s"),
               "catalog": ("reader_timeout_s", "reader_memory_mb"),
               "render": ("threads",)}
# bumped when what the hash covers changes, or when the code makes other data from some
# configs; hashes of another version are compared by config (Config.data_since).
HASH_VERSION = 5
# version: (the look factors it changed the data of when varied, None: every config; why)
DATA_CHANGES: dict[int, tuple[tuple[str, ...] | None, str]] = {
    3: (None, "its physics settle scenes into other poses (PyBullet's "
              "deterministicOverlappingPairs, scenegen/bullet.py)"),
    4: (("sensor", "surfaces", "finishes"),
        "its varied camera, surfaces and finishes render other pixels (the camera on whole "
        "frames with auto-exposure, wear on surfaces, grime on parts)"),
    5: (None, "its whole (amodal) silhouettes are sampled at pixel centres, exactly as the "
              "instance pass (they were about 1.5 % too large): px_count_all, visib_fract, "
              "bbox_obj, BOP's mask/ and which objects pass crops.min_visib_fract change"),
}


@dataclass
class Config:
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    catalog: CatalogConfig = field(default_factory=CatalogConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    cameras: CameraConfig = field(default_factory=CameraConfig)
    light: LightConfig = field(default_factory=LightConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    crops: CropConfig = field(default_factory=CropConfig)
    labels: LabelConfig = field(default_factory=LabelConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    surfaces: SurfacesConfig = field(default_factory=SurfacesConfig)
    finishes: FinishesConfig = field(default_factory=FinishesConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    clutter: ClutterConfig = field(default_factory=ClutterConfig)

    def __post_init__(self):
        self._sources: dict[str, str] = {}  # field -> where its value came from (not data)

    def to_dict(self) -> dict[str, Any]:
        """Every field, except the look's while they hold their defaults (`scene.look` =
        "paper", a factor section untouched): a paper-look config is written as it was
        before the look existed, so its files are byte-identical; `from_dict` fills them in."""
        d = dataclasses.asdict(self)
        if d["scene"]["look"] == "paper":
            del d["scene"]["look"]
        for factor in LOOK_FACTORS:
            if d[factor] == dataclasses.asdict(type(getattr(self, factor))()):
                del d[factor]
        for sf in dataclasses.fields(self):
            if sf.name in d:
                _drop_added_defaults(d[sf.name], getattr(self, sf.name))
        return d

    def data_dict(self) -> dict[str, Any]:
        """What makes the data, normalised: [render] as the values the preset resolves to
        (an explicit default equals the default; two presets with the same values are the
        same data), without the fields of _NOT_HASHED. The look: `scene.look` is replaced
        by each factor's resolved mode, and a factor in "paper" mode is left out whole (it
        draws nothing: the paper look hashes as it did before the factors existed)."""
        d = dataclasses.asdict(self)
        d["render"] = dataclasses.asdict(self.render.resolved())
        for section, names in _NOT_HASHED.items():
            d[section] = {k: v for k, v in d[section].items() if k not in names}
        d["scene"].pop("look")
        for sf in dataclasses.fields(self):  # added fields at their defaults hash as before
            _drop_added_defaults(d[sf.name], self.render.resolved() if sf.name == "render"
                                 else getattr(self, sf.name))
        for factor in LOOK_FACTORS:
            section = d.pop(factor)
            mode = self.factor_mode(factor)
            if mode != "paper":
                d[factor] = {**section, "mode": mode}
        return d

    def factor_mode(self, factor: str) -> str:
        """"paper" or "varied": a look factor's own mode, else scene.look's."""
        mode = getattr(self, factor).mode
        return mode if mode is not None else self.scene.look

    def data_since(self) -> tuple[int, str]:
        """(the oldest hash version whose shards this code builds identically from this
        config, what changed at that version)."""
        for version in sorted(DATA_CHANGES, reverse=True):
            factors, why = DATA_CHANGES[version]
            if factors is None or any(self.factor_mode(f) == "varied" for f in factors):
                return version, why
        return 1, ""

    def data_changes(self, after: int) -> list[tuple[int, str]]:
        """(version, what changed) of every hash version after `after` whose code makes other
        data from this config, oldest first."""
        return [(v, why) for v, (factors, why) in sorted(DATA_CHANGES.items())
                if v > after and (factors is None
                                  or any(self.factor_mode(f) == "varied" for f in factors))]

    def hash(self) -> str:
        """A short id of exactly what changes the data (`data_dict`): two configs with the
        same hash make the same scenes, pixels and labels."""
        blob = json.dumps({"v": HASH_VERSION, **self.data_dict()}, sort_keys=True,
                          separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def to_toml(self) -> str:
        """Every field with its value and, as a comment, what it accepts."""
        lines = [f"# scenegen config, hash {self.hash()}"]
        for sf in dataclasses.fields(self):
            section = getattr(self, sf.name)
            lines.append(f"\n[{sf.name}]")
            for f in dataclasses.fields(section):
                value = getattr(section, f.name)
                allowed = f.metadata["rule"].allowed() if "rule" in f.metadata else ""
                if value is None:
                    lines.append(f"# {f.name} = (preset value)  # {allowed}")
                else:
                    lines.append(f"{f.name} = {_toml_value(value)}  # {allowed}")
            for desc, _ in type(section).RELATIONS:
                lines.append(f"# and: {desc}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "config") -> Config:
        cfg = cls()
        for section, values in data.items():
            if not hasattr(cfg, section) or not isinstance(values, dict):
                raise ConfigError(f"{source}: unknown section [{section}]; sections are "
                                  f"{', '.join(f.name for f in dataclasses.fields(cls))}")
            for key, value in values.items():
                cfg.set(f"{section}.{key}", value, source=source)
        cfg.validate()
        return cfg

    @classmethod
    def load(cls, path: str | Path) -> Config:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"{path}: no such config file") from None
        except IsADirectoryError:
            raise ConfigError(f"{path}: is a folder, not a config file") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not a text file (a config is TOML; see "
                              f"`scenegen build --print-config`)") from None
        return cls.from_dict(data, source=str(path))

    def set(self, dotted: str, value: Any, source: str = "override") -> None:
        """Set one field, `section.field`, converting strings to the field's type and
        checking its rule; relations between fields are checked by `validate`."""
        section_name, _, key = dotted.partition(".")
        section = getattr(self, section_name, None)
        if section is None or not dataclasses.is_dataclass(section) or not key:
            raise ConfigError(f"{source}: {dotted!r} is not a config field (use section.field)")
        fields = {f.name: f for f in dataclasses.fields(section)}
        if key not in fields:
            raise ConfigError(f"{source}: [{section_name}] has no field {key!r}; fields are "
                              f"{', '.join(fields)}")
        v = _coerce(value, fields[key].type, f"{dotted} ({source})")
        _check(fields[key], v, dotted, source)
        setattr(section, key, v)
        self._sources[dotted] = source

    def apply_overrides(self, overrides: list[str]) -> None:
        for item in overrides:
            if "=" not in item:
                raise ConfigError(f"--set {item!r}: expected section.field=value")
            key, value = item.split("=", 1)
            self.set(key.strip(), value.strip(), source=f"--set {item}")
        self.validate()

    def validate(self) -> Config:
        """Check every field's type and rule and every relation between fields."""
        for sf in dataclasses.fields(self):
            section = getattr(self, sf.name)
            for f in dataclasses.fields(section):
                dotted = f"{sf.name}.{f.name}"
                where = self._sources.get(dotted, "set in code")
                value = getattr(section, f.name)
                _coerce(value, f.type, f"{dotted} ({where})")  # raises on a wrong type
                _check(f, value, dotted, where)
            for desc, holds in type(section).RELATIONS:
                if not holds(section):
                    names = [f.name for f in dataclasses.fields(section) if f.name in desc]
                    got = ", ".join(f"{n} = {getattr(section, n)!r} "
                                    f"({self._sources.get(f'{sf.name}.{n}', 'default')})"
                                    for n in names)
                    raise ConfigError(f"[{sf.name}] needs {desc}; got {got}")
        self._check_depth_range()
        return self

    def _check_depth_range(self) -> None:
        """The farthest depth a camera of this rig can see fits the 16-bit depth cells
        (65535 steps of crops.depth_scale_mm), else ConfigError naming both values and
        the fix: a depth past the range would be stored clipped."""
        far, cam = farthest_depth_m(self)
        most = 65535 * self.crops.depth_scale_mm / 1000.0
        if far > most:
            src = self._sources
            need = math.ceil(far * 1000.0 / 65535 * 100) / 100
            raise ConfigError(
                f"cameras.radius_mean_m = {self.cameras.radius_mean_m} "
                f"({src.get('cameras.radius_mean_m', 'default')}) and crops.depth_scale_mm = "
                f"{self.crops.depth_scale_mm} ({src.get('crops.depth_scale_mm', 'default')}): "
                f"depths up to {far:.2f} m can be seen (cameras out to {cam:.2f} m at 4 standard "
                f"deviations, then the table and a model), past the {most:.4f} m that 16-bit "
                f"depth holds at {self.crops.depth_scale_mm} mm a step; set "
                f"crops.depth_scale_mm={need} or more (or bring the cameras closer)")


@dataclass(frozen=True)
class RunOptions:
    """How this run goes, not what it makes: none of it is in the config or its hash. Built
    once where a run starts (the CLI, a pool worker) and carried whole down to the renderer.

    `threads`: Cycles threads for this process (a scheduler's CPUs per task); None keeps the
    preset's. `passes_dir`: keep every render's pass EXR there (`--keep-frames`, debugging).
    `progress_bars`: draw progress bars on the terminal. `on_scene`: called after each scene
    of a shard with {"samples": crop rows, "failed": 0 or 1} (what feeds the local pool's bar).
    `gpus`: the devices of render.device's GPU backend this process renders on, by Cycles'
    index (render/devices.py); None: every one it lists. `gpus_from`: where they were given
    (the flag or the environment variable an error names). `accept_environment`: build
    shards in another environment than the plan's (`--accept-environment`).
    """

    threads: int | None = None
    passes_dir: Path | None = None
    progress_bars: bool = True
    on_scene: Callable[[dict], None] | None = None
    gpus: tuple[int, ...] | None = None
    gpus_from: str = "--gpus"
    # build shards in another environment (package versions, CPU kernels) than the plan's:
    # their pixels may differ (environment.py); each shard records the one it was built in
    accept_environment: bool = False

    def preset(self, preset: RenderPreset) -> RenderPreset:
        """`preset` with this run's threads (a copy; the config's preset is left alone)."""
        return dataclasses.replace(preset, threads=int(self.threads)) if self.threads else preset


def _check(f: dataclasses.Field, value: Any, dotted: str, source: str) -> None:
    r = f.metadata.get("rule")
    if r is None or value is None:
        return
    if not r.ok(value):
        raise ConfigError(f"{dotted} = {value!r} ({source}): must be {r.allowed()}")


_ARTICLE = {"bool": "a", "int": "an", "float": "a", "str": "a"}


def _coerce(value: Any, type_name: Any, where: str) -> Any:
    """`value` as the field's type (int, float, bool, str, optionally None), strings parsed."""
    text = str(type_name)
    base = next(t for t in ("bool", "int", "float", "str") if t in text)
    optional = "None" in text
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{where}: a value is required ({base})")
    if isinstance(value, str):
        low = value.strip().lower()
        if optional and low in ("none", "null", ""):
            return None
        try:
            if base == "bool":
                if low in ("true", "1", "yes", "on"):
                    return True
                if low in ("false", "0", "no", "off"):
                    return False
                raise ValueError
            if base == "int":
                return int(low)
            if base == "float":
                v = float(low)
                if not math.isfinite(v):
                    raise ValueError
                return v
        except ValueError:
            raise ConfigError(f"{where}: {value!r} is not {_ARTICLE[base]} {base}") from None
        return value
    ok = {"bool": isinstance(value, bool),
          "int": isinstance(value, int) and not isinstance(value, bool),
          "float": isinstance(value, (int, float)) and not isinstance(value, bool),
          "str": isinstance(value, str)}[base]
    if not ok and base == "int" and isinstance(value, float) and value.is_integer():
        return int(value)
    if not ok:
        raise ConfigError(f"{where}: {value!r} is not {_ARTICLE[base]} {base}")
    if base == "float":
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {value!r} is not a finite number")
        return float(value)
    return value


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, (int,)):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def farthest_depth_m(cfg: Config) -> tuple[float, float]:
    """(the farthest z-depth a camera of cfg's rig can see, the farthest camera from the
    table's centre), bounded: an oblique camera at 4 standard deviations of height and
    distance (a draw past that is under 1 in 30,000), an overhead camera at radius_mean_m,
    then the table's half diagonal and a model's largest diagonal (catalog.max_diagonal_m).
    Everything the renderer sees lies on the table."""
    c = cfg.cameras
    h = c.height_mean_m + 4 * c.height_std_m
    rho = math.sqrt(max(c.radius_mean_m ** 2 - c.height_mean_m ** 2, 0.0)) + 4 * c.distance_std_m
    cam = max(math.hypot(h, rho), c.radius_mean_m)
    return cam + math.sqrt(2.0) * TABLE_HALF_M + cfg.catalog.max_diagonal_m, cam
