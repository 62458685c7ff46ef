"""`scenegen export webdataset DATASET DEST`: a scenegen dataset built with whole frames
as BOP-webdataset, the layout of the BOP Challenge's unseen-object training sets
(MegaPose-GSO, MegaPose-ShapeNetCore), which the BOP toolkit reads
(bop_toolkit_lib/dataset/bop_webdataset.py) and happypose's MegaPose trainer streams:

    DEST/shard-NNNNNN.tar        at most --per-shard images (default 1,000), each image a
                                 group of members named by its key:
        KEY.rgb.jpg (or .png)    the image, JPEG at quality 95 (as export bop's rgb/)
        KEY.depth.png            uint16, mm = value * camera.json's depth_scale
        KEY.camera.json          cam_K, depth_scale, cam_R_w2c, cam_t_w2c (mm)
        KEY.gt.json              [{obj_id, cam_R_m2c, cam_t_m2c (mm)}], one per object
        KEY.gt_info.json         [{bbox_obj, bbox_visib, px_count_*, visib_fract}]
        KEY.mask.json            {gt index: COCO run-length mask (uncompressed, column
        KEY.mask_visib.json      major: {"counts", "size": [H, W]})}: whole and visible
    DEST/key_to_shard.json       {KEY: shard number}
    DEST/models/                 obj_OOOOOO.ply and models_info.json, as export bop writes
    DEST/models_eval/            them
    DEST/camera.json             cx, cy, fx, fy, width, height, depth_scale
    DEST/scenegen_export.json    which dataset, the layout (per shard, shuffle seed, rgb)

KEY is `SSSSSS_IIIIII`, the BOP scene and image ids `export bop` gives the same image
(scenegen scene s's camera c in BOP scene s // Q at im_id (s % Q) * P + c), so the toolkit's
own converters from an `export bop` folder (convert_scenewise_to_imagewise, then
convert_imagewise_to_webdataset) make the same keys and the same samples.

Images go into the shards in key order, or with `shuffle=SEED` in an order drawn from that
seed alone (numpy default_rng(SEED).permutation of the keys in order), so a reader that
streams the shards sees a mixed sample; the same dataset and seed give the same bytes.

Straight from the shards, through the export skeleton (publish.py: complete shards only,
their bytes checked, DEST's writer lock, a temporary folder renamed to DEST at the end):
each image is written once as its members into a spool folder inside the temporary
folder, the tars are then packed from it in their order and the spool removed, so DEST is
the whole export or absent.
"""

from __future__ import annotations

import io
import json
import shutil
import tarfile
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..store import paths
from ..store.manifest import atomic_write_bytes
from .bop import frame_shards, shard_scenes
from .bop.models import export_models
from .bop.scenes import SceneWriter, bop_ids, images_per_scene, write_json
from .publish import RECORD, Exporter, publish

PER_SHARD = 1000  # images a tar, as the BOP Challenge's own shards
SPOOL = ".spool"
MEMBERS = ("depth.png", "camera.json", "gt.json", "gt_info.json", "mask.json",
           "mask_visib.json")  # after KEY.rgb.EXT
MTIME = 0  # every member's: the same dataset and seed give the same bytes


def export_webdataset(dataset: str | Path, dest: str | Path, rgb_format: str = "jpg",
                      shuffle: int | None = None, per_shard: int = PER_SHARD,
                      progress: bool = True, force: bool = False, complete_only: bool = False,
                      wait: bool = False) -> dict:
    """Write DEST as BOP-webdataset (see the module doc); returns counts for the summary."""
    if rgb_format not in ("png", "jpg"):
        raise UsageError(f"--rgb {rgb_format}: png or jpg")
    if per_shard < 1:
        raise UsageError(f"--per-shard {per_shard}: give a positive number of images")
    if shuffle is not None and not 0 <= shuffle < 2 ** 63:
        raise UsageError(f"--shuffle {shuffle}: a seed is a whole number from 0 to 2**63 - 1")

    def write(source, folder: Path) -> dict:
        return _export(source, folder, frame_shards(source), rgb_format, shuffle, per_shard,
                       progress)

    return publish(dataset, dest, Exporter("webdataset", write, check=frame_shards),
                   force=force, wait=wait, complete_only=complete_only)


def image_key(scene_index: int, camera_index: int, per_scene: int) -> str:
    """The image's key: its BOP scene and image ids as `export bop` numbers them."""
    return "{:06d}_{:06d}".format(*bop_ids(scene_index, camera_index, per_scene))


def mask_rle(mask: np.ndarray) -> dict:
    """COCO's uncompressed run-length encoding of a binary mask: the lengths of the
    alternating runs of 0 and 1 in column-major order, starting with a run of 0 (of length
    0 when the first pixel is set)."""
    flat = np.asarray(mask, bool).ravel(order="F")
    edges = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    counts = np.diff(np.concatenate(([0], edges, [flat.size]))).tolist()
    if flat.size and flat[0]:
        counts = [0, *counts]
    return {"counts": counts, "size": [int(mask.shape[0]), int(mask.shape[1])]}


def _json(doc) -> bytes:
    return json.dumps(doc, sort_keys=True).encode()


def sample_members(writer: SceneWriter, im) -> dict[str, bytes]:
    """The members of one image's sample, by suffix (rgb first)."""
    rgb, depth = writer.encoded(im)
    return {f"rgb.{writer.ext}": rgb, "depth.png": depth, "camera.json": _json(im.camera),
            "gt.json": _json(im.gt), "gt_info.json": _json(im.gt_info),
            "mask.json": _json({str(i): mask_rle(m) for i, m in enumerate(im.masks)}),
            "mask_visib.json": _json({str(i): mask_rle(m)
                                      for i, m in enumerate(im.masks_visib)})}


def _plan(source, shards: list[dict], per_scene: int, shuffle: int | None) -> list[str]:
    """Every image's key, in the order the tars hold them."""
    keys = sorted(image_key(r["scene_index"], r["camera_index"], per_scene)
                  for e in shards
                  for r in source.rows(paths.FRAMES, e, columns=["scene_index", "camera_index"]))
    if len(set(keys)) != len(keys):
        raise UsageError(f"{source.root}: two frames of one camera of one scene in its shards; "
                         f"`scenegen status` names the shard, rebuilding it mends it")
    if shuffle is not None:
        keys = [keys[i] for i in np.random.default_rng(shuffle).permutation(len(keys))]
    return keys


def _export(source, folder: Path, shards: list[dict], rgb_format: str, shuffle: int | None,
            per_shard: int, progress: bool) -> dict:
    """The export written into FOLDER (which becomes DEST)."""
    per_scene = images_per_scene(source.manifest)
    order = _plan(source, shards, per_scene, shuffle)
    records = export_models(source, folder, {})
    writer = SceneWriter(source, records, rgb_format, per_scene)
    spool = folder / SPOOL
    counts = {"images": 0, "gt": 0, "left_out": source.left_out}
    _spool(source, shards, writer, spool, per_scene, counts, len(order), progress)
    if counts["images"] != len(order):
        raise UsageError(f"{source.root}: {counts['images']} frames read, {len(order)} "
                         f"planned (did a shard change during the export?); run it again")
    key_to_shard = _pack(folder, spool, order, rgb_format, per_shard, progress)
    shutil.rmtree(spool)
    write_json(folder / "key_to_shard.json", key_to_shard)
    if writer.camera is None:
        raise UsageError(f"{source.root}: no frames in its shards' frame tables")
    write_json(folder / "camera.json", writer.camera)
    counts["shards"] = -(-len(order) // per_shard)
    write_json(folder / RECORD, {
        "format": "webdataset", "identity": source.identity,
        "dataset": str(source.root.resolve()),
        "config_hash": source.manifest.get("config_hash"),
        "layout": {"per_shard": per_shard, "shuffle": shuffle, "rgb": rgb_format,
                   "images_per_scene": per_scene},
        "images": counts["images"], "shards": counts["shards"], "left_out": source.left_out,
        "environments": source.environments()})
    return counts


def _spool(source, shards: list[dict], writer, spool: Path, per_scene: int, counts: dict,
           total: int, progress: bool) -> None:
    """Each image's members written once into the spool, as its shard is read; `counts`
    gains the images and ground-truth entries."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc="export webdataset", unit="image", disable=not progress)
    for e in shards:
        for s_index, spec, frames in shard_scenes(source, e):
            for im in writer.images(s_index, spec, frames):
                key = image_key(s_index, im.camera_index, per_scene)
                (spool / key[:6]).mkdir(parents=True, exist_ok=True)
                for suffix, data in sample_members(writer, im).items():
                    atomic_write_bytes(spool / key[:6] / f"{key}.{suffix}", data)
                counts["images"] += 1
                counts["gt"] += len(im.gt)
                bar.update()
    bar.close()


def _pack(folder: Path, spool: Path, order: list[str], rgb_format: str, per_shard: int,
          progress: bool) -> dict[str, int]:
    """The tars from the spool, `per_shard` images each in `order`; returns key_to_shard."""
    from tqdm import tqdm

    key_to_shard = {}
    suffixes = (f"rgb.{rgb_format}", *MEMBERS)
    starts = range(0, len(order), per_shard)
    for n, start in enumerate(tqdm(starts, desc="pack shards", unit="tar",
                                   disable=not progress)):
        path = folder / f"shard-{n:06d}.tar"
        tmp = path.with_name(f".{path.name}.tmp")
        with tarfile.open(tmp, "w", format=tarfile.USTAR_FORMAT) as tar:
            for key in order[start:start + per_shard]:
                for suffix in suffixes:
                    data = (spool / key[:6] / f"{key}.{suffix}").read_bytes()
                    info = tarfile.TarInfo(f"{key}.{suffix}")
                    info.size, info.mtime, info.mode = len(data), MTIME, 0o644
                    tar.addfile(info, io.BytesIO(data))
                key_to_shard[key] = n
        tmp.replace(path)
    return key_to_shard
