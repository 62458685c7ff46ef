"""A scene's lighting as one typed value: every light the renderer makes, and the world.

Both looks draw into it (appearance/look.py): the paper look is the rig of one white point
light of 5 cm radius and a plain white world of `light.ambient_strength`; [lighting] varied
is a rig of 1 to 4 mixed lights and a sky-to-ground gradient world. A scene spec keeps the
JSON it always had (the paper's `light`, the varied `look.lights` and `look.world`), and
`rig_of(spec)` is the one reading of it: the renderer builds any rig from it without asking
which look drew it, the scenes table records it (`rig`: every light rendered, and the
world), the QA report plots it.

Light kinds are a registry (`KINDS`): each kind's name and the draw of its own fields
(from the [lighting] ranges and the scene's generator, after the fields every light draws);
render/lights.py `BLENDER` makes each kind's Blender object. A config draws from the kinds its
`lighting.kinds` names (by default the frozen "point,area,spot,sun", in that order: the
draws' order is the data's; never the registry, which grows), so a new kind (say a spot with
an IES profile: its fields on `Light`, its entry here with its ranges in config/sections.py
`LightingConfig`, its name in config.LIGHT_KINDS, its Blender object) leaves every existing
config's hash and data as they are.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypedDict

from ..config import LIGHT_KINDS

PAPER_RADIUS_M = 0.05  # the paper's point light: a 5 cm bulb


class PaperLight(TypedDict):
    """A scene spec's `light`: the paper's point light and its plain world's strength (drawn
    by every look, look.paper_light; `rig_of` makes the rig of it)."""

    position: list[float]
    power_w: float
    ambient_strength: float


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
class LightKind:
    """A kind of light: its name and `draw(lc, rng) -> its own fields` ([lighting] `lc`)."""

    name: str
    draw: Callable


def _point(lc, rng) -> dict:
    return {"radius_m": round(float(rng.uniform(lc.softness_min_m, lc.softness_max_m)), 4)}


def _area(lc, rng) -> dict:
    return {"size_m": round(float(rng.uniform(lc.area_size_min_m, lc.area_size_max_m)), 3)}


def _spot(lc, rng) -> dict:
    cone = round(float(rng.uniform(lc.spot_cone_min_deg, lc.spot_cone_max_deg)), 2)
    return {"cone_deg": cone,
            "radius_m": round(float(rng.uniform(lc.softness_min_m, lc.softness_max_m)), 4)}


def _sun(lc, rng) -> dict:  # its direction from the position; strength in W/m^2 per W
    return {"angle_deg": round(float(rng.uniform(lc.sun_angle_min_deg, lc.sun_angle_max_deg)), 3)}


KINDS: dict[str, LightKind] = {k.name: k for k in (
    LightKind("point", _point), LightKind("area", _area), LightKind("spot", _spot),
    LightKind("sun", _sun))}
assert tuple(KINDS) == LIGHT_KINDS, "config.LIGHT_KINDS and rig.KINDS name the same kinds"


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
