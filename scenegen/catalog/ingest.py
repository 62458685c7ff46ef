"""The model catalog: `scenegen models ingest DIR --out CATALOG_DIR`.

Every file under DIR becomes one record in CATALOG_DIR/models.parquet, `ok` or `rejected`
with a one-line reason. Usable models are normalised (model frame origin at the bbox centre,
metres, scaled by the configured policy, cleaned, decimated above the face budget) and written
to CATALOG_DIR/models/<model_id>.ply, with a PyBullet collision shape in
CATALOG_DIR/collision/<model_id>.obj. Records are cached by file content and ingest
parameters, so a second ingest of an unchanged folder only hashes files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import resources
from ..config import CatalogConfig
from ..errors import GeometryError, ModelLoadError
from ..posemath import symmetry
from ..store import paths
from ..store.hashing import sha256_file
from . import cad
from .collision import build_collision
from .normalise import diameter, normalise

log = logging.getLogger(__name__)

CATALOG_VERSION = "1"  # bump when normalisation changes, to invalidate caches
DEMO_DIR = Path(str(resources.path(resources.DEMO_MODELS, "")))
DEMO_LABELS = Path(str(resources.path(resources.MANIFESTS, "demo_symmetry_labels.json")))
_SKIP_NAMES = {"make_demo_models.py", "__init__.py"}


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
    status: str  # "ok" | "rejected"
    reason: str  # rejection reason, or what was repaired ("" when nothing)
    repaired: bool = False
    mesh_path: str = ""  # relative to the catalog dir
    collision_path: str = ""


@dataclass
class IngestResult:
    records: list[ModelRecord]
    seconds: float
    cached: int = 0
    catalog_dir: Path = field(default_factory=Path)

    @property
    def ok(self) -> list[ModelRecord]:
        return [r for r in self.records if r.status == "ok"]

    def summary(self) -> str:
        n_ok = sum(r.status == "ok" and not r.repaired for r in self.records)
        n_rep = sum(r.status == "ok" and r.repaired for r in self.records)
        n_rej = sum(r.status == "rejected" for r in self.records)
        lines = [f"catalog: {len(self.records)} files in {self.seconds:.2f} s "
                 f"({self.cached} from cache) -> {self.catalog_dir}",
                 f"  {'ok':<10}{n_ok:>5}", f"  {'repaired':<10}{n_rep:>5}",
                 f"  {'rejected':<10}{n_rej:>5}"]
        for r in self.records:
            if r.repaired or r.status == "rejected":
                tag = "repaired" if r.status == "ok" else "rejected"
                lines.append(f"  {tag:<9} {r.source_path}: {r.reason}")
        return "\n".join(lines)


def model_id_for(rel_path: str, sha256: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9]+", "_", Path(rel_path).stem).strip("_")[:40] or "model"
    digest = hashlib.sha1(f"{rel_path}\0{sha256}".encode()).hexdigest()[:10]
    return f"{stem}-{digest}"


def load_labels(path: Path | None) -> dict[str, dict]:
    """Hand symmetry labels keyed by path relative to the models folder."""
    if path is None or not Path(path).exists():
        return {}
    doc = json.loads(Path(path).read_text())
    return doc.get("models", doc)


def discover(root: Path) -> list[tuple[str, Path | None, str | None]]:
    """(relative path, real path or None, rejection reason or None) for every file under root."""
    root = root.resolve()
    found = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        # Python's byte-code caches and hidden folders are never models (an installed
        # package's demo folder has a __pycache__)
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
        for d in list(dirnames):
            full = Path(dirpath) / d
            if full.is_symlink():
                rel = full.relative_to(root).as_posix()
                target = full.resolve()
                if not _inside(target, root):
                    found.append((rel, None, "symlinked folder leads outside the models folder"))
                dirnames.remove(d)
        for name in sorted(filenames):
            full = Path(dirpath) / name
            rel = full.relative_to(root).as_posix()
            if name.startswith(".") or name in _SKIP_NAMES or name.endswith(".json"):
                continue
            if full.is_symlink():
                target = full.resolve()
                if not _inside(target, root):
                    found.append((rel, None, "symlink leads outside the models folder; copy "
                                             "the file in instead"))
                    continue
                if not target.exists():
                    found.append((rel, None, "broken symlink"))
                    continue
            found.append((rel, full, None))
    return found


def _inside(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
        return True
    except ValueError:
        return False


def ingest(models_dir: str | Path, catalog_dir: str | Path, cfg: CatalogConfig | None = None,
           labels: Path | None = None, progress: bool = True) -> IngestResult:
    """Ingest every file under models_dir into catalog_dir; never stops on a bad file."""
    from tqdm import tqdm

    from ..store import parquet

    cfg = cfg or CatalogConfig()
    t0 = time.perf_counter()
    root = Path(models_dir)
    out = Path(catalog_dir)
    if not root.is_dir():
        raise ModelLoadError(root, "models folder does not exist")
    for sub in ("models", "collision", "cache"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    hand = load_labels(labels)
    params = json.dumps({"v": CATALOG_VERSION, **dataclasses.asdict(cfg)}, sort_keys=True)
    records, cached = [], 0
    files = discover(root)
    for rel, path, reason in tqdm(files, desc="ingest", unit="file", disable=not progress,
                                  leave=False):
        if reason is not None:
            records.append(_rejected(rel, "", reason))
            continue
        digest = sha256_file(path)
        label = hand.get(rel)
        key = hashlib.sha256(f"{params}\0{rel}\0{digest}\0{json.dumps(label)}".encode()).hexdigest()
        cache_file = out / "cache" / f"{key}.json"
        rec = _from_cache(cache_file, out)
        if rec is not None:
            cached += 1
        else:
            rec = _ingest_one(root, rel, path, digest, out, cfg, label)
            cache_file.write_text(json.dumps(dataclasses.asdict(rec)))
        records.append(rec)
    parquet.write(out / paths.MODELS, [dataclasses.asdict(r) for r in records],
                 metadata={"catalog_params": params})
    return IngestResult(records=records, seconds=time.perf_counter() - t0, cached=cached,
                        catalog_dir=out)


def _from_cache(cache_file: Path, out: Path) -> ModelRecord | None:
    if not cache_file.exists():
        return None
    try:
        rec = ModelRecord(**json.loads(cache_file.read_text()))
    except (ValueError, TypeError):
        return None
    if rec.status == "ok" and not ((out / rec.mesh_path).exists()
                                   and (out / rec.collision_path).exists()):
        return None
    return rec


def _rejected(rel: str, digest: str, reason: str, fmt: str = "") -> ModelRecord:
    return ModelRecord(model_id=model_id_for(rel, digest), source_path=rel, sha256=digest,
                       format=fmt or (cad.format_of(Path(rel)) or Path(rel).suffix.lstrip(".")),
                       units="", units_source="", scale=0.0, scale_policy="", extents=[0.0] * 3,
                       diameter=0.0, n_faces_source=0, n_faces_render=0, n_hulls=0,
                       watertight=False, volume_m3=0.0, sym_orders=[1, 1, 1], sym_source="",
                       status="rejected", reason=reason)


def _ingest_one(root: Path, rel: str, path: Path, digest: str, out: Path, cfg: CatalogConfig,
                label: dict | None) -> ModelRecord:
    suffix = path.suffix.lower()
    if suffix in cad.CODE_EXTENSIONS:
        return _rejected(rel, digest, f"{suffix} files can carry code and are never opened; "
                                      f"export the model as STEP, STL, OBJ, PLY or GLB")
    if cad.format_of(path) is None:
        return _rejected(rel, digest, f"unknown extension {path.suffix!r} (readable: "
                                      f"{', '.join(sorted(cad.FORMATS))})")
    try:
        loaded = cad.load(path, default_units=cfg.units)
        mesh, notes, n_source = normalise(loaded.mesh, cfg)
    except ModelLoadError as exc:
        return _rejected(rel, digest, exc.reason)
    except GeometryError as exc:
        return _rejected(rel, digest, str(exc))
    mid = model_id_for(rel, digest)
    mesh_rel, coll_rel = f"models/{mid}.ply", f"collision/{mid}.obj"
    mesh.export(out / mesh_rel)
    n_hulls, coll_note = build_collision(mesh, out / coll_rel, cfg)
    if coll_note:
        notes.append(coll_note)
    orders, source = [1, 1, 1], "unlabelled (identity assumed)"
    if label and "sym_orders" in label:
        orders = symmetry.orders_to_ints(label["sym_orders"])
        symmetry.group(orders)  # raises on an invalid hand label
        source = "label"
    notes = loaded.notes + notes
    repaired = [n for n in notes if n.startswith(("repaired", "decimated", "dropped"))]
    return ModelRecord(
        model_id=mid, source_path=rel, sha256=digest, format=cad.format_of(path),
        units=loaded.units, units_source=loaded.units_source,
        scale=float(mesh.metadata.get("scale", 1.0)), scale_policy=cfg.scale_policy,
        extents=[float(v) for v in mesh.extents], diameter=float(diameter(mesh)),
        n_faces_source=n_source, n_faces_render=int(len(mesh.faces)), n_hulls=n_hulls,
        watertight=bool(mesh.is_watertight),
        volume_m3=float(abs(mesh.volume) if mesh.is_watertight else mesh.convex_hull.volume),
        sym_orders=orders, sym_source=source, status="ok",
        reason="; ".join(notes) if notes else "", repaired=bool(repaired),
        mesh_path=mesh_rel, collision_path=coll_rel)


def read_catalog(catalog_dir: str | Path) -> list[ModelRecord]:
    from ..store import parquet

    rows = parquet.read(Path(catalog_dir) / paths.MODELS)
    names = {f.name for f in dataclasses.fields(ModelRecord)}
    return [ModelRecord(**{k: v for k, v in r.items() if k in names}) for r in rows]
