"""Data files the package reads, found through importlib.resources (so a wheel works).

The files live in the repository's top-level `materials/`, `manifests/` and `render_jobs/` folders, the
project's published layout; `pyproject.toml` maps them into the package as
`scenegen.resources.materials` and `scenegen.resources.manifests`, so an editable install and
an installed wheel find them the same way.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # importlib.abc.Traversable is gone in Python 3.14; this one is 3.11+
    from importlib.resources.abc import Traversable

MATERIALS = "scenegen.resources.materials"
MANIFESTS = "scenegen.resources.manifests"
RENDER_JOBS = "scenegen.resources.render_jobs"
DEMO_MODELS = "scenegen.catalog.demo_models"
# every data file the code loads, for the wheel test
FILES = {
    MATERIALS: ("table_woods.json", "object_materials.json", "table_surfaces.json", "finishes.json"),
    MANIFESTS: ("demo_symmetry_labels.json", "splits.example.json"),
    RENDER_JOBS: ("slurm_array.sbatch", "measured_cost.json"),
}


def path(package: str, name: str) -> Traversable:
    return resources.files(package) / name


def read_json(package: str, name: str) -> dict:
    return json.loads(path(package, name).read_text())
