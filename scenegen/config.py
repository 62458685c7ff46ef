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
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ConfigError

# The table: a 1 m x 1 m slab whose top face is z = 0. Physics and renderer share it.
TABLE_HALF_M = 0.5
TABLE_THICKNESS_M = 0.05


@dataclass
class CatalogConfig:
    units: str = "mm"  # applied where a file declares none (STL, OBJ, PLY, OFF)
    # "fit": scale every model so its bbox diagonal equals target_diagonal_m;
    # "shrink": keep metric size, scale down only models whose diagonal exceeds max_diagonal_m;
    # "none": keep metric size (still rejected above max_diagonal_m).
    scale_policy: str = "fit"
    target_diagonal_m: float = 0.2
    max_diagonal_m: float = 0.3  # SPEC: every bbox diagonal under 30 cm
    face_budget: int = 200_000  # render meshes above this are decimated
    convex_ratio: float = 0.85  # volume / hull volume above this -> the hull is the collision shape
    vhacd_resolution: int = 20_000
    vhacd_depth: int = 10
    vhacd_timeout_s: float = 60.0  # past this the convex hull is used (and the record says so)
    # Symmetry from the geometry (catalog/symmetry.py): a rotation is a symmetry when at most
    # `symmetry_outlier_fraction` of the surface moves farther than `symmetry_tolerance` x the
    # diameter from it (0.5%: about half a pixel of a 128 px crop, which shifts the
    # anti-aliased edge pixels it crosses by half their value).
    estimate_symmetry: bool = True
    align_to_symmetry: bool = True  # re-express models in their symmetry frame
    symmetry_tolerance: float = 0.005
    symmetry_outlier_fraction: float = 0.01
    symmetry_max_order: int = 60
    symmetry_samples: int = 2000  # surface points moved by each candidate rotation
    symmetry_dense_samples: int = 40_000  # surface points the distances are measured to


@dataclass
class SceneConfig:
    objects_min: int = 3
    objects_max: int = 8
    spawn_half_extent_m: float = 0.3  # initial x, y in U(-h, h)
    spawn_z_min_m: float = 0.02  # above the object's bounding radius
    spawn_z_max_m: float = 0.30
    placement_tries: int = 50  # per object, before it is dropped from the scene


@dataclass
class PhysicsConfig:
    time_step_s: float = 1.0 / 240.0
    substeps: int = 1
    density_kg_m3: float = 2700.0
    lateral_friction: float = 0.6
    rolling_friction: float = 0.001
    spinning_friction: float = 0.001
    restitution: float = 0.05
    linear_damping: float = 0.04
    angular_damping: float = 0.04
    rest_linear_speed_m_s: float = 5e-3
    rest_angular_speed_rad_s: float = 5e-2
    rest_window_s: float = 0.25
    time_limit_s: float = 4.0
    penetration_tolerance_m: float = 0.004
    max_restarts: int = 5


@dataclass
class CameraConfig:
    n_oblique: int = 15
    n_overhead: int = 2
    radius_mean_m: float = 0.75  # mu
    height_mean_m: float = 0.50
    height_std_m: float = 0.10
    distance_std_m: float = 0.10
    min_height_m: float = 0.10  # redraw below this (would look along or under the table)
    min_distance_m: float = 0.05  # redraw horizontal distances closer than this
    overhead_xy_m: float = 0.05
    hfov_deg: float = 55.0  # horizontal field of view; fx = fy = (W / 2) / tan(hfov / 2)


@dataclass
class LightConfig:
    xy_range_m: float = 1.0  # point light x, y in U(-r, r)
    z_min_m: float = 0.6
    z_max_m: float = 1.6
    power_min_w: float = 60.0
    power_max_w: float = 300.0
    ambient_strength: float = 0.15  # weak uniform world light so shadows are not black


@dataclass
class RenderPreset:
    width: int
    height: int
    spp: int  # Cycles samples per pixel
    adaptive_threshold: float  # 0 disables adaptive sampling
    denoise: bool
    max_bounces: int
    threads: int = 0  # 0: Blender's automatic choice


PRESETS: dict[str, RenderPreset] = {
    "preview": RenderPreset(width=320, height=240, spp=8, adaptive_threshold=0.0,
                            denoise=False, max_bounces=2, threads=1),
    "default": RenderPreset(width=640, height=480, spp=32, adaptive_threshold=0.05,
                            denoise=True, max_bounces=4),
    "final": RenderPreset(width=640, height=480, spp=128, adaptive_threshold=0.01,
                          denoise=True, max_bounces=8),
}


@dataclass
class RenderConfig:
    preset: str = "default"
    # Per-field overrides of the preset; None keeps the preset's value.
    width: int | None = None
    height: int | None = None
    spp: int | None = None
    adaptive_threshold: float | None = None
    denoise: bool | None = None
    max_bounces: int | None = None
    threads: int | None = None

    def resolved(self) -> RenderPreset:
        if self.preset not in PRESETS:
            raise ConfigError(f"render.preset: unknown preset {self.preset!r}; "
                              f"choose one of {', '.join(PRESETS)}")
        base = dataclasses.asdict(PRESETS[self.preset])
        for key in base:
            value = getattr(self, key)
            if value is not None:
                base[key] = value
        return RenderPreset(**base)


@dataclass
class CropConfig:
    size: int = 128
    context_margin: float = 0.2  # square side = longest bbox side * (1 + margin)
    min_visib_fract: float = 0.1
    min_px_visib: int = 30
    depth_scale_mm: float = 0.1  # stored uint16 * scale = depth in mm (BOP convention)


@dataclass
class LabelConfig:
    equal_tolerance_deg: float = 1.0  # views within this of the minimum d_rot are "equally right"
    depth_view_size: int = 128


@dataclass
class DatasetConfig:
    seed: int = 0
    scenes: int = 5000
    shard_size: int = 50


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

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def hash(self) -> str:
        """A short id of everything that changes the data (the scene count does not)."""
        d = self.to_dict()
        d["dataset"] = {k: v for k, v in d["dataset"].items() if k != "scenes"}
        blob = json.dumps(d, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def to_toml(self) -> str:
        lines = [f"# scenegen config, hash {self.hash()}"]
        for section, values in self.to_dict().items():
            lines.append(f"\n[{section}]")
            for key, value in values.items():
                if value is None:
                    lines.append(f"# {key} = (preset value)")
                else:
                    lines.append(f"{key} = {_toml_value(value)}")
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
        return cfg

    @classmethod
    def load(cls, path: str | Path) -> Config:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"{path}: no such config file") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        return cls.from_dict(data, source=str(path))

    def set(self, dotted: str, value: Any, source: str = "override") -> None:
        """Set one field, `section.field`, converting strings to the field's type."""
        section_name, _, key = dotted.partition(".")
        section = getattr(self, section_name, None)
        if section is None or not dataclasses.is_dataclass(section) or not key:
            raise ConfigError(f"{source}: {dotted!r} is not a config field (use section.field)")
        fields = {f.name: f for f in dataclasses.fields(section)}
        if key not in fields:
            raise ConfigError(f"{source}: [{section_name}] has no field {key!r}; fields are "
                              f"{', '.join(fields)}")
        current = getattr(section, key)
        setattr(section, key, _coerce(value, fields[key].type, current, f"{source}: {dotted}"))

    def apply_overrides(self, overrides: list[str]) -> None:
        for item in overrides:
            if "=" not in item:
                raise ConfigError(f"--set {item!r}: expected section.field=value")
            key, value = item.split("=", 1)
            self.set(key.strip(), value.strip(), source=f"--set {item}")


def _coerce(value: Any, type_name: Any, current: Any, where: str) -> Any:
    type_text = str(type_name)
    if isinstance(value, str):
        if "bool" in type_text:
            low = value.lower()
            if low in ("true", "1", "yes", "on"):
                return True
            if low in ("false", "0", "no", "off"):
                return False
        if "None" in type_text and value.lower() in ("none", "null", ""):
            return None
        for kind, conv in (("int", int), ("float", float)):
            if type_text.startswith(kind):
                try:
                    return conv(value)
                except ValueError:
                    raise ConfigError(f"{where}: {value!r} is not a {kind}") from None
        if "int" in type_text:
            try:
                return int(value)
            except ValueError:
                pass
        if "float" in type_text:
            try:
                return float(value)
            except ValueError:
                pass
        if "bool" in type_text or "int" in type_text or "float" in type_text:
            raise ConfigError(f"{where}: {value!r} does not fit type {type_text}")
        return value
    if type_text.startswith("float") and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if type_text.startswith("int") and isinstance(value, float) and value.is_integer():
        return int(value)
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
