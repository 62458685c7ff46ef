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
import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import resources
from ..config import CatalogConfig
from ..errors import GeometryError, ModelLoadError
from ..posemath import symmetry
from ..store import paths
from ..store.hashing import sha256_file
from ..store.manifest import atomic_write_text
from . import cad
from . import symmetry as estimator
from .collision import build_collision
from .normalise import diameter, normalise, realign

log = logging.getLogger(__name__)

CATALOG_VERSION = "2"  # bump when normalisation changes, to invalidate caches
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


@dataclass
class IngestResult:
    records: list[ModelRecord]
    seconds: float
    cached: int = 0
    catalog_dir: Path = field(default_factory=Path)
    labels_unmatched: list[str] = field(default_factory=list)  # labels naming no file here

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


LABELS_FORMAT = ('{"models": {"part.stl": {"sym_orders": [2, 2, 6]}}} (manifests/README.md; '
                 'manifests/demo_symmetry_labels.json)')


def load_labels(path: Path | None) -> dict[str, dict]:
    """Hand symmetry labels keyed by path relative to the models folder, every entry checked
    (ModelLoadError naming the file, the entry and what is wrong): `sym_orders` three orders
    (0 or "inf" infinite) of a closed rotation group, `source_to_symmetry` 16 numbers."""
    if path is None:
        return {}
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ModelLoadError(path, "no such labels file (--labels)") from None
    except IsADirectoryError:
        raise ModelLoadError(path, "is a folder; --labels takes a JSON file") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise ModelLoadError(path, f"not valid JSON ({str(exc)[:80]}); the format is "
                                   f"{LABELS_FORMAT}") from None
    models = doc.get("models", doc) if isinstance(doc, dict) else None
    if not isinstance(models, dict):
        raise ModelLoadError(path, f"not a labels file (a JSON object of models); the format is "
                                   f"{LABELS_FORMAT}")
    out = {}
    for key, entry in models.items():
        if key == "about" and isinstance(entry, str):
            continue  # the free-text note of a file without a "models" level
        out[key] = _checked_label(path, key, entry)
    return out


def _checked_label(path: Path, key: str, entry) -> dict:
    def bad(what: str) -> ModelLoadError:
        return ModelLoadError(path, f"label {key!r}: {what}; the format is {LABELS_FORMAT}")

    if not isinstance(entry, dict):
        raise bad("not an object")
    if "sym_orders" in entry:
        orders = entry["sym_orders"]
        if not (isinstance(orders, list) and len(orders) == 3):
            raise bad(f"sym_orders {orders!r} is not three orders (X, Y, Z)")
        try:
            ints = symmetry.orders_to_ints(orders)
            symmetry.group(ints)
        except (TypeError, ValueError) as exc:
            raise bad(f"sym_orders {orders!r}: {str(exc)[:160]}") from None
        if any(o < 0 for o in ints):
            raise bad(f"sym_orders {orders!r}: orders are >= 1, or 0 / \"inf\" for infinite")
    if "source_to_symmetry" in entry:
        m = entry["source_to_symmetry"]
        if not (isinstance(m, list) and len(m) == 16
                and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                        and math.isfinite(v) for v in m)):
            raise bad("source_to_symmetry is not 16 finite numbers (4x4, row-major)")
    return entry


def unmatched_labels(hand: dict, rels: list[str]) -> list[str]:
    """One line per label that matches no file, with the closest file names."""
    import difflib

    have = set(rels)
    lines = []
    for key in sorted(set(hand) - have):
        close = difflib.get_close_matches(key, rels, n=3, cutoff=0.5)
        lines.append(f"{key}" + (f" (closest: {', '.join(close)})" if close else ""))
    return lines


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
            if (name.startswith(".") or name in _SKIP_NAMES
                    or Path(name).suffix.lower() in cad.COMPANION_EXTENSIONS):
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
           labels: Path | None = None, progress: bool = True,
           workers: int | None = 1, cache_from: Path | None = None) -> IngestResult:
    """Ingest every file under models_dir into catalog_dir; never stops on a bad file.

    `workers` > 1 (None: one per core) ingests files in that many processes; records keep
    the folder's order either way. `cache_from`: another catalog folder whose cache and
    obj_ids.json are read (its meshes linked or copied in), never written: a dry run's.
    """
    from ..store import parquet

    cfg = cfg or CatalogConfig()
    t0 = time.perf_counter()
    root = Path(models_dir)
    out = Path(catalog_dir)
    if not root.is_dir():
        raise ModelLoadError(root, "models folder does not exist")
    for sub in ("models", "collision", "cache"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    if cache_from is not None and (Path(cache_from) / OBJ_IDS).exists() \
            and not (out / OBJ_IDS).exists():
        _link_or_copy(Path(cache_from) / OBJ_IDS, out / OBJ_IDS)
    hand = load_labels(labels)
    found = discover(root)
    unmatched = unmatched_labels(hand, [rel for rel, _, _ in found])
    if hand and len(unmatched) == len(hand):
        raise ModelLoadError(labels, f"none of its {len(hand)} labels matches a file under "
                                     f"{root} (keys are paths relative to the models folder): "
                                     + "; ".join(unmatched[:3]))
    bop = bop_folder(root)
    if bop is not None:  # a BOP model folder: mm, its symmetries as hand labels (yours win)
        cfg = dataclasses.replace(cfg, units="mm")
        hand = {**bop["labels"], **hand}
    params = json.dumps({"v": CATALOG_VERSION, **dataclasses.asdict(cfg)}, sort_keys=True)
    records: list[ModelRecord | None] = []
    todo: list[tuple[int, tuple, Path]] = []
    cached = 0
    first_of: dict[str, str] = {}  # sha256 -> the first file with those bytes
    for rel, path, reason in found:
        if reason is not None:
            records.append(_rejected(rel, "", reason))
            continue
        digest = sha256_file(path)
        if digest in first_of:  # the same geometry twice would be two models (and could sit
            records.append(_rejected(rel, digest, f"byte-identical to {first_of[digest]}, which "
                                                  f"is the model", status="duplicate"))
            continue  # on both sides of the object-disjoint split)
        first_of[digest] = rel
        label = hand.get(rel)
        key = hashlib.sha256(f"{params}\0{rel}\0{digest}\0{json.dumps(label)}".encode()).hexdigest()
        cache_file = out / "cache" / f"{key}.json"
        rec = _from_cache(cache_file, out)
        if rec is None and cache_from is not None:
            rec = _from_cache(Path(cache_from) / "cache" / cache_file.name, Path(cache_from))
            if rec is not None and rec.status == "ok":
                for rel_file in (rec.mesh_path, rec.collision_path):
                    _link_or_copy(Path(cache_from) / rel_file, out / rel_file)
        if rec is not None:
            cached += 1
        else:
            todo.append((len(records), IngestJob(rel, str(path), digest, str(out),
                                                 dataclasses.asdict(cfg), label), cache_file))
        records.append(rec)
    cache_files = {k: c for k, _, c in todo}
    for k, rec in _run_all(todo, cfg, workers, progress):
        records[k] = rec
        atomic_write_text(cache_files[k], json.dumps(dataclasses.asdict(rec)))
    done = assign_obj_ids(out, [r for r in records if r is not None],
                          bop["obj_ids"] if bop is not None else {})
    parquet.write(out / paths.MODELS, [dataclasses.asdict(r) for r in done],
                  metadata={"catalog_params": params})
    write_models_info(out, done)
    return IngestResult(records=done, seconds=time.perf_counter() - t0, cached=cached,
                        catalog_dir=out, labels_unmatched=unmatched)


OBJ_IDS = "obj_ids.json"  # in the catalog folder: {"ids": {model_id: obj_id}}


def assign_obj_ids(out: Path, records: list[ModelRecord], wanted: dict[str, int]) -> list[ModelRecord]:
    """Give every usable model its obj_id: the one it got at its first ingest into this
    catalog (OUT/obj_ids.json), else the next unused one (in model_id order), else the id its
    BOP file name carries (`wanted`, by source path) when no other model holds it. An id,
    once given, is never given to another model, even after its model is removed."""
    reg_path = out / OBJ_IDS
    ids = read_obj_ids(reg_path)
    taken = set(ids.values())  # every id ever given: the registry never forgets a model
    nxt = max(taken, default=0) + 1  # new ids count on from the highest ever given
    for r in sorted((r for r in records if r.status == "ok"), key=lambda r: r.model_id):
        if r.model_id not in ids:
            want = wanted.get(r.source_path)
            if want is not None and want not in taken:
                ids[r.model_id] = want
            else:
                while nxt in taken:
                    nxt += 1
                ids[r.model_id] = nxt
            taken.add(ids[r.model_id])
        r.obj_id = ids[r.model_id]
    atomic_write_text(reg_path, json.dumps({"ids": ids}, indent=1, sort_keys=True) + "\n")
    return records


def read_obj_ids(reg_path: Path) -> dict[str, int]:
    """The obj_id registry ({} before the first ingest), checked: an object {"ids": {model_id:
    id}} of unique positive integers; ModelLoadError naming the file and the entry else."""
    if not reg_path.exists():
        return {}
    fix = ("restore it from a backup or fix the entry; deleting it gives every model a new id, "
           "so datasets and BOP exports made before no longer match")
    try:
        doc = json.loads(reg_path.read_text())
    except (UnicodeDecodeError, ValueError) as exc:
        raise ModelLoadError(reg_path, f"not valid JSON ({str(exc)[:60]}); {fix}") from None
    ids = doc.get("ids") if isinstance(doc, dict) else None
    if not isinstance(ids, dict):
        raise ModelLoadError(reg_path, f'not an obj_id registry ({{"ids": {{model_id: obj_id}}}}); '
                                       f"{fix}")
    seen: dict[int, str] = {}
    for mid, v in ids.items():
        if not (isinstance(v, int) and not isinstance(v, bool) and v > 0):
            raise ModelLoadError(reg_path, f"obj_id of {mid!r} is {v!r}, not a positive "
                                           f"integer; {fix}")
        if v in seen:
            raise ModelLoadError(reg_path, f"obj_id {v} is given to both {seen[v]!r} and "
                                           f"{mid!r} (ids are unique); {fix}")
        seen[v] = mid
    return ids


def bop_folder(root: Path) -> dict | None:
    """A BOP model folder (`models_info.json` beside `obj_NNNNNN.ply`): obj ids by file name,
    and the symmetries of models_info.json as hand labels about the file's own axes (BOP
    models are expressed in their symmetry frame); None for any other folder."""
    info_path = root / "models_info.json"
    plys = sorted(root.glob("obj_*.ply"))
    if not info_path.exists() or not plys:
        return None
    try:
        info = json.loads(info_path.read_text())
    except ValueError as exc:
        raise ModelLoadError(info_path, f"not valid JSON ({exc}); a BOP models_info.json is "
                                        f"{{obj_id: {{diameter, symmetries_*...}}}}") from None
    out = {"obj_ids": {}, "labels": {}}
    for p in plys:
        m = re.fullmatch(r"obj_(\d+)\.ply", p.name)
        if not m:
            continue
        obj_id = int(m.group(1))
        out["obj_ids"][p.name] = obj_id
        entry = info.get(str(obj_id))
        if entry is None:
            continue
        try:
            orders = symmetry.orders_to_ints(symmetry.from_bop(entry))
        except ValueError as exc:  # a symmetry about an axis that is not a model axis
            log.warning("%s: its BOP symmetries are not used (%s); estimated instead", p, exc)
            continue
        out["labels"][p.name] = {"sym_orders": orders, "source": "BOP models_info.json"}
    return out


@dataclass(frozen=True)
class IngestJob:
    """What an ingest worker is sent (pickled to a spawned process): one file."""

    rel: str  # path relative to the models folder
    path: str
    digest: str  # sha256 of the file
    out: str  # the catalog folder
    cfg: dict  # CatalogConfig as a dict
    label: dict | None  # its hand label, if any


def _ingest_job(job: IngestJob) -> ModelRecord:
    return _ingest_one(job.rel, Path(job.path), job.digest, Path(job.out),
                       CatalogConfig(**job.cfg), job.label)


def _run_all(todo: list, cfg: CatalogConfig, workers: int | None, progress: bool):
    """(index, record) for every job, each file read in a supervised worker process: a crash,
    hang or memory blow-up of a reader rejects that file only."""
    from tqdm import tqdm

    from ..workers import Failure, run_isolated

    n = len(todo)
    if not n:
        return
    workers = min(workers or os.cpu_count() or 1, n)
    bar = tqdm(total=n, desc="ingest", unit="file", disable=not progress, leave=False)
    try:
        for k, res in run_isolated(_ingest_job, [job for _, job, _ in todo], workers=workers,
                                   timeout_s=cfg.reader_timeout_s, memory_mb=cfg.reader_memory_mb):
            idx, job, _ = todo[k]
            if isinstance(res, Failure):
                fmt = (cad.format_of(Path(job.path)) or Path(job.path).suffix.lstrip(".")).upper()
                res = _rejected(job.rel, job.digest, f"the {fmt} reader failed: {res.reason}")
            yield idx, res
            bar.update(1)
    finally:
        bar.close()


def write_models_info(out: Path, records: list[ModelRecord]) -> Path:
    """BOP models_info.json for the usable models, keyed by their stable obj_id, sizes in mm,
    symmetries about the model frame (whose origin lies on the symmetry axes)."""
    info = {}
    ok = sorted((r for r in records if r.status == "ok"), key=lambda r: r.obj_id)
    for r in ok:
        e = np.asarray(r.extents) * 1000.0
        entry = symmetry.to_bop(r.sym_orders, r.diameter)
        lo = _model_min_mm(out, r)
        entry.update({"min_x": lo[0], "min_y": lo[1], "min_z": lo[2],
                      "size_x": float(e[0]), "size_y": float(e[1]), "size_z": float(e[2]),
                      "scenegen_model_id": r.model_id, "sym_source": r.sym_source})
        info[str(r.obj_id)] = entry
    path = out / "models_info.json"
    atomic_write_text(path, json.dumps(info, indent=1, sort_keys=True) + "\n")
    return path


def _model_min_mm(out: Path, rec: ModelRecord) -> list[float]:
    import trimesh

    m = trimesh.load(out / rec.mesh_path, process=False)
    return [float(v) * 1000.0 for v in m.bounds[0]]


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


def _link_or_copy(src: Path, dst: Path) -> None:
    import shutil

    dst.unlink(missing_ok=True)
    try:
        os.link(src, dst)
    except OSError:  # another file system
        shutil.copyfile(src, dst)


def _rejected(rel: str, digest: str, reason: str, status: str = "rejected") -> ModelRecord:
    return ModelRecord(model_id=model_id_for(rel, digest), source_path=rel, sha256=digest,
                       format=cad.format_of(Path(rel)) or Path(rel).suffix.lstrip("."),
                       units="", units_source="", scale=0.0, scale_policy="", extents=[0.0] * 3,
                       diameter=0.0, n_faces_source=0, n_faces_render=0, n_hulls=0,
                       watertight=False, volume_m3=0.0, sym_orders=[1, 1, 1], sym_source="",
                       status=status, reason=reason)


def _ingest_one(rel: str, path: Path, digest: str, out: Path, cfg: CatalogConfig,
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
        units_note = cad.units_hint(float(np.linalg.norm(loaded.mesh.extents)), loaded.units,
                                    loaded.units_source)
        if units_note:
            log.warning("%s: %s", rel, units_note)
        mesh, notes, n_source = normalise(loaded.mesh, cfg)
        est = None
        if cfg.estimate_symmetry:
            est = estimator.estimate(mesh.vertices, mesh.faces, cfg)
        frame = _label_frame(mesh, loaded, label)
        if frame is not None:  # the label states its frame: it is the model frame
            if est is not None:
                frame_note = _frame_disagreement(frame, est)
                if frame_note:
                    notes.append(frame_note)
                    log.warning("%s: %s", rel, frame_note)
            realign(mesh, frame, cfg)
            notes.append("re-expressed in its labelled symmetry frame")
        elif est is not None and cfg.align_to_symmetry and not np.allclose(est.transform(),
                                                                         np.eye(4)):
            realign(mesh, est.transform(), cfg)
            notes.append("re-expressed in its symmetry frame")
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
    orders, source, sym_note = [1, 1, 1], "unlabelled (identity assumed)", ""
    if est is not None:
        orders, source, sym_note = est.orders_int, "estimated", est.note
    if label and "sym_orders" in label:
        labelled = symmetry.orders_to_ints(label["sym_orders"])
        symmetry.group(labelled)  # raises on an invalid hand label
        if est is not None and labelled != est.orders_int:
            sym_note = (f"hand label {labelled} disagrees with the estimate {est.orders_int}: "
                        f"the label is used; check the part or the label")
            log.warning("%s: %s", rel, sym_note)
        orders, source = labelled, "label"
    notes = loaded.notes + notes
    repaired = [n for n in notes if n.startswith(("repaired", "decimated", "dropped"))]
    to_model = mesh.metadata["to_model"] @ loaded.file_to_mesh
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
        mesh_path=mesh_rel, collision_path=coll_rel,
        sym_orders_estimated=est.orders_int if est is not None else [1, 1, 1],
        sym_residuals=json.dumps(est.residuals, sort_keys=True) if est is not None else "",
        sym_note=sym_note, source_to_model=[float(v) for v in to_model.ravel()],
        units_note=units_note)


def _label_frame(mesh, loaded, label: dict | None) -> np.ndarray | None:
    """The rigid 4x4 that takes the normalised mesh's coordinates to the label's symmetry
    frame (its `source_to_symmetry`, given in the file's coordinates and units), or None."""
    if not label or "source_to_symmetry" not in label:
        return None
    L = np.asarray(label["source_to_symmetry"], dtype=np.float64).reshape(4, 4)
    M = mesh.metadata["to_model"] @ loaded.file_to_mesh  # file -> the mesh now (scaled)
    if not np.allclose(L[:3, :3] @ L[:3, :3].T, np.eye(3), atol=1e-6) or np.linalg.det(L[:3, :3]) < 0:
        raise GeometryError("the source_to_symmetry of its label is not a rotation and a "
                            "translation (4x4 row-major, rows of the rotation = the frame's axes)")
    c = float(np.cbrt(np.linalg.det(M[:3, :3])))  # file units -> the mesh's (scaled) metres
    target = np.diag([c, c, c, 1.0]) @ L
    return target @ np.linalg.inv(M)


def _frame_disagreement(frame: np.ndarray, est) -> str:
    """A note when the labelled frame's axis of highest order is more than 2 degrees from the
    estimated one (either sign), for a model whose estimate has an axis."""
    if est.orders_int == [1, 1, 1]:
        return ""
    z_label = frame[:3, :3][2]
    z_est = est.transform()[:3, :3][2]
    angle = math.degrees(math.acos(min(1.0, abs(float(z_label @ z_est)))))
    if angle <= 2.0:
        return ""
    return (f"its labelled symmetry frame's Z axis is {angle:.1f} degrees from the estimated "
            f"one: the label's frame is used; check the part or the label")


def read_catalog(catalog_dir: str | Path) -> list[ModelRecord]:
    from ..store import parquet

    rows = parquet.read(Path(catalog_dir) / paths.MODELS)
    names = {f.name for f in dataclasses.fields(ModelRecord)}
    return [ModelRecord(**{k: v for k, v in r.items() if k in names}) for r in rows]


def estimate_catalog(catalog_dir: str | Path, cfg: CatalogConfig | None = None,
                     progress: bool = True) -> dict[str, tuple[ModelRecord, dict]]:
    """Re-estimate the symmetry of every usable model of a catalog from its mesh.

    Cached by mesh content and the symmetry settings under CATALOG_DIR/cache/symmetry/.
    Returns source path -> (record, {"orders", "note", "residuals", "seconds"}).
    """
    import trimesh
    from tqdm import tqdm

    cfg = cfg or CatalogConfig()
    out = Path(catalog_dir)
    settings = {k: v for k, v in dataclasses.asdict(cfg).items() if k.startswith("symmetry")}
    cache = out / "cache" / "symmetry"
    cache.mkdir(parents=True, exist_ok=True)
    result = {}
    recs = [r for r in read_catalog(out) if r.status == "ok"]
    for rec in tqdm(recs, desc="symmetry", unit="model", disable=not progress, leave=False):
        mesh_file = out / rec.mesh_path
        key = hashlib.sha256(f"{sha256_file(mesh_file)}\0{json.dumps(settings, sort_keys=True)}"
                             .encode()).hexdigest()[:24]
        path = cache / f"{key}.json"
        if path.exists():
            res = json.loads(path.read_text())
        else:
            m = trimesh.load(mesh_file, process=False)
            t = time.perf_counter()
            est = estimator.estimate(m.vertices, m.faces, cfg)
            res = {"orders": est.orders_int, "note": est.note, "residuals": est.residuals,
                   "seconds": round(time.perf_counter() - t, 3)}
            atomic_write_text(path, json.dumps(res, sort_keys=True))
        result[rec.source_path] = (rec, res)
    return result
