"""The config's sections: one dataclass each, the paper's recipe values as their defaults, every
field with its rule (rules.py), every relation between fields with its words."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .rules import rule

# Limits the simulator and storage are built for: a scene's objects settle together (contact
# pairs grow with their square); a plan's shards are files in two folders and entries of
# plan.json and manifest.json, read whole by status and finalize.
MAX_OBJECTS = 100
MAX_SHARDS = 100_000

# The table: a 1 m x 1 m slab whose top face is z = 0. Physics and renderer share it.
TABLE_HALF_M = 0.5
TABLE_THICKNESS_M = 0.05


LOOKS = ("paper", "varied")
LOOK_FACTORS = ("lighting", "surfaces", "finishes", "sensor", "clutter")  # sections of the look
# every kind of light a rig has (appearance/rig.py KINDS draws each, render/lights.py makes it)
LIGHT_KINDS = ("point", "area", "spot", "sun")  # the registry (appearance/rig.py KINDS)
# lighting.kinds' default, in the hash's terms: the four kinds of hash version 5, written out (not
# derived from LIGHT_KINDS, which grows; a test holds it)
DEFAULT_LIGHT_KINDS = "point,area,spot,sun"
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
    # kind's draw and render/lights.py its Blender object). Its default is frozen
    # (DEFAULT_LIGHT_KINDS), never the registry: a kind added there is drawn only where a
    # config names it, so every existing config keeps its hash and its data
    kinds: str = rule(DEFAULT_LIGHT_KINDS, added=True, items=LIGHT_KINDS)

    RELATIONS: ClassVar = [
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
