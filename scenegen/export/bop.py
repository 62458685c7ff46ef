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

Resumable: a scene is done when its scene_gt_info.json exists (written last); a re-run
skips done scenes.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..store import paths
from ..store.manifest import atomic_write_text, read_manifest

log = logging.getLogger(__name__)

SPLIT = "train_pbr"


def _json(path: Path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=1, sort_keys=True) + "\n")


def frame_shards(dataset: Path) -> list[int]:
    """Indices of the complete shards that kept whole frames; UsageError when none did."""
    man = read_manifest(dataset)
    if man is None:
        raise UsageError(f"{dataset}: no manifest.json; is this a scenegen build output?")
    done = [e for e in man["shards"] if e.get("status") == "complete"]
    with_frames = [e["index"] for e in done if paths.FRAMES in e.get("files", {})]
    if not with_frames:
        raise UsageError(f"{dataset}: built without whole frames (crops alone cannot make BOP "
                         f"images); build it with --set output.frames=true")
    return with_frames


def export_models(dataset: Path, dest: Path) -> dict:
    """models/obj_OOOOOO.ply in mm and models_info.json; returns the usable catalog records
    by model_id (obj_id, mesh_path)."""
    import trimesh

    from ..catalog import read_catalog

    (dest / "models").mkdir(parents=True, exist_ok=True)
    records = {r.model_id: r for r in read_catalog(dataset) if r.status == "ok"}
    for r in records.values():
        target = dest / "models" / f"obj_{r.obj_id:06d}.ply"
        if not target.exists():
            mesh = trimesh.load(dataset / r.mesh_path, process=False)
            mesh.apply_scale(1000.0)  # metres -> millimetres
            tmp = target.with_name(f".{target.name}.tmp")
            mesh.export(tmp, file_type="ply")
            tmp.replace(target)
    info = json.loads((dataset / "models_info.json").read_text())
    _json(dest / "models" / "models_info.json", info)
    return records


def export_bop(dataset: str | Path, dest: str | Path, rgb_format: str = "png",
               progress: bool = True) -> dict:
    """Write DEST as a BOP dataset (see the module doc); returns counts for the summary."""
    from tqdm import tqdm

    from ..store import parquet

    dataset, dest = Path(dataset), Path(dest)
    shards = frame_shards(dataset)
    if rgb_format not in ("png", "jpg"):
        raise UsageError(f"--rgb {rgb_format}: png or jpg")
    scene = _SceneWriter(dataset, export_models(dataset, dest), rgb_format)
    counts = {"scenes": 0, "skipped": 0, "images": 0, "gt": 0}
    for index in tqdm(shards, desc="export bop", unit="shard", disable=not progress):
        specs = {r["scene_index"]: json.loads(r["spec"]) for r in parquet.read(
            paths.shard_path(dataset, paths.SCENES, index), columns=["scene_index", "spec"])}
        by_scene: dict[int, list[dict]] = {}
        for f in parquet.read(paths.shard_path(dataset, paths.FRAMES, index)):
            by_scene.setdefault(f["scene_index"], []).append(f)
        for s_index, frames in sorted(by_scene.items()):
            folder = dest / SPLIT / f"{s_index:06d}"
            if (folder / "scene_gt_info.json").exists():
                counts["skipped"] += 1
                continue
            images, gts = scene.write(folder, specs[s_index], frames)
            counts["scenes"] += 1
            counts["images"] += images
            counts["gt"] += gts
    if scene.camera is not None:
        _json(dest / "camera.json", scene.camera)
    elif not (dest / "camera.json").exists():
        raise UsageError(f"{dataset}: no frames in its shards' frame tables")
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
