"""`scenegen export bop DATASET DEST`: a scenegen dataset built with whole frames
(`output.frames = true`) as a BOP dataset, the format of thodan/bop_toolkit
(docs/bop_datasets_format.md there), field by field:

    DEST/camera.json                       cx, cy, fx, fy, width, height, depth_scale
    DEST/models/obj_OOOOOO.ply             the catalog's meshes in millimetres, model frame
    DEST/models/models_info.json           diameter, min_*, size_* (mm), symmetries_*
    DEST/models_eval/                      the same meshes with vertices about every 1/60
                                           of the diameter (the errors use the vertices)
    DEST/test_targets_bop19.json           per image, each obj_id at least 10 % visible
    DEST/bop_dataset_params.py             the dataset's dataset_params entry (below): a
    DEST/bop_dataset_params.json           fixed loader and this export's values
    DEST/train_pbr/SSSSSS/                 up to 1,000 images a folder, as BOP's train_pbr:
                                           scenegen scene s in folder s // Q, its camera c
                                           at im_id (s % Q) * P + c (P cameras a scene,
                                           Q = 1000 // P scenes a folder)
        scene_camera.json                  per image: cam_K, depth_scale, cam_R_w2c, cam_t_w2c (mm)
        scene_gt.json                      per image: [{obj_id, cam_R_m2c, cam_t_m2c (mm)}]
        scene_gt_info.json                 per image: [{bbox_obj, bbox_visib, px_count_all,
                                           px_count_valid, px_count_visib, visib_fract}]
        rgb/IIIIII.jpg (or .png, --rgb)    JPEG at quality 95, as BOP's PBR splits
        depth/IIIIII.png                   uint16, mm = value * depth_scale
        mask/IIIIII_GGGGGG.png             whole silhouette within the image, 0 / 255
        mask_visib/IIIIII_GGGGGG.png       visible pixels, 0 / 255 (G = the object's gt index)

The toolkit knows a dataset by its entry in bop_toolkit_lib/dataset_params.py (object ids,
symmetric ids, scene ids, image size, depth range...). The export writes that entry for
itself, as data (bop_dataset_params.json, named by DEST's folder name) read by a fixed
loader (bop_dataset_params.py, the same file in every export), and prints the two lines
that register it at the end of the toolkit's dataset_params.py.

Where the work is: this module (the export's record, resume and loop), bop_scenes.py (the
train_pbr folders, their images, masks and JSON files, the test targets), bop_models.py
(models/ and models_eval/), bop_params.py (the toolkit's dataset entry).

Pixel centres: cam_K puts them at integer coordinates (cx = (W - 1) / 2 for a centred
camera), as OpenCV and BlenderProc do. The toolkit's own renderer samples half a pixel off
that, so a mask it renders from these poses differs from mask/ by about half a pixel along
its edges (its calc_gt_masks.py or VSD see that much; the poses themselves are exact).

Differences from the toolkit's own `calc_gt_info.py`, and why: `mask_visib` is the rendered
instance pass (exact per pixel), not a depth comparison with a 15 mm tolerance; the whole
silhouette is the mesh rasterised at pixel centres on a canvas three times the image (as the
toolkit's renderer does), joined with the visible mask. Poses, boxes and counts otherwise
follow its definitions (boxes [x, y, x_max - x_min, y_max - y_min], -1 when not visible).

Resumable and exact: DEST/scenegen_export.json records which dataset DEST holds and the
sha256 of the shard files each scene was written from; a re-run skips a scene whose
folder's scene_gt_info.json (written last) exists and whose sources are unchanged, writes
again the scenes of a rebuilt shard (only their images and entries in a shared folder),
removes scenes the dataset no longer has, and refuses a DEST that holds another dataset's
export (or files that are no export) unless --force.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ..errors import DamagedFileError, UsageError
from ..stopping import pause_point
from ..store import paths
from ..store.manifest import read_manifest
from . import bop_coco
from .bop_models import export_models
from .bop_params import PARAMS, PARAMS_JSON, write_dataset_params
from .bop_scenes import SPLIT, Folders, SceneWriter, images_per_scene, write_json, write_test_targets

log = logging.getLogger(__name__)

LAYOUT_VERSION = 2  # 1: one folder per scenegen scene, PNG by default


RECORD = "scenegen_export.json"  # in DEST: which dataset it holds and what each scene came from


def frame_shards(dataset: Path, complete_only: bool = False) -> tuple[dict, list[dict], list[str]]:
    """(manifest, the status records of the complete shards that kept whole frames, one line
    for each shard left out). Every planned shard is judged by the one completeness rule
    (store/complete.py `judge`: config, catalog stamp, bytes), as `status` and the reader
    judge it: a stale, corrupt or unfinished shard refuses the export in one line naming
    it and the fix, unless `complete_only` (then it is left out, and listed). UsageError
    when no shard kept frames."""
    from ..store import complete

    man = read_manifest(dataset)
    if man is None:
        raise UsageError(f"{dataset}: no manifest.json; is this a scenegen build output?")
    verdicts = complete.judge(dataset)
    left_out = [v.line() for v in verdicts if v.state != "complete"]
    if left_out and not complete_only:
        wrong = [v for v in verdicts if v.state in ("stale", "corrupt")]
        first = (wrong or [v for v in verdicts if v.state != "complete"])[0]
        cls = DamagedFileError if wrong else UsageError
        raise cls(f"{dataset}: {len(left_out)} of {len(verdicts)} shards are not complete "
                  f"({first.line()}{'; ...' if len(left_out) > 1 else ''}); nothing exported: "
                  f"re-run the build command (it rebuilds them), then export again; or export "
                  f"what is complete with --complete-only (the export record lists what it "
                  f"leaves out)")
    done = [v.record for v in verdicts if v.state == "complete"]
    with_frames = [e for e in done if paths.FRAMES in e.get("files", {})]
    if not with_frames:
        if not done and left_out:
            raise UsageError(f"{dataset}: no shard is complete ({left_out[0]}); nothing to "
                             f"export: re-run the build command, then export again")
        raise UsageError(f"{dataset}: built without whole frames (crops alone cannot make BOP "
                         f"images); build it with --set output.frames=true")
    return man, with_frames, left_out


def dataset_identity(dataset: Path, man: dict) -> str:
    """What makes two builds the same dataset: the config hash and the catalog's fingerprints
    (a build with more scenes of the same recipe is the same dataset, grown)."""
    import hashlib

    from ..store import parquet
    from ..store.built_from import CatalogState

    cat = CatalogState(parquet.read(dataset / paths.MODELS))
    blob = json.dumps({"config_hash": man.get("config_hash"), "models": cat.pool,
                       "prints": cat.prints}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _read_record(dest: Path, identity: str, dataset: Path, force: bool) -> dict:
    """DEST's export record; refuses (UsageError) a DEST that holds another dataset's export
    or files that are not an export at all, unless `force` (then DEST's export is removed)."""
    import shutil

    from ..store import locks
    from ..store.manifest import read_json

    rec_path = dest / RECORD
    rec = None
    if rec_path.exists():
        rec = read_json(rec_path, "the export record", "delete DEST or export with --force")
    elif dest.exists() and any(p.name not in locks.LOCK_FILES for p in dest.iterdir()):
        if not force:
            raise UsageError(f"{dest}: holds files that are not a scenegen export; give an empty "
                             f"or new DEST, or --force to replace its BOP folders")
    if rec is not None and rec.get("identity") != identity and not force:
        raise UsageError(f"{dest}: holds the export of another dataset ({rec.get('dataset')}, "
                         f"config {rec.get('config_hash')}); give another DEST, or --force to "
                         f"replace it with {dataset}")
    if force and (rec is None or rec.get("identity") != identity):
        for sub in (SPLIT, "models", "models_eval"):
            shutil.rmtree(dest / sub, ignore_errors=True)
        for name in ("camera.json", "test_targets_bop19.json", PARAMS, PARAMS_JSON, RECORD):
            (dest / name).unlink(missing_ok=True)
        rec = None
    return rec or {"scenes": {}}


def export_bop(dataset: str | Path, dest: str | Path, rgb_format: str = "jpg",
               progress: bool = True, force: bool = False, complete_only: bool = False,
               wait: bool = False) -> dict:
    """Write DEST as a BOP dataset (see the module doc); returns counts for the summary.

    DEST/scenegen_export.json records the dataset's identity and, per scene, the sha256 of
    the shard files it was written from: a re-run skips a scene only when those are
    unchanged (a rebuilt shard's scenes are written again), removes scenes the dataset no
    longer has, and refuses a DEST holding another dataset's export unless `force`.

    Only complete shards are exported (`frame_shards`); `complete_only` leaves out the
    others instead of refusing, and the record lists them ("left_out"). DEST's writer lock
    is held throughout (a second export into it is refused naming this one, or waits with
    `wait`); the record is written before anything else, and every file under a temporary
    name of this process renamed into place, so a stopped export (any signal, a full disk)
    resumes when run again."""
    from ..store import locks

    dataset, dest = Path(dataset), Path(dest)
    if rgb_format not in ("png", "jpg"):
        raise UsageError(f"--rgb {rgb_format}: png or jpg")
    from ..store.complete import refuse_if_converting

    refuse_if_converting(dataset, "export bop")
    man, shards, left_out = frame_shards(dataset, complete_only)
    identity = dataset_identity(dataset, man)
    with locks.hold(dest, "scenegen export bop", wait=wait):
        _sweep_temporaries(dest)
        rec = _read_record(dest, identity, dataset, force)
        return _export(dataset, dest, man, shards, left_out, identity, rec, rgb_format,
                       progress)


def _sweep_temporaries(dest: Path) -> None:
    """Temporary files an export stopped by SIGKILL (or a power cut) left: under DEST's
    writer lock no other export writes, so every one is garbage."""
    for tmp in dest.rglob(".*.tmp*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)


def _export(dataset: Path, dest: Path, man: dict, shards: list[dict], left_out: list[str],
            identity: str, rec: dict, rgb_format: str, progress: bool) -> dict:
    from tqdm import tqdm

    per_scene = images_per_scene(man)
    _start_record(dataset, dest, man, rec, identity, left_out, rgb_format, per_scene)
    records = export_models(dataset, dest, rec.setdefault("models", {}))
    writer = SceneWriter(dataset, records, rgb_format, per_scene)
    folders = Folders(dest / SPLIT, per_scene)
    counts = {"scenes": 0, "skipped": 0, "images": 0, "gt": 0, "removed": 0,
              "left_out": left_out}
    present: set[str] = set()
    for e in tqdm(shards, desc="export bop", unit="shard", disable=not progress):
        _export_shard(dataset, e, rec, writer, folders, counts, present)
        folders.flush()  # the folders' JSON files, then the record: a stopped export resumes
        write_json(dest / RECORD, rec)
    for key in sorted(set(rec["scenes"]) - present):  # scenes the dataset no longer has
        folder = folders.of(int(key))
        folder.drop(folder.ids_of(int(key)))
        del rec["scenes"][key]
        counts["removed"] += 1
    folders.flush()
    if writer.camera is not None:
        write_json(dest / "camera.json", writer.camera)
    elif not (dest / "camera.json").exists():
        raise UsageError(f"{dataset}: no frames in its shards' frame tables")
    camera = writer.camera or json.loads((dest / "camera.json").read_text())
    obj_ids = sorted(int(r.obj_id) for r in records.values())
    counts["targets"] = write_test_targets(dest, folders)
    counts["targets_bop24"] = bop_coco.write_targets_bop24(dest, folders)
    counts["coco"] = bop_coco.write_coco(folders, dest.resolve().name, obj_ids, rgb_format,
                                         (int(camera["width"]), int(camera["height"])))
    bop_coco.write_dataset_info(dest, folders, man, obj_ids, camera, rgb_format)
    counts["params"] = write_dataset_params(dest, folders, records, camera, rgb_format)
    write_json(dest / RECORD, rec)
    return counts


def _start_record(dataset: Path, dest: Path, man: dict, rec: dict, identity: str,
                  left_out: list[str], rgb_format: str, per_scene: int) -> None:
    """The export record written first (a stopped export is this dataset's, and resumes);
    another grouping or image format than the record's drops every scene folder."""
    import shutil

    layout = {"version": LAYOUT_VERSION, "images_per_scene": per_scene, "rgb": rgb_format}
    if rec.get("layout") != layout:  # another grouping or image format: none of it stays
        shutil.rmtree(dest / SPLIT, ignore_errors=True)
        rec["scenes"] = {}
    rec.update({"identity": identity, "dataset": str(dataset.resolve()),
                "config_hash": man.get("config_hash"), "layout": layout})
    rec.pop("rgb", None)  # (layout 1 kept it here)
    rec["left_out"] = left_out  # shards not complete, left out (--complete-only)
    rec.setdefault("models", {})
    write_json(dest / RECORD, rec)
    pause_point("export-record")  # tests: stopped or raced here


def _export_shard(dataset: Path, e: dict, rec: dict, writer, folders, counts: dict,
                  present: set[str]) -> None:
    """One shard's scenes written (a scene exported from the same shard files and complete
    is skipped); each scene's key added to `present`."""
    from ..store import parquet

    index, files = e["index"], e["files"]
    source = {"shard": index, "frames": files[paths.FRAMES]["sha256"],
              "scenes": files[paths.SCENES]["sha256"]}
    specs = {r["scene_index"]: json.loads(r["spec"]) for r in parquet.read(
        paths.shard_path(dataset, paths.SCENES, index), columns=["scene_index", "spec"])}
    by_scene: dict[int, list[dict]] = {}
    for f in parquet.read(paths.shard_path(dataset, paths.FRAMES, index)):
        by_scene.setdefault(f["scene_index"], []).append(f)
    for s_index, frames in sorted(by_scene.items()):
        key = f"{s_index:06d}"
        present.add(key)
        folder = folders.of(s_index)
        if rec["scenes"].get(key) == source and folder.complete():
            counts["skipped"] += 1
            continue
        folder.drop(folder.ids_of(s_index))  # no file of an older export stays
        rec["scenes"].pop(key, None)
        images, gts = writer.write(folder, s_index, specs[s_index], frames)
        pause_point("export-scene")  # tests: stopped between a scene's files and the JSON
        rec["scenes"][key] = source
        counts["scenes"] += 1
        counts["images"] += images
        counts["gt"] += gts
