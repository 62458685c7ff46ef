"""`scenegen export bop DATASET DEST`: a scenegen dataset built with whole frames
(`output.frames = true`) as a BOP dataset, the format of thodan/bop_toolkit
(docs/bop_datasets_format.md there), field by field:

    DEST/camera.json                       cx, cy, fx, fy, width, height, depth_scale
    DEST/models/obj_OOOOOO.ply             the catalog's meshes in millimetres, model frame
    DEST/models/models_info.json           diameter, min_*, size_* (mm), symmetries_*
    DEST/models_eval/                      the same meshes with vertices about every 1/60
                                           of the diameter (the errors use the vertices)
    DEST/test_targets_bop19.json           per image, each obj_id at least 10 % visible
    DEST/bop_dataset_params.py             the dataset's dataset_params entry (below)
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
itself (bop_dataset_params.py, named by DEST's folder name) and prints the two lines that
register it at the end of the toolkit's dataset_params.py.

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

import numpy as np

from ..errors import DamagedFileError, UsageError
from ..stopping import pause_point
from ..store import paths
from ..store.manifest import atomic_write_bytes, atomic_write_text, read_manifest

log = logging.getLogger(__name__)

SPLIT = "train_pbr"
IMAGES_PER_FOLDER = 1000  # as BOP's own train_pbr groups its images
LAYOUT_VERSION = 2  # 1: one folder per scenegen scene, PNG by default


def _json(path: Path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=1, sort_keys=True) + "\n")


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
        for name in ("camera.json", "test_targets_bop19.json", PARAMS, RECORD):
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
    (dest / "models_eval").mkdir(parents=True, exist_ok=True)
    records = {r.model_id: r for r in read_catalog(dataset) if r.status == "ok"}
    info = json.loads((dataset / "models_info.json").read_text())
    prints = {}
    for r in records.values():
        fp = model_fingerprint(dataclasses.asdict(r))
        prints[str(r.obj_id)] = fp
        target = dest / "models" / f"obj_{r.obj_id:06d}.ply"
        if not target.exists() or done.get(str(r.obj_id)) != fp:
            mesh = trimesh.load(dataset / r.mesh_path, process=False)
            mesh.apply_scale(1000.0)  # metres -> millimetres
            atomic_write_bytes(target, mesh.export(file_type="ply"))
        evaluated = dest / "models_eval" / target.name
        if not evaluated.exists() or done.get(str(r.obj_id)) != fp:
            _write_eval_model(target, evaluated, info[str(r.obj_id)]["diameter"])
    for sub in ("models", "models_eval"):
        for old in (dest / sub).glob("obj_*.ply"):
            if old.stem.removeprefix("obj_").lstrip("0") not in prints:
                old.unlink()
    _json(dest / "models" / "models_info.json", info)
    _json(dest / "models_eval" / "models_info.json", info)
    done.clear()
    done.update(prints)
    return records


def _write_eval_model(model: Path, target: Path, diameter_mm: float, edges: int = 60) -> None:
    """models_eval/: the model with its triangles split until no edge is longer than
    1/`edges` of its diameter, so that its vertices sample the surface about evenly (the
    errors MSSD, MSPD and ADD take their maxima and means over the vertices; a CAD mesh has
    them only at its corners). The surface is the same, to the bit."""
    import trimesh

    mesh = trimesh.load(model, process=False)
    v, f = trimesh.remesh.subdivide_to_size(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                            max_edge=diameter_mm / edges, max_iter=12)
    atomic_write_bytes(target, trimesh.Trimesh(v, f, process=False).export(file_type="ply"))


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
    import shutil

    from tqdm import tqdm

    from ..store import parquet

    per_scene = _images_per_scene(man)
    layout = {"version": LAYOUT_VERSION, "images_per_scene": per_scene, "rgb": rgb_format}
    if rec.get("layout") != layout:  # another grouping or image format: none of it stays
        shutil.rmtree(dest / SPLIT, ignore_errors=True)
        rec["scenes"] = {}
    rec.update({"identity": identity, "dataset": str(dataset.resolve()),
                "config_hash": man.get("config_hash"), "layout": layout})
    rec.pop("rgb", None)  # (layout 1 kept it here)
    rec["left_out"] = left_out  # shards not complete, left out (--complete-only)
    models_done = rec.setdefault("models", {})
    _json(dest / RECORD, rec)  # first: a stopped export is this dataset's, and resumes
    pause_point("export-record")  # tests: stopped or raced here
    records = export_models(dataset, dest, models_done)
    writer = _SceneWriter(dataset, records, rgb_format, per_scene)
    folders = _Folders(dest / SPLIT, per_scene)
    counts = {"scenes": 0, "skipped": 0, "images": 0, "gt": 0, "removed": 0,
              "left_out": left_out}
    present: set[str] = set()
    for e in tqdm(shards, desc="export bop", unit="shard", disable=not progress):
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
        folders.flush()  # the folders' JSON files, then the record: a stopped export resumes
        _json(dest / RECORD, rec)
    for key in sorted(set(rec["scenes"]) - present):  # scenes the dataset no longer has
        folder = folders.of(int(key))
        folder.drop(folder.ids_of(int(key)))
        del rec["scenes"][key]
        counts["removed"] += 1
    folders.flush()
    if writer.camera is not None:
        _json(dest / "camera.json", writer.camera)
    elif not (dest / "camera.json").exists():
        raise UsageError(f"{dataset}: no frames in its shards' frame tables")
    counts["targets"] = write_test_targets(dest, folders)
    counts["params"] = write_dataset_params(dest, folders, records, writer.camera or json.loads(
        (dest / "camera.json").read_text()), rgb_format)
    _json(dest / RECORD, rec)
    return counts


def _images_per_scene(man: dict) -> int:
    cams = man["config"]["cameras"]
    return int(cams["n_oblique"]) + int(cams["n_overhead"])


class _Folder:
    """One BOP scene folder of train_pbr: up to IMAGES_PER_FOLDER images of consecutive
    scenegen scenes, scenegen scene s's camera c at im_id (s mod Q) * P + c (P images a
    scene, Q = IMAGES_PER_FOLDER // P scenes a folder), so every id is fixed by the scene's
    index alone and a rebuilt scene's images replace its own."""

    NAMES = ("scene_camera", "scene_gt", "scene_gt_info")

    def __init__(self, path: Path, per_scene: int, per_folder: int):
        self.path, self.per_scene, self.per_folder = path, per_scene, per_folder
        self.docs = {n: _read_ids(path / f"{n}.json") for n in self.NAMES}
        self.dirty = False

    def complete(self) -> bool:
        return (self.path / "scene_gt_info.json").exists()

    def ids_of(self, scene_index: int) -> list[int]:
        base = (scene_index % self.per_folder) * self.per_scene
        return list(range(base, base + self.per_scene))

    def drop(self, im_ids: list[int]) -> None:
        """Every file and entry of these images."""
        for im_id in im_ids:
            for name in self.NAMES:
                self.dirty |= self.docs[name].pop(im_id, None) is not None
            for sub in ("rgb", "depth"):
                for f in (self.path / sub).glob(f"{im_id:06d}.*"):
                    f.unlink()
            for sub in ("mask", "mask_visib"):
                for f in (self.path / sub).glob(f"{im_id:06d}_*.png"):
                    f.unlink()

    def put(self, im_id: int, camera: dict, gt: list, gt_info: list) -> None:
        for name, entry in zip(self.NAMES, (camera, gt, gt_info)):
            self.docs[name][im_id] = entry
        self.dirty = True

    def flush(self) -> None:
        import shutil

        if not self.dirty:
            return
        if not self.docs["scene_gt"]:  # nothing left in it
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            for name in self.NAMES:  # scene_gt_info.json last: the folder is done when it is
                _json(self.path / f"{name}.json",
                      {str(k): v for k, v in sorted(self.docs[name].items())})
        self.dirty = False


class _Folders:
    """The train_pbr folders an export touches, each read once and kept: every folder of
    DEST's scenes is opened (a skipped scene's too), so the test targets and the dataset
    entry are made from them without reading the files again."""

    def __init__(self, split: Path, per_scene: int):
        self.split, self.per_scene, self.open = split, per_scene, {}
        self.per_folder = max(1, IMAGES_PER_FOLDER // per_scene)

    def of(self, scene_index: int) -> _Folder:
        bop_scene = scene_index // self.per_folder
        if bop_scene not in self.open:
            self.open[bop_scene] = _Folder(self.split / f"{bop_scene:06d}", self.per_scene,
                                           self.per_folder)
        return self.open[bop_scene]

    def flush(self) -> None:
        for f in self.open.values():
            f.flush()

    def written(self) -> list[tuple[int, _Folder]]:
        """(BOP scene id, folder) of every folder that holds images, by id."""
        return [(k, f) for k, f in sorted(self.open.items()) if f.docs["scene_gt"]]


def _read_ids(path: Path) -> dict:
    if not path.exists():
        return {}
    return {int(k): v for k, v in json.loads(path.read_text()).items()}


def write_test_targets(dest: Path, folders: _Folders, min_visib_fract: float = 0.1) -> int:
    """DEST/test_targets_bop19.json as the toolkit's enumerate_test_targets.py defines it:
    per image, each object id with an instance at least 10 % visible and how many; returns
    the number of targets."""
    targets = []
    for scene_id, folder in folders.written():
        gt, info = folder.docs["scene_gt"], folder.docs["scene_gt_info"]
        for im_id in sorted(gt):
            count: dict[int, int] = {}
            for g, i in zip(gt[im_id], info[im_id]):
                if i["visib_fract"] >= min_visib_fract:
                    count[g["obj_id"]] = count.get(g["obj_id"], 0) + 1
            targets += [{"scene_id": scene_id, "im_id": im_id, "obj_id": oid,
                         "inst_count": n} for oid, n in count.items()]
    _json(dest / "test_targets_bop19.json", targets)
    return len(targets)


PARAMS = "bop_dataset_params.py"  # in DEST: the dataset's entry for the toolkit's dataset_params


def registration_lines(dest: Path) -> list[str]:
    """The two lines a user adds at the end of bop_toolkit_lib/dataset_params.py."""
    return [f"import runpy  # the scenegen export {dest.resolve().name}",
            f"runpy.run_path({str(dest.resolve() / PARAMS)!r})['register'](globals())"]


def write_dataset_params(dest: Path, folders: _Folders, records: dict, camera: dict,
                         rgb_format: str) -> Path:
    """DEST/bop_dataset_params.py: every field the toolkit's get_model_params and
    get_split_params give a classic-format dataset, for this export (its name is DEST's
    folder name, BOP's convention), and `register(namespace)`, which puts them in front of
    the toolkit's own functions. Depth range: the camera-object distances of the ground
    truth; elevation range: the cameras' over the table."""
    dists, elevs = [], []
    scene_ids = []
    for scene_id, folder in folders.written():
        scene_ids.append(scene_id)
        for cam in folder.docs["scene_camera"].values():
            R, t = np.reshape(cam["cam_R_w2c"], (3, 3)), np.asarray(cam["cam_t_w2c"])
            c = -R.T @ t
            elevs.append(float(np.arcsin(c[2] / np.linalg.norm(c))))
        for gts in folder.docs["scene_gt"].values():
            dists += [float(np.linalg.norm(g["cam_t_m2c"])) for g in gts]
    info = json.loads((dest / "models" / "models_info.json").read_text())
    symmetric = sorted(int(k) for k, v in info.items()
                       if v.get("symmetries_discrete") or v.get("symmetries_continuous"))
    fields = {"NAME": dest.resolve().name,
              "OBJ_IDS": sorted(int(r.obj_id) for r in records.values()),
              "SYMMETRIC_OBJ_IDS": symmetric, "SCENE_IDS": scene_ids,
              "IM_SIZE": (int(camera["width"]), int(camera["height"])),
              "RGB_EXT": "." + rgb_format,
              "DEPTH_RANGE": (round(min(dists), 2), round(max(dists), 2)) if dists else None,
              "ELEV_RANGE": (round(min(elevs), 4), round(max(elevs), 4)) if elevs else None}
    head = "".join(f"{k} = {v!r}\n" for k, v in fields.items())
    path = dest / PARAMS
    atomic_write_text(path, PARAMS_TEMPLATE.replace("@LINES@", "\n".join(
        "    " + line for line in registration_lines(dest))).replace("@FIELDS@", head))
    return path


PARAMS_TEMPLATE = '''"""This dataset's entry for the BOP toolkit (bop_toolkit_lib/dataset_params.py),
written by `scenegen export bop`. Register it by adding these two lines at the end of that file:

@LINES@

then use the folder's name as the dataset name, split "train" with split type "pbr" (the
folder train_pbr), and for VSD pass --vsd_deltas NAME:15 to eval_calc_errors.py. The
datasets path is the folder above this one (BOP_PATH, as for every BOP dataset).

cam_K puts pixel centres at integer coordinates (cx = (width - 1) / 2 for a centred
camera), as OpenCV and BlenderProc do; the toolkit's renderer samples half a pixel off
that, so masks it renders differ from mask/ by about half a pixel along their edges.
"""

import math
from os.path import join

@FIELDS@AZIMUTH_RANGE = (0.0, 2 * math.pi)
VSD_DELTA = 15  # mm, as for most BOP datasets
SUPPORTED_ERROR_TYPES = ["ad", "add", "adi", "vsd", "mssd", "mspd", "cus", "proj"]


def model_params(datasets_path, model_type=None):
    """get_model_params for this dataset: models/ (models_eval/ for model_type "eval")."""
    folder = "models" + ("_" + model_type if model_type else "")
    path = join(datasets_path, NAME, folder)
    return {"obj_ids": list(OBJ_IDS), "symmetric_obj_ids": list(SYMMETRIC_OBJ_IDS),
            "model_tpath": join(path, "obj_{obj_id:06d}.ply"),
            "models_info_path": join(path, "models_info.json")}


def split_params(datasets_path, split, split_type=None):
    """get_split_params for this dataset's one split, train_pbr (classic BOP format)."""
    if split != "train" or split_type not in ("pbr", None):
        raise ValueError(f"{NAME} has one split, train with split type pbr (or none: the "
                         f"toolkit's results files name it so), not {split!r} / {split_type!r}")
    split_type = "pbr"
    base = join(datasets_path, NAME)
    sp = join(base, "train_pbr", "{scene_id:06d}")
    p = {"name": NAME, "split": split, "split_type": split_type, "base_path": base,
         "depth_range": DEPTH_RANGE, "azimuth_range": AZIMUTH_RANGE, "elev_range": ELEV_RANGE,
         "im_modalities": ["rgb", "depth"], "eval_sensor": None, "eval_modality": None,
         "scene_ids": list(SCENE_IDS), "im_size": IM_SIZE,
         "split_path": join(base, "train_pbr"),
         "supported_error_types": list(SUPPORTED_ERROR_TYPES)}
    p.update({"gray_tpath": join(sp, "gray", "{im_id:06d}.png"),
              "rgb_tpath": join(sp, "rgb", "{im_id:06d}" + RGB_EXT),
              "depth_tpath": join(sp, "depth", "{im_id:06d}.png"),
              "scene_camera_tpath": join(sp, "scene_camera.json"),
              "scene_gt_tpath": join(sp, "scene_gt.json"),
              "scene_gt_info_tpath": join(sp, "scene_gt_info.json"),
              "scene_gt_coco_tpath": join(sp, "scene_gt_coco.json"),
              "mask_tpath": join(sp, "mask", "{im_id:06d}_{gt_id:06d}.png"),
              "mask_visib_tpath": join(sp, "mask_visib", "{im_id:06d}_{gt_id:06d}.png")})
    return p


def register(namespace):
    """Put this dataset in front of the toolkit's get_model_params and get_split_params
    (the namespace of bop_toolkit_lib/dataset_params.py); other datasets go on to them."""
    get_model, get_split = namespace["get_model_params"], namespace["get_split_params"]

    def get_model_params(datasets_path, dataset_name, model_type=None):
        if dataset_name == NAME:
            return model_params(datasets_path, model_type)
        return get_model(datasets_path, dataset_name, model_type)

    def get_split_params(datasets_path, dataset_name, split, split_type=None):
        if dataset_name == NAME:
            return split_params(datasets_path, split, split_type)
        return get_split(datasets_path, dataset_name, split, split_type)

    namespace["get_model_params"], namespace["get_split_params"] = (get_model_params,
                                                                    get_split_params)
'''


class _SceneWriter:
    """One BOP scene folder from a scenegen scene's spec and its whole frames."""

    def __init__(self, dataset: Path, records: dict, rgb_format: str, per_scene: int):
        self.dataset, self.records, self.ext = dataset, records, rgb_format
        self.per_scene = per_scene
        self.meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.camera: dict | None = None  # camera.json, from the first frame written

    def write(self, folder: _Folder, s_index: int, spec: dict, frames: list[dict]
              ) -> tuple[int, int]:
        """One scenegen scene's images and masks into its folder, and their JSON entries
        (written by the folder's flush); returns (images, object instances)."""
        from ..store.images import decode_array

        for sub in ("rgb", "depth", "mask", "mask_visib"):
            (folder.path / sub).mkdir(parents=True, exist_ok=True)
        cams = {c["index"]: c for c in spec["cameras"]}
        if len(cams) > self.per_scene:
            raise UsageError(f"scene {s_index} has {len(cams)} cameras, its config "
                             f"{self.per_scene}: rebuild the dataset with one config")
        ids = folder.ids_of(s_index)
        images = gts = 0
        for f in sorted(frames, key=lambda f: f["camera_index"]):
            im_id, cam = ids[f["camera_index"]], cams[f["camera_index"]]
            depth, instance = decode_array(f["depth"]), decode_array(f["instance"])
            camera = self._image(folder.path, im_id, f, cam, decode_array(f["rgb"]), depth)
            gt, gt_info = [], []
            for gt_id, obj in enumerate(spec["objects"]):
                g, info, whole, visible = self._object(obj, cam, depth, instance)
                gt.append(g)
                gt_info.append(info)
                name = f"{im_id:06d}_{gt_id:06d}.png"
                _png(folder.path / "mask" / name, whole.astype(np.uint8) * 255)
                _png(folder.path / "mask_visib" / name, visible.astype(np.uint8) * 255)
            folder.put(im_id, camera, gt, gt_info)
            images += 1
            gts += len(gt)
        return images, gts

    def _image(self, folder: Path, im_id: int, f: dict, cam: dict, rgb: np.ndarray,
               depth: np.ndarray) -> dict:
        """rgb/ and depth/ of one camera; returns its scene_camera.json entry."""
        import cv2

        from ..scene.cameras import camera_arrays

        K, R_wc, t_wc = camera_arrays(cam)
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
    """An image file (PNG or JPEG by the name), written atomically (a full disk names it
    and leaves nothing behind), or an error that names it."""
    import cv2

    ok, buf = cv2.imencode(path.suffix, img, list(params))
    if not ok:
        raise UsageError(f"{path}: OpenCV could not encode the image")
    atomic_write_bytes(path, buf.tobytes())
