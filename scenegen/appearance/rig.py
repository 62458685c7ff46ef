"""A scene's lighting as one typed value: every light the renderer makes, and the world.

Both looks draw into it (appearance/look.py): the paper look is the rig of one white point
light of 5 cm radius and a plain white world of `light.ambient_strength`; [lighting] varied
is a rig of 1 to 4 mixed lights and a sky-to-ground gradient world. A scene spec keeps the
JSON it always had (the paper's `light`, the varied `look.lights` and `look.world`), and
`rig_of(spec)` is the one reading of it: the renderer builds any rig from it without asking
which look drew it, the scenes table records it (`rig`: every light rendered, and the
world), the QA report plots it.

A new kind of light (say a spot with an IES profile) is four files: its fields here
(`Light`), its draw (look.py `_lights`, with its ranges in config.py `LightingConfig`), and
its Blender object (render/lights.py `light_object`).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

LIGHT_KINDS = ("point", "area", "spot", "sun")
PAPER_RADIUS_M = 0.05  # the paper's point light: a 5 cm bulb


@dataclass(frozen=True)
class Light:
    """One light; the fields of its kind are set, the others None."""

    kind: str  # point | area | spot | sun
    position: tuple[float, float, float]  # world, metres
    power_w: float  # watts (a sun: the irradiance a point light of this power gives at its height)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # linear RGB, luminance 1
    temperature_k: float | None = None  # the colour's black-body temperature; None: white
    target: tuple[float, float, float] | None = None  # aimed at (world); None: not aimed
    radius_m: float | None = None  # point and spot: the emitter's radius (shadow softness)
    size_m: float | None = None  # area: the square panel's side
    cone_deg: float | None = None  # spot: the cone's full angle
    angle_deg: float | None = None  # sun: its angular diameter

    def __post_init__(self):
        if self.kind not in LIGHT_KINDS:
            raise ValueError(f"light kind {self.kind!r}: one of {', '.join(LIGHT_KINDS)}")

    def to_spec(self) -> dict:
        """The spec's JSON of it: the fields that are set."""
        return _spec_of(self)


@dataclass(frozen=True)
class World:
    """The light from everywhere else: plain (one colour) or a sky-to-ground gradient."""

    kind: str  # plain | gradient
    strength: float
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # the sky's (gradient) or the only one
    temperature_k: float | None = None
    azimuth_deg: float | None = None  # gradient: the bright side's direction
    elevation_deg: float | None = None
    ground: float | None = None  # gradient: the ground's colour as a fraction of the sky's

    def to_spec(self) -> dict:
        """The spec's JSON of a gradient world (look.world, which has no `kind`)."""
        return _spec_of(self, skip="kind")


def _spec_of(value, skip: str = "") -> dict:
    """A light's or world's set fields as JSON values (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(value).items() if v is not None and k != skip}


def _fields_from(d: dict) -> dict:
    """A spec's JSON of a light or world as field values (lists as tuples)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


@dataclass(frozen=True)
class Rig:
    lights: tuple[Light, ...]
    world: World

    def to_json(self) -> str:
        """The scenes table's `rig` column."""
        return json.dumps({"lights": [lt.to_spec() for lt in self.lights],
                           "world": {"kind": self.world.kind, **self.world.to_spec()}},
                          sort_keys=True)

    @property
    def is_paper(self) -> bool:
        """One white point light in a plain world: what the scenes table's `light_position`
        and `light_power_w` describe."""
        return (len(self.lights) == 1 and self.lights[0].kind == "point"
                and self.lights[0].temperature_k is None and self.world.kind == "plain")


def rig_of(spec: dict) -> Rig:
    """The rig a settled scene spec is rendered with: the look's lights and gradient world
    (`look.lights`, `look.world`), else the paper's point light (`light`: position, power_w)
    and its plain world of `light.ambient_strength`."""
    look, light = spec.get("look", {}), spec["light"]
    plain = World("plain", light["ambient_strength"])
    if "lights" not in look:
        return Rig((Light("point", tuple(light["position"]), light["power_w"],
                          radius_m=PAPER_RADIUS_M),), plain)
    world = World("gradient", **_fields_from(look["world"])) if "world" in look else plain
    return Rig(tuple(Light(**_fields_from(lt)) for lt in look["lights"]), world)
