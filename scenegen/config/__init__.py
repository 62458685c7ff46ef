"""The typed configuration: the paper's recipe values are the defaults.

One `Config` (nested dataclasses) describes a dataset. It loads from TOML, takes per-field
overrides (`section.field=value`), prints as TOML and hashes to a short id that is written
into every shard: two datasets with the same hash were made by the same recipe.

    rules.py     a field's rule, the string-to-type conversion, TOML values
    sections.py  every section but [render], with the limits and names they use
    presets.py   the render presets and [render] (a preset plus overrides)
    hashing.py   what the hash leaves out, its version, the versions that changed data
    run.py       RunOptions: how a run goes (not hashed)
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .hashing import _NOT_HASHED, DATA_CHANGES, HASH_VERSION
from .presets import DEVICES, PRESETS, RenderConfig, RenderPreset
from .rules import _check, _coerce, _drop_added_defaults, _toml_value, rule
from .run import RunOptions
from .sections import (
    LIGHT_KINDS,
    LOOK_FACTORS,
    LOOKS,
    MAX_OBJECTS,
    MAX_SHARDS,
    SCALE_POLICIES,
    TABLE_HALF_M,
    TABLE_THICKNESS_M,
    UNITS,
    CameraConfig,
    CatalogConfig,
    ClutterConfig,
    CropConfig,
    DatasetConfig,
    FinishesConfig,
    LabelConfig,
    LightConfig,
    LightingConfig,
    OutputConfig,
    PhysicsConfig,
    SceneConfig,
    SensorConfig,
    SurfacesConfig,
)

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as a package
    import tomli as tomllib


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


__all__ = ["DATA_CHANGES", "DEVICES", "HASH_VERSION", "LIGHT_KINDS", "LOOKS", "LOOK_FACTORS",
           "MAX_OBJECTS", "MAX_SHARDS", "PRESETS", "SCALE_POLICIES", "TABLE_HALF_M",
           "TABLE_THICKNESS_M", "UNITS", "CameraConfig", "CatalogConfig", "ClutterConfig",
           "Config", "ConfigError", "CropConfig", "DatasetConfig", "FinishesConfig",
           "LabelConfig", "LightConfig", "LightingConfig", "OutputConfig", "PhysicsConfig",
           "RenderConfig", "RenderPreset", "RunOptions", "SceneConfig", "SensorConfig",
           "SurfacesConfig", "farthest_depth_m", "rule"]
