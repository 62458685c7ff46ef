"""`scenegen export bop DATASET DEST`: a scenegen dataset built with whole frames
(`output.frames = true`) as a BOP dataset, the format of thodan/bop_toolkit
(docs/bop_datasets_format.md there), field by field:

    DEST/camera.json                       cx, cy, fx, fy, width, height, depth_scale
    DEST/models/obj_OOOOOO.ply             the catalog's meshes in millimetres, model frame
    DEST/models/models_info.json           diameter, min_*, size_* (mm), symmetries_*
    DEST/train_pbr/SSSSSS/                 one BOP scene per scenegen scene (S = scene_index)
        scene_camera.json                  per image: cam_K, depth_scale, cam_R_w2c, cam_t_w2c (mm)
        scene_gt.json                      per image: [{obj_id, cam_R_m2c, cam_t_m2c (mm)}]
        scene_gt_info.json                 per image: [{bbox_obj, bbox_visib, px_count_all,
                                           px_count_valid, px_count_visib, visib_fract}]
        rgb/IIIIII.png (or .jpg)           I = the camera's index in the scene
        depth/IIIIII.png                   uint16, mm = value * depth_scale
        mask/IIIIII_GGGGGG.png             whole silhouette within the image, 0 / 255
        mask_visib/IIIIII_GGGGGG.png       visible pixels, 0 / 255 (G = the object's gt index)

Differences from the toolkit's own `calc_gt_info.py`, and why: `mask_visib` is the rendered
instance pass (exact per pixel), not a depth comparison with a 15 mm tolerance; the whole
silhouette is the mesh rasterised at pixel centres on a canvas three times the image (as the
toolkit's renderer does), joined with the visible mask. Poses, boxes and counts otherwise
follow its definitions (boxes [x, y, x_max - x_min, y_max - y_min], -1 when not visible).

Resumable and exact: DEST/scenegen_export.json records which dataset DEST holds and the
sha256 of the shard files each scene was written from; a re-run skips a scene whose
scene_gt_info.json (written last) exists and whose sources are unchanged, writes again the
scenes of a rebuilt shard, removes scenes the dataset no longer has, and refuses a DEST
that holds another dataset's export (or files that are no export) unless --force.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from ..errors import DamagedFileError, UsageError
from ..store import paths
from ..store.manifest import atomic_write_text, read_manifest

log = logging.getLogger(__name__)

SPLIT = "train_pbr"


def _json(path: Path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=1, sort_keys=True) + "\n")


RECORD = "scenegen_export.json"  # in DEST: which dataset it holds and what each scene came from


def frame_shards(dataset: Path) -> tuple[dict, list[dict]]:
    """(manifest, the complete shards that kept whole frames, each checked against the
    manifest: a missing or changed frames or scenes file is one line naming it); UsageError
    when no shard kept frames."""
    from ..store.manifest import shard_files_problem

    man = read_manifest(dataset)
    if man is None:
        raise UsageError(f"{dataset}: no manifest.json; is this a scenegen build output?")
    done = [e for e in man["shards"] if e.get("status") == "complete"]
    with_frames = [e for e in done if paths.FRAMES in e.get("files", {})]
    if not with_frames:
        raise UsageError(f"{dataset}: built without whole frames (crops alone cannot make BOP "
                         f"images); build it with --set output.frames=true")
    for e in with_frames:
        problem = shard_files_problem(dataset, e)
        if problem is not None:
            raise DamagedFileError(f"{dataset}/{problem}: nothing exported from it; re-run the "
                                   f"build command (it rebuilds the shard), then export again")
    return man, with_frames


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

    from ..store.manifest import read_json

    rec_path = dest / RECORD
    rec = None
    if rec_path.exists():
        rec = read_json(rec_path, "the export record", "delete DEST or export with --force")
    elif dest.exists() and any(dest.iterdir()):
        if not force:
            raise UsageError(f"{dest}: holds files that are not a scenegen export; give an empty "
                             f"or new DEST, or --force to replace its BOP folders")
    if rec is not None and rec.get("identity") != identity and not force:
        raise UsageError(f"{dest}: holds the export of another dataset ({rec.get('dataset')}, "
                         f"config {rec.get('config_hash')}); give another DEST, or --force to "
                         f"replace it with {dataset}")
    if force and (rec is None or rec.get("identity") != identity):
        for sub in (SPLIT, "models"):
            shutil.rmtree(dest / sub, ignore_errors=True)
        for name in ("camera.json", RECORD):
            (dest / name).unlink(missing_ok=True)
        rec = None
    return rec or {"scenes": {}}


def export_models(dataset: Path, dest: Path, done: dict) -> dict:
    """models/obj_OOOOOO.ply in mm and models_info.json; returns the usable catalog records
    by model_id (obj_id, mesh_path). A model whose catalog entry changed since `done` (the
    export record's fingerprints by obj_id) is written again, and meshes of obj ids the
    catalog no longer holds are removed."""
    import dataclasses

    import trimesh

    from ..catalog import read_catalog
    from ..store.built_from import model_fingerprint

    (dest / "models").mkdir(parents=True, exist_ok=True)
    records = {r.model_id: r for r in read_catalog(dataset) if r.status == "ok"}
    prints = {}
    for r in records.values():
        fp = model_fingerprint(dataclasses.asdict(r))
        prints[str(r.obj_id)] = fp
        target = dest / "models" / f"obj_{r.obj_id:06d}.ply"
        if not target.exists() or done.get(str(r.obj_id)) != fp:
            mesh = trimesh.load(dataset / r.mesh_path, process=False)
            mesh.apply_scale(1000.0)  # metres -> millimetres
            tmp = target.with_name(f".{target.name}.tmp")
            mesh.export(tmp, file_type="ply")
            tmp.replace(target)
    for old in (dest / "models").glob("obj_*.ply"):
        if old.stem.removeprefix("obj_").lstrip("0") not in prints:
            old.unlink()
    info = json.loads((dataset / "models_info.json").read_text())
    _json(dest / "models" / "models_info.json", info)
    done.clear()
    done.update(prints)
    return records


def export_bop(dataset: str | Path, dest: str | Path, rgb_format: str = "png",
               progress: bool = True, force: bool = False) -> dict:
    """Write DEST as a BOP dataset (see the module doc); returns counts for the summary.

    DEST/scenegen_export.json records the dataset's identity and, per scene, the sha256 of
    the shard files it was written from: a re-run skips a scene only when those are
    unchanged (a rebuilt shard's scenes are written again), removes scenes the dataset no
    longer has, and refuses a DEST holding another dataset's export unless `force`."""
    import shutil

    from tqdm import tqdm

    from ..store import parquet

    dataset, dest = Path(dataset), Path(dest)
    if rgb_format not in ("png", "jpg"):
        raise UsageError(f"--rgb {rgb_format}: png or jpg")
    man, shards = frame_shards(dataset)
    identity = dataset_identity(dataset, man)
    rec = _read_record(dest, identity, dataset, force)
    rec.update({"identity": identity, "dataset": str(dataset.resolve()),
                "config_hash": man.get("config_hash")})
    if rec.get("rgb", rgb_format) != rgb_format:  # the other format's images would stay
        rec["scenes"] = {}
    rec["rgb"] = rgb_format
    models_done = rec.setdefault("models", {})
    scene = _SceneWriter(dataset, export_models(dataset, dest, models_done), rgb_format)
    counts = {"scenes": 0, "skipped": 0, "images": 0, "gt": 0, "removed": 0}
    present: set[str] = set()
    for e in tqdm(shards, desc="export bop", unit="shard", disable=not progress):
        index, files = e["index"], e["files"]
        source = {"shard": index, "frames": files[paths.FRAMES]["sha256"],
                  "scenes": files[paths.SCENES]["sha256"], "rgb": rgb_format}
        specs = {r["scene_index"]: json.loads(r["spec"]) for r in parquet.read(
            paths.shard_path(dataset, paths.SCENES, index), columns=["scene_index", "spec"])}
        by_scene: dict[int, list[dict]] = {}
        for f in parquet.read(paths.shard_path(dataset, paths.FRAMES, index)):
            by_scene.setdefault(f["scene_index"], []).append(f)
        for s_index, frames in sorted(by_scene.items()):
            key = f"{s_index:06d}"
            present.add(key)
            folder = dest / SPLIT / key
            if (folder / "scene_gt_info.json").exists() and rec["scenes"].get(key) == source:
                counts["skipped"] += 1
                continue
            shutil.rmtree(folder, ignore_errors=True)  # no file of an older export stays
            rec["scenes"].pop(key, None)
            images, gts = scene.write(folder, specs[s_index], frames)
            rec["scenes"][key] = source
            counts["scenes"] += 1
            counts["images"] += images
            counts["gt"] += gts
        _json(dest / RECORD, rec)  # after each shard: a stopped export resumes
    for key in sorted(set(rec["scenes"]) - present):  # scenes the dataset no longer has
        shutil.rmtree(dest / SPLIT / key, ignore_errors=True)
        del rec["scenes"][key]
        counts["removed"] += 1
    if scene.camera is not None:
        _json(dest / "camera.json", scene.camera)
    elif not (dest / "camera.json").exists():
        raise UsageError(f"{dataset}: no frames in its shards' frame tables")
    _json(dest / RECORD, rec)
    return counts


class _SceneWriter:
    """One BOP scene folder from a scenegen scene's spec and its whole frames."""

    def __init__(self, dataset: Path, records: dict, rgb_format: str):
        self.dataset, self.records, self.ext = dataset, records, rgb_format
        self.meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.camera: dict | None = None  # camera.json, from the first frame written

    def write(self, folder: Path, spec: dict, frames: list[dict]) -> tuple[int, int]:
        """Images, masks and the three JSON files (scene_gt_info.json last: the scene is done
        when it exists); returns (images, object instances)."""
        from ..store.images import decode_array

        for sub in ("rgb", "depth", "mask", "mask_visib"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        cams = {c["index"]: c for c in spec["cameras"]}
        scene_camera, scene_gt, scene_gt_info = {}, {}, {}
        for f in sorted(frames, key=lambda f: f["camera_index"]):
            im_id, cam = f["camera_index"], cams[f["camera_index"]]
            depth, instance = decode_array(f["depth"]), decode_array(f["instance"])
            scene_camera[str(im_id)] = self._image(folder, f, cam, decode_array(f["rgb"]), depth)
            scene_gt[str(im_id)], scene_gt_info[str(im_id)] = [], []
            for gt_id, obj in enumerate(spec["objects"]):
                gt, info, whole, visible = self._object(obj, cam, depth, instance)
                scene_gt[str(im_id)].append(gt)
                scene_gt_info[str(im_id)].append(info)
                name = f"{im_id:06d}_{gt_id:06d}.png"
                _png(folder / "mask" / name, whole.astype(np.uint8) * 255)
                _png(folder / "mask_visib" / name, visible.astype(np.uint8) * 255)
        _json(folder / "scene_camera.json", scene_camera)
        _json(folder / "scene_gt.json", scene_gt)
        _json(folder / "scene_gt_info.json", scene_gt_info)
        return len(scene_camera), sum(len(v) for v in scene_gt.values())

    def _image(self, folder: Path, f: dict, cam: dict, rgb: np.ndarray, depth: np.ndarray) -> dict:
        """rgb/ and depth/ of one camera; returns its scene_camera.json entry."""
        import cv2

        from ..scene.cameras import camera_arrays

        K, R_wc, t_wc = camera_arrays(cam)
        im_id = f["camera_index"]
        params = [cv2.IMWRITE_JPEG_QUALITY, 95] if self.ext == "jpg" else []
        _png(folder / "rgb" / f"{im_id:06d}.{self.ext}", rgb[:, :, ::-1], params)
        _png(folder / "depth" / f"{im_id:06d}.png", depth)  # uint16: mm = value * depth_scale
        if self.camera is None:
            self.camera = {"cx": float(K[0, 2]), "cy": float(K[1, 2]), "fx": float(K[0, 0]),
                           "fy": float(K[1, 1]), "width": f["width"], "height": f["height"],
                           "depth_scale": float(f["depth_scale_mm"])}
        return {"cam_K": K.ravel().tolist(), "depth_scale": float(f["depth_scale_mm"]),
                "cam_R_w2c": R_wc.ravel().tolist(), "cam_t_w2c": (t_wc * 1000.0).tolist()}

    def _object(self, obj: dict, cam: dict, depth: np.ndarray, instance: np.ndarray):
        """(scene_gt entry, scene_gt_info entry, whole silhouette, visible mask) of one object
        in one image, in BOP's definitions (millimetres; -1 boxes when not visible)."""
        import trimesh

        from ..crops import crop
        from ..scene.cameras import camera_arrays
        from ..scene.spec import model_to_camera

        mid = obj["model_id"]
        if mid not in self.meshes:
            m = trimesh.load(self.dataset / self.records[mid].mesh_path, process=False)
            self.meshes[mid] = (np.asarray(m.vertices), np.asarray(m.faces))
        K = camera_arrays(cam)[0]
        W, H = cam["width"], cam["height"]
        R, t = model_to_camera(obj, cam)
        visible = instance == obj["instance_index"] + 1
        amodal, _ = crop.amodal_mask(*self.meshes[mid], K, R, t, W, H, pad=(W, H))
        vis = crop.visibility(visible, amodal, pad=(W, H))
        whole = amodal[H:2 * H, W:2 * W] | visible
        seen = vis["px_count_visib"] > 0
        gt = {"obj_id": int(self.records[mid].obj_id), "cam_R_m2c": R.ravel().tolist(),
              "cam_t_m2c": (t * 1000.0).tolist()}
        info = {"bbox_obj": vis["bbox_obj"] if seen else [-1, -1, -1, -1],
                "bbox_visib": vis["bbox_visib"] if seen else [-1, -1, -1, -1],
                "px_count_all": vis["px_count_all"],
                "px_count_valid": int((depth[whole] > 0).sum()),
                "px_count_visib": vis["px_count_visib"], "visib_fract": vis["visib_fract"]}
        return gt, info, whole, visible


def _png(path: Path, img: np.ndarray, params=()) -> None:
    """An image file (PNG or JPEG by the name), or an error that names it."""
    import cv2

    if not cv2.imwrite(str(path), img, list(params)):
        raise OSError(f"{path}: could not be written")
