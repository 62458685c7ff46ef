"""The model catalog: `scenegen models ingest DIR --out CATALOG_DIR`, orchestrated here.

Every file under DIR becomes one record in CATALOG_DIR/models.parquet, `ok` or `rejected`
with a one-line reason. Usable models are normalised (metres, scaled by the configured
policy, cleaned, decimated above the face budget, expressed in the model frame of
docs/SCHEMA.md) and written to CATALOG_DIR/models/<model_id>.ply, with a PyBullet collision
shape in CATALOG_DIR/collision/<model_id>.obj. Each file is read in a supervised worker.

    discover.py     which files are candidate models
    labels.py       hand symmetry labels, checked
    cache.py        records cached by file content and ingest parameters
    obj_ids.py      the obj_id registry
    bop_models.py   a BOP model folder's ids and symmetries
    models_info.py  BOP's models_info.json
    records.py      ModelRecord, IngestResult, read_catalog
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import CatalogConfig
from ..errors import GeometryError, ModelLoadError
from ..posemath import symmetry
from ..store import ingest_plan as planned
from ..store import paths
from ..store.assets import mesh_digests
from ..store.hashing import sha256_file
from ..store.manifest import atomic_write_text
from . import cache, cad
from . import symmetry as estimator
from .bop_models import bop_folder
from .collision import build_collision
from .discover import discover
from .labels import load_labels, unmatched_labels
from .models_info import write_models_info
from .normalise import diameter, normalise, realign
from .obj_ids import OBJ_IDS, assign_obj_ids
from .records import IngestResult, ModelRecord, model_id_for

log = logging.getLogger(__name__)


def ingest(models_dir: str | Path, catalog_dir: str | Path, cfg: CatalogConfig | None = None,
           labels: Path | None = None, progress: bool = True,
           workers: int | None = 1, cache_from: Path | None = None,
           wait: bool = False) -> IngestResult:
    """Ingest every file under models_dir into catalog_dir; never stops on a bad file.

    `workers` > 1 (None: one per core) ingests files in that many processes; records keep
    the folder's order either way. `cache_from`: another catalog folder whose cache and
    obj_ids.json are read (its meshes linked or copied in), never written: a dry run's.
    The catalog folder's writer lock is held throughout (store/locks.py): a second writer
    is refused naming this one, or waits for it with `wait`.
    """
    from ..store import locks

    if not Path(models_dir).is_dir():
        raise ModelLoadError(Path(models_dir), "models folder does not exist")
    with locks.hold(catalog_dir, "scenegen models ingest", wait=wait):
        return _ingest(models_dir, catalog_dir, cfg, labels, progress, workers, cache_from)


def _ingest(models_dir, catalog_dir, cfg, labels, progress, workers, cache_from) -> IngestResult:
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
        cache.link_or_copy(Path(cache_from) / OBJ_IDS, out / OBJ_IDS)
    chunk_plan = planned.pending(out)
    if chunk_plan is not None:
        planned.refuse_other_options(chunk_plan, out,
                                     planned.options(root, dataclasses.asdict(cfg), labels))
    plan = _plan(root, out, cfg, labels, cache_from)
    before = _usable_before(out)
    cache_files = {k: c for k, _, c in plan.todo}
    for k, rec, transient in _run_all(plan.todo, plan.cfg, workers, progress):
        plan.records[k] = rec
        if transient is None:  # a file missing or changed while read: not its bytes' result
            atomic_write_text(cache_files[k], json.dumps(dataclasses.asdict(rec)))
    done = _merge(out, plan)
    if chunk_plan is not None:
        planned.mark_merged(out, chunk_plan)
    now = {r.source_path for r in done}
    usable = {r.model_id for r in done if r.status == "ok"}
    return IngestResult(records=done, seconds=time.perf_counter() - t0, cached=plan.cached,
                        catalog_dir=out, labels_unmatched=plan.unmatched,
                        removed=[v for s, v in sorted(before.items()) if s not in now],
                        added=len(usable - {m for _, m, _ in before.values()})
                        if before else 0)


def _usable_before(out: Path) -> dict[str, tuple[str, str, int]]:
    """source path -> (source path, model id, obj_id) of the usable models of OUT's
    models.parquet before this ingest (none when there is none, or it is unreadable)."""
    from ..errors import DamagedFileError
    from ..store import parquet

    try:
        rows = parquet.read(out / paths.MODELS, columns=["source_path", "model_id", "obj_id",
                                                         "status"])
    except (OSError, DamagedFileError):  # none yet, or unreadable: nothing to compare with
        return {}
    return {r["source_path"]: (r["source_path"], r["model_id"], int(r["obj_id"] or 0))
            for r in rows if r["status"] == "ok"}


@dataclass
class _Plan:
    """An ingest's files in order: the records known already (rejected before reading,
    duplicates, cached) and the jobs still to run, (index into records, job, cache file)."""

    cfg: CatalogConfig  # as read (a BOP model folder is in mm)
    params: dict
    records: list  # ModelRecord, or None where a job will fill it
    todo: list
    cached: int
    unmatched: list[str]  # hand labels that match no file
    bop_obj_ids: dict


def _labelled(root: Path, cfg: CatalogConfig, labels, hand: dict, found: list) -> tuple:
    """(config, hand labels, labels matching no file, the BOP folder or None): a BOP model
    folder is in mm and gives its symmetries as hand labels (yours win); ModelLoadError
    where no label matches a file."""
    unmatched = unmatched_labels(hand, [rel for rel, _, _ in found])
    if hand and len(unmatched) == len(hand):
        raise ModelLoadError(labels, f"none of its {len(hand)} labels matches a file under "
                                     f"{root} (keys are paths relative to the models folder): "
                                     + "; ".join(unmatched[:3]))
    bop = bop_folder(root)
    if bop is not None:
        cfg = dataclasses.replace(cfg, units="mm")
        hand = {**bop["labels"], **hand}
    return cfg, hand, unmatched, bop


def _plan(root: Path, out: Path, cfg: CatalogConfig, labels, cache_from) -> _Plan:
    hand = load_labels(labels)
    found = discover(root)
    cfg, hand, unmatched, bop = _labelled(root, cfg, labels, hand, found)
    from ..store.assets import SOURCES_CACHE, StatCache

    params = cache.params(cfg)
    stats = StatCache(out)  # the meshes of cached records checked against their digests
    sources = StatCache(out, SOURCES_CACHE)  # a file whose stat is unchanged is not hashed
    records: list[ModelRecord | None] = []
    todo: list[tuple[int, IngestJob, Path]] = []
    cached = 0
    first_of: dict[str, str] = {}  # sha256 -> the first file with those bytes
    for rel, path, reason in found:
        digest, refused = _source_digest(rel, path, reason, sources)
        if refused is not None:
            records.append(refused)
            continue
        if digest in first_of:  # the same geometry twice would be two models (and could sit
            records.append(_rejected(rel, digest, f"byte-identical to {first_of[digest]}, which "
                                                  f"is the model", status="duplicate"))
            continue  # on both sides of the object-disjoint split)
        first_of[digest] = rel
        label = hand.get(rel)
        cache_file = out / "cache" / f"{cache.key(params, rel, digest, label)}.json"
        rec = _cached(cache_file, out, cache_from, stats)
        if rec is not None:
            cached += 1
        else:
            todo.append((len(records), IngestJob(rel, str(path), digest, str(out),
                                                 dataclasses.asdict(cfg), label), cache_file))
        records.append(rec)
    stats.save()
    sources.retain(os.path.abspath(path) for _, path, reason in found if reason is None)
    sources.save()
    return _Plan(cfg, params, records, todo, cached, unmatched,
                 bop["obj_ids"] if bop is not None else {})


def _source_digest(rel: str, path, reason: str | None, sources) -> tuple:
    """(the file's sha256 through the source stat cache, None), or ("", its rejection):
    discovery refused it (`reason`) or it cannot be read."""
    if reason is not None:
        return "", _rejected(rel, "", reason)
    try:
        return sources.sha256(path), None
    except OSError as exc:
        return "", _rejected(rel, "", f"cannot be read ({exc.strerror or exc}); fix its "
                                      f"permissions (or restore it) and ingest again")


def _cached(cache_file: Path, out: Path, cache_from, stats=None) -> ModelRecord | None:
    """A file's record from this catalog's cache, or from `cache_from`'s (its mesh and
    collision files linked or copied over)."""
    rec = cache.from_cache(cache_file, out, stats)
    if rec is None and cache_from is not None:
        rec = cache.from_cache(Path(cache_from) / "cache" / cache_file.name, Path(cache_from),
                               write_back=False)
        if rec is not None and rec.status == "ok":
            for rel_file in (rec.mesh_path, rec.collision_path):
                cache.link_or_copy(Path(cache_from) / rel_file, out / rel_file)
    return rec


def _merge(out: Path, plan: _Plan) -> list[ModelRecord]:
    """obj_ids assigned (stably, obj_ids.json), models.parquet and models_info.json written."""
    from ..store import parquet

    done = assign_obj_ids(out, [r for r in plan.records if r is not None], plan.bop_obj_ids)
    parquet.write(out / paths.MODELS, [dataclasses.asdict(r) for r in done],
                  metadata={"catalog_params": plan.params})
    write_models_info(out, done)
    return done


def reject_models(result: IngestResult, reasons: dict[str, str]) -> IngestResult:
    """The catalog with models `reasons` names rejected for those reasons (a later per-model
    step, the depth views, failed on them): models.parquet and models_info.json rewritten;
    their obj_ids stay theirs in obj_ids.json (an id is never given to another model)."""
    from ..store import parquet

    if not reasons:
        return result
    out = result.catalog_dir
    records = [dataclasses.replace(r, status="rejected", reason=reasons[r.model_id])
               if r.model_id in reasons else r for r in result.records]
    meta = parquet.file_info(out / paths.MODELS)["metadata"]
    parquet.write(out / paths.MODELS, [dataclasses.asdict(r) for r in records],
                  metadata={"catalog_params": meta["catalog_params"]})
    write_models_info(out, records)
    return dataclasses.replace(result, records=records)


@dataclass(frozen=True)
class IngestJob:
    """What an ingest worker is sent (pickled to a spawned process): one file."""

    rel: str  # path relative to the models folder
    path: str
    digest: str  # sha256 of the file
    out: str  # the catalog folder
    cfg: dict  # CatalogConfig as a dict
    label: dict | None  # its hand label, if any


def _ingest_job(job: IngestJob) -> tuple[ModelRecord, str | None]:
    """(record, None), or (a rejection, why) where the file could not be read as planned:
    missing, unreadable, or with other bytes than the planned sha256 before or after its
    reader ran. Those are the file's state now, not its bytes' result: never cached, and
    never filed under the planned digest."""
    path = Path(job.path)
    why = _bytes_changed(path, job.digest)
    if why is None:
        rec = _ingest_one(job.rel, path, job.digest, Path(job.out), CatalogConfig(**job.cfg),
                          job.label)
        why = _bytes_changed(path, job.digest)
        if why is None:
            return rec, None
    return _rejected(job.rel, job.digest, why), why


def _bytes_changed(path: Path, digest: str) -> str | None:
    """Why `path` is not the planned file (missing, unreadable, other bytes), or None."""
    try:
        now = sha256_file(path)
    except OSError as exc:
        return (f"could not be read when its turn came ({exc.strerror or exc}); not cached: "
                f"restore it (or fix its permissions) and ingest again")
    if now != digest:
        return (f"its bytes changed after the ingest was planned (sha256 {digest[:12]} planned, "
                f"{now[:12]} now); not read: ingest again to read it as it is")
    return None


def _run_all(todo: list, cfg: CatalogConfig, workers: int | None, progress: bool):
    """(index, record, transient) for every job, each file read in a supervised worker
    process: a crash, hang or memory blow-up of a reader rejects that file only. `transient`:
    why the record is not the file's bytes' result (missing or changed, `_ingest_job`), or
    None."""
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
                rec = _rejected(job.rel, job.digest, f"the {fmt} reader failed: {res.reason}")
                # the file's state now, not its bytes' result (never cached): it is no longer
                # the planned regular file, or its reader ran out of time
                transient = _bytes_changed(Path(job.path), job.digest) or (
                    f"its reader {res.reason}; not cached: ingest again (a larger "
                    f"catalog.reader_timeout_s gives it longer)" if res.timed_out else None)
                res = (rec if transient is None else _rejected(job.rel, job.digest, transient),
                       transient)
            yield idx, *res
            bar.update(1)
    finally:
        bar.close()


def _rejected(rel: str, digest: str, reason: str, status: str = "rejected") -> ModelRecord:
    return ModelRecord(model_id=model_id_for(rel, digest), source_path=rel, sha256=digest,
                       format=cad.format_of(Path(rel)) or Path(rel).suffix.lstrip("."),
                       units="", units_source="", scale=0.0, scale_policy="", extents=[0.0] * 3,
                       diameter=0.0, n_faces_source=0, n_faces_render=0, n_hulls=0,
                       watertight=False, volume_m3=0.0, sym_orders=[1, 1, 1], sym_source="",
                       status=status, reason=reason)


def _unread(rel: str, path: Path, digest: str) -> ModelRecord | None:
    """The rejection of a file that is never opened: one that can carry code, or of an
    unknown extension; None for a readable format."""
    suffix = path.suffix.lower()
    if suffix in cad.CODE_EXTENSIONS:
        return _rejected(rel, digest, f"{suffix} files can carry code and are never opened; "
                                      f"export the model as STEP, STL, OBJ, PLY or GLB")
    if cad.format_of(path) is None:
        return _rejected(rel, digest, f"unknown extension {path.suffix!r} (readable: "
                                      f"{', '.join(sorted(cad.FORMATS))})")
    return None


def _ingest_one(rel: str, path: Path, digest: str, out: Path, cfg: CatalogConfig,
                label: dict | None) -> ModelRecord:
    refused = _unread(rel, path, digest)
    if refused is not None:
        return refused
    try:
        loaded, mesh, notes, n_source, est, units_note = _read(rel, path, cfg, label)
    except ModelLoadError as exc:
        return _rejected(rel, digest, exc.reason)
    except GeometryError as exc:
        return _rejected(rel, digest, str(exc))
    mid = model_id_for(rel, digest)
    mesh_rel, coll_rel = f"models/{mid}.ply", f"collision/{mid}.obj"
    mesh.export(out / mesh_rel)
    n_hulls, coll_note = build_collision(mesh, out / coll_rel, cfg)
    mesh_sha, coll_sha = mesh_digests(out, mesh_rel, coll_rel)
    if coll_note:
        notes.append(coll_note)
    orders, source, sym_note = _orders(rel, est, label)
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
        units_note=units_note, mesh_sha256=mesh_sha, collision_sha256=coll_sha)


def _read(rel: str, path: Path, cfg: CatalogConfig, label: dict | None):
    """The file read, repaired and scaled, its symmetry estimated, and re-expressed in its
    labelled or estimated symmetry frame: (loaded, mesh, notes, n_faces_source, estimate or
    None, units note). Raises ModelLoadError or GeometryError."""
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
    return loaded, mesh, notes, n_source, est, units_note


def _orders(rel: str, est, label: dict | None) -> tuple[list[int], str, str]:
    """The symmetry orders used, their source and a note: a hand label wins over the
    estimate (a disagreement is noted), an unlabelled, unestimated part is the identity."""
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
    return orders, source, sym_note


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
    estimated one (either sign), for a model whose estimate has an axis. Where the estimate
    has several axes of that order (D2's three half turns, a square key's), the label's Z
    may be any of them."""
    if est.orders_int == [1, 1, 1]:
        return ""
    z_label = frame[:3, :3][2]
    top = est.orders_int[2]
    axes = [a for a, o in zip(est.transform()[:3, :3], est.orders_int) if o == top]
    angle = min(math.degrees(math.acos(min(1.0, abs(float(z_label @ a))))) for a in axes)
    if angle <= 2.0:
        return ""
    return (f"its labelled symmetry frame's Z axis is {angle:.1f} degrees from the estimated "
            f"one: the label's frame is used; check the part or the label")
