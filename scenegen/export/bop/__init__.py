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

Where the work is: this module (the export's record, resume and loop), scenes.py (the
train_pbr folders, their images, masks and JSON files, the test targets), models.py
(models/ and models_eval/), params.py (the toolkit's dataset entry), coco.py (COCO
annotations, bop24 targets, dataset_info.json); toolkit/ what runs beside the toolkit.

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

from ...errors import UsageError
from ...stopping import pause_point
from ...store import paths
from ..publish import RECORD, read_record  # RECORD: which dataset DEST holds, what each scene came from
from . import coco as bop_coco
from .models import export_models
from .params import write_dataset_params
from .scenes import SPLIT, Folders, SceneWriter, images_per_scene, write_json, write_test_targets

log = logging.getLogger(__name__)

LAYOUT_VERSION = 2  # 1: one folder per scenegen scene, PNG by default




def frame_shards(source) -> list[dict]:
    """The status records of the complete shards that kept whole frames (the skeleton,
    publish.py, has judged every shard by the one completeness rule); UsageError when none
    did."""
    with_frames = [e for e in source.shards if paths.FRAMES in e.get("files", {})]
    if not with_frames:
        raise UsageError(f"{source.root}: built without whole frames (crops alone cannot make "
                         f"BOP images); build it with --set output.frames=true")
    return with_frames


def export_bop(dataset: str | Path, dest: str | Path, rgb_format: str = "jpg",
               progress: bool = True, force: bool = False, complete_only: bool = False,
               wait: bool = False) -> dict:
    """Write DEST as a BOP dataset (see the module doc); returns counts for the summary.

    Through the export skeleton (publish.py): only complete shards are exported, their
    bytes checked as they are read (`complete_only` leaves out the others instead of
    refusing, and the record lists them, "left_out"); DEST's writer lock is held
    throughout (a second export into DEST is refused naming this one, or waits with
    `wait`); the export is written in a folder of this process beside DEST, which starts
    from DEST's files (or from what a stopped export left) and is renamed to DEST at the
    end. DEST/scenegen_export.json records the dataset's identity and, per scene, the
    sha256 of the shard files it was written from: a scene is written again only when
    those changed, scenes the dataset no longer has are removed, and a DEST holding
    another dataset's export is refused unless `force`."""
    from ..publish import Exporter, publish

    dest = Path(dest)
    if rgb_format not in ("png", "jpg"):
        raise UsageError(f"--rgb {rgb_format}: png or jpg")

    def write(source, folder: Path) -> dict:
        shards = frame_shards(source)
        _sweep_temporaries(folder)
        rec = read_record(folder) or {}
        if rec.get("identity") != source.identity:  # (a DEST replaced with --force)
            rec = {}
        rec.setdefault("scenes", {})
        return _export(source, folder, dest, shards, rec, rgb_format, progress)

    return publish(dataset, dest, Exporter("bop", write, resumable=True, check=frame_shards),
                   force=force, wait=wait, complete_only=complete_only)


def _sweep_temporaries(dest: Path) -> None:
    """Temporary files an export stopped by SIGKILL (or a power cut) left: under DEST's
    writer lock no other export writes, so every one is garbage."""
    for tmp in dest.rglob(".*.tmp*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)


def _export(source, folder: Path, dest: Path, shards: list[dict], rec: dict,
            rgb_format: str, progress: bool) -> dict:
    """The export written into FOLDER (which becomes DEST)."""
    from tqdm import tqdm

    dataset, man = source.root, source.manifest
    per_scene = images_per_scene(man)
    _start_record(source, folder, rec, rgb_format, per_scene)
    records = export_models(source, folder, rec.setdefault("models", {}))
    writer = SceneWriter(source, records, rgb_format, per_scene)
    folders = Folders(folder / SPLIT, per_scene)
    counts = {"scenes": 0, "skipped": 0, "images": 0, "gt": 0, "removed": 0,
              "left_out": source.left_out}
    present: set[str] = set()
    for e in tqdm(shards, desc="export bop", unit="shard", disable=not progress):
        _export_shard(source, e, rec, writer, folders, counts, present)
        folders.flush()  # the folders' JSON files, then the record: a stopped export resumes
        write_json(folder / RECORD, rec)
    for key in sorted(set(rec["scenes"]) - present):  # scenes the dataset no longer has
        f = folders.of(int(key))
        f.drop(f.ids_of(int(key)))
        del rec["scenes"][key]
        counts["removed"] += 1
    folders.flush()
    if writer.camera is not None:
        write_json(folder / "camera.json", writer.camera)
    elif not (folder / "camera.json").exists():
        raise UsageError(f"{dataset}: no frames in its shards' frame tables")
    camera = writer.camera or json.loads((folder / "camera.json").read_text())
    obj_ids = sorted(int(r.obj_id) for r in records.values())
    name = dest.resolve().name
    counts["targets"] = write_test_targets(folder, folders)
    counts["targets_bop24"] = bop_coco.write_targets_bop24(folder, folders)
    counts["coco"] = bop_coco.write_coco(folders, name, obj_ids, rgb_format,
                                         (int(camera["width"]), int(camera["height"])))
    bop_coco.write_dataset_info(folder, folders, man, obj_ids, camera, rgb_format, name)
    counts["params"] = write_dataset_params(folder, folders, records, camera, rgb_format, dest)
    write_json(folder / RECORD, rec)
    return counts


def _start_record(source, folder: Path, rec: dict, rgb_format: str, per_scene: int) -> None:
    """The export record written first (a stopped export is this dataset's, and resumes);
    another grouping or image format than the record's drops every scene folder."""
    import shutil

    layout = {"version": LAYOUT_VERSION, "images_per_scene": per_scene, "rgb": rgb_format}
    if rec.get("layout") != layout:  # another grouping or image format: none of it stays
        shutil.rmtree(folder / SPLIT, ignore_errors=True)
        rec["scenes"] = {}
    rec.update({"format": "bop", "identity": source.identity,
                "dataset": str(source.root.resolve()),
                "config_hash": source.manifest.get("config_hash"), "layout": layout})
    rec.pop("rgb", None)  # (layout 1 kept it here)
    rec["left_out"] = source.left_out  # shards not complete, left out (--complete-only)
    rec["environments"] = source.environments()  # shards built elsewhere (--accept-environment)
    rec.setdefault("models", {})
    write_json(folder / RECORD, rec)
    pause_point("export-record")  # tests: stopped or raced here


def shard_scenes(source, e: dict) -> list[tuple[int, dict, list[dict]]]:
    """(scene index, spec, its frames) of each scene of shard `e` with frames, in scene
    order, read through the skeleton's `source` (the files' bytes checked)."""
    specs = {r["scene_index"]: json.loads(r["spec"])
             for r in source.rows(paths.SCENES, e, columns=["scene_index", "spec"])}
    by_scene: dict[int, list[dict]] = {}
    for f in source.rows(paths.FRAMES, e):
        by_scene.setdefault(f["scene_index"], []).append(f)
    return [(s, specs[s], frames) for s, frames in sorted(by_scene.items())]


def _export_shard(source, e: dict, rec: dict, writer, folders, counts: dict,
                  present: set[str]) -> None:
    """One shard's scenes written (a scene exported from the same shard files and complete
    is skipped); each scene's key added to `present`. The shard's files are read through
    the skeleton's `source` (their bytes checked against their digests)."""
    files = e["files"]
    origin = {"shard": e["index"], "frames": files[paths.FRAMES]["sha256"],
              "scenes": files[paths.SCENES]["sha256"]}
    for s_index, spec, frames in shard_scenes(source, e):
        key = f"{s_index:06d}"
        present.add(key)
        folder = folders.of(s_index)
        if rec["scenes"].get(key) == origin and folder.complete():
            counts["skipped"] += 1
            continue
        folder.drop(folder.ids_of(s_index))  # no file of an older export stays
        rec["scenes"].pop(key, None)
        images, gts = writer.write(folder, s_index, spec, frames)
        pause_point("export-scene")  # tests: stopped between a scene's files and the JSON
        rec["scenes"][key] = origin
        counts["scenes"] += 1
        counts["images"] += images
        counts["gt"] += gts
