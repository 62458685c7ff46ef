"""The material library as data (no Blender here): `materials/*.json` plus seeded jitter.

The paper's look draws from `woods` (table) and `objects` (parts); the varied look's
surfaces and finishes (appearance/look.py) from `surfaces` and `finishes`, kept apart so the
paper's draws never change when the library grows.

The node graphs that realise these entries live in `render/materials.py`. The JSON
files are read through importlib.resources, so an installed wheel finds them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from .. import resources


@dataclass(frozen=True)
class Library:
    woods: tuple[dict, ...]  # table materials (the paper's)
    objects: tuple[dict, ...]  # object materials (the paper's)
    surfaces: tuple[dict, ...] = ()  # other table surfaces ([surfaces] mode = "varied")
    finishes: tuple[dict, ...] = ()  # the finishes parts ship in ([finishes] mode = "varied")

    def get(self, material_id: str) -> dict:
        for m in self.woods + self.objects + self.surfaces + self.finishes:
            if m["id"] == material_id:
                return m
        raise KeyError(f"material {material_id!r} is not in the material library")


@cache
def library(directory: str | None = None) -> Library:
    """The library: the packaged one, or the JSON files in `directory`."""
    woods = _read(directory, "table_woods.json")["materials"]
    objs = _read(directory, "object_materials.json")["materials"]
    surfaces = _read(directory, "table_surfaces.json")["materials"]
    finishes = _read(directory, "finishes.json")["materials"]
    return Library(tuple(woods), tuple(objs), tuple(surfaces), tuple(finishes))


def _read(directory: str | None, name: str) -> dict:
    if directory:
        return json.loads((Path(directory) / name).read_text())
    return resources.read_json(resources.MATERIALS, name)


def jitter(rng: np.random.Generator) -> dict:
    """Per-instance variation: colour gain and hue shift, roughness offset, pattern scale."""
    return {"color_gain": round(float(rng.uniform(0.85, 1.15)), 4),
            "hue_shift": round(float(rng.uniform(-0.02, 0.02)), 4),
            "roughness_offset": round(float(rng.uniform(-0.1, 0.1)), 4),
            "scale_factor": round(float(rng.uniform(0.8, 1.25)), 4),
            "seed": int(rng.integers(0, 2 ** 31 - 1))}
