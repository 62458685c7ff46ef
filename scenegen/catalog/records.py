"""The catalog's records: one `ModelRecord` per file (models.parquet), the result of an
ingest, the model id rule, and reading a catalog back.

Every record's mesh is in the model frame whose rule docs/SCHEMA.md states ("The model
frame").
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..store import paths


@dataclass
class ModelRecord:
    model_id: str
    source_path: str
    sha256: str
    format: str
    units: str
    units_source: str
    scale: float  # applied after the unit conversion
    scale_policy: str
    extents: list[float]
    diameter: float
    n_faces_source: int
    n_faces_render: int
    n_hulls: int
    watertight: bool
    volume_m3: float
    sym_orders: list[int]
    sym_source: str
    status: str  # "ok" | "rejected" | "duplicate" (byte-identical to an earlier file: one model)
    reason: str  # rejection reason, or what was repaired ("" when nothing)
    repaired: bool = False
    mesh_path: str = ""  # relative to the catalog dir
    collision_path: str = ""
    # the symmetry estimate (catalog/symmetry.py), whatever sym_source says
    sym_orders_estimated: list[int] = field(default_factory=lambda: [1, 1, 1])
    sym_residuals: str = ""  # JSON: what each decision was based on
    sym_note: str = ""  # e.g. a hand label that disagrees with the estimate
    # 4x4 row-major: model-frame metres = T @ [x, y, z, 1] of the source file's own coordinates
    source_to_model: list[float] = field(default_factory=lambda: np.eye(4).ravel().tolist())
    # BOP object id: given at the model's first ingest into this catalog, never changed or
    # reused (OBJ_IDS); 0 for a file that is not a usable model
    obj_id: int = 0
    units_note: str = ""  # a size implausible in its units (cad.units_hint), with the likely unit
    # the sha256 of mesh_path's and collision_path's bytes as the ingest wrote them: what
    # every later reader checks them against (store/assets.py)
    mesh_sha256: str = ""
    collision_sha256: str = ""


@dataclass
class IngestResult:
    records: list[ModelRecord]
    seconds: float
    cached: int = 0
    catalog_dir: Path = field(default_factory=Path)
    labels_unmatched: list[str] = field(default_factory=list)  # labels naming no file here
    # usable models of the previous models.parquet whose file is gone: (source path, model
    # id, obj_id)
    removed: list[tuple[str, str, int]] = field(default_factory=list)
    added: int = 0  # usable models the previous models.parquet did not have

    @property
    def ok(self) -> list[ModelRecord]:
        return [r for r in self.records if r.status == "ok"]

    @property
    def rejected(self) -> list[ModelRecord]:
        return [r for r in self.records if r.status == "rejected"]

    @property
    def duplicates(self) -> list[ModelRecord]:
        return [r for r in self.records if r.status == "duplicate"]

    def summary(self) -> str:
        n_ok = sum(r.status == "ok" and not r.repaired for r in self.records)
        n_rep = sum(r.status == "ok" and r.repaired for r in self.records)
        lines = [f"catalog: {len(self.records)} files in {self.seconds:.2f} s "
                 f"({self.cached} from cache) -> {self.catalog_dir}",
                 f"  {'ok':<10}{n_ok:>5}", f"  {'repaired':<10}{n_rep:>5}",
                 f"  {'rejected':<10}{len(self.rejected):>5}"]
        if self.duplicates:
            lines.append(f"  {'duplicate':<10}{len(self.duplicates):>5}")
        ok = [r for r in self.records if r.status == "ok"]
        n_lab = sum(r.sym_source == "label" for r in ok)
        n_est = sum(r.sym_source == "estimated" for r in ok)
        n_sym = sum(r.sym_orders != [1, 1, 1] for r in ok)
        lines.append(f"  symmetry: {n_sym} of {len(ok)} symmetric; {n_est} estimated, "
                     f"{n_lab} hand-labelled")
        if self.removed:
            shown = ", ".join(f"{s} (obj_id {o})" for s, _, o in self.removed[:5])
            more = f" and {len(self.removed) - 5} more" if len(self.removed) > 5 else ""
            lines.append(
                f"  removed   {len(self.removed)} model(s) whose file is gone since the last "
                f"ingest: {shown}{more}. Their obj_ids stay reserved in obj_ids.json (never "
                f"given to another model; the others keep theirs); a dataset built from this "
                f"catalog has every shard stale now (its scenes draw from a pool of another "
                f"size: scenegen status OUT lists them, re-running the build rebuilds them)")
        if self.labels_unmatched:
            lines.append(f"  labels    {len(self.labels_unmatched)} label(s) match no file here "
                         f"(not used):")
            lines += [f"    {u}" for u in self.labels_unmatched[:20]]
            if len(self.labels_unmatched) > 20:
                lines.append(f"    ... and {len(self.labels_unmatched) - 20} more")
        for r in self.records:
            if r.repaired or r.status != "ok":
                tag = "repaired" if r.status == "ok" else r.status
                lines.append(f"  {tag:<9} {r.source_path}: {r.reason}")
            if r.sym_note:
                lines.append(f"  symmetry  {r.source_path}: {r.sym_note}")
            if r.units_note:
                lines.append(f"  units     {r.source_path}: {r.units_note}")
        return "\n".join(lines)


def model_id_for(rel_path: str, sha256: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9]+", "_", Path(rel_path).stem).strip("_")[:40] or "model"
    digest = hashlib.sha1(f"{rel_path}\0{sha256}".encode()).hexdigest()[:10]
    return f"{stem}-{digest}"


def read_catalog(catalog_dir: str | Path) -> list[ModelRecord]:
    from ..store import parquet

    return records_from_rows(parquet.read(Path(catalog_dir) / paths.MODELS))


def usable_pool(catalog_dir: str | Path) -> list[str]:
    """The usable model ids sorted by model_id: the pool scenes draw from by position
    (scene.sample.sample_scene), from two columns of models.parquet, not its rows."""
    from ..store import parquet

    rows = parquet.read(Path(catalog_dir) / paths.MODELS, ["model_id", "status"])
    return sorted(r["model_id"] for r in rows if r["status"] == "ok")


def read_records(catalog_dir: str | Path, model_ids) -> dict[str, ModelRecord]:
    """The records of `model_ids` by model_id (only those rows of models.parquet made
    records: a shard's models; read_catalog reads every row)."""
    from ..store import parquet

    rows = parquet.read_where(Path(catalog_dir) / paths.MODELS, "model_id", set(model_ids))
    return {r.model_id: r for r in records_from_rows(rows)}


def records_from_rows(rows: list[dict]) -> list[ModelRecord]:
    """models.parquet's rows as ModelRecords (a column this version does not know is left
    out; one it added since is its default)."""
    names = {f.name for f in dataclasses.fields(ModelRecord)}
    return [ModelRecord(**{k: v for k, v in r.items() if k in names}) for r in rows]
