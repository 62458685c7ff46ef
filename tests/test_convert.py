"""`scenegen convert OUT --images png|sga1`: a built dataset rewritten in the other image
layout without rendering is the dataset a build in that layout writes, byte for byte;
converting back gives the original files; a conversion stopped at any moment is finished by
the same command, and until then nothing serves or builds the half-converted folder."""

import hashlib
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from conftest import QUIET, _paused, _wait_for_pause

from scenegen import cli, dataset
from scenegen.errors import BuildError
from scenegen.pipeline import build
from scenegen.store import paths

pytestmark = pytest.mark.blender

TIMINGS = {"render_s", "crop_s", "physics"}  # the scenes table's wall clocks, per build


@pytest.fixture(scope="module")
def pair(tmp_path_factory, small_config, three_demo_models):
    """The same 2 scenes (2 shards, whole frames kept) built at output.images = sga1 and png."""
    root = tmp_path_factory.mktemp("convert")
    models, labels = three_demo_models(root / "models")
    outs = {}
    for images in ("sga1", "png"):
        cfg = small_config()
        cfg.dataset.scenes, cfg.dataset.shard_size = 2, 1
        cfg.output.frames, cfg.output.images = True, images
        outs[images] = root / images
        assert build(cfg, outs[images], models_dir=models, labels_path=labels, workers=2,
                     run=QUIET).ok
    return outs


def _digests(out: Path, kinds=(paths.CROPS, paths.FRAMES, paths.DEPTH_VIEWS)) -> dict:
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for k in kinds for p in sorted((out / k).glob("*.parquet"))}


def _scenes(out: Path) -> list:
    """The scenes tables without their wall clocks (a spec's physics holds one too)."""
    rows = [r for p in sorted((out / paths.SCENES).glob("*.parquet"))
            for r in pq.read_table(p).drop_columns(sorted(TIMINGS)).to_pylist()]
    for r in rows:
        r["spec"] = json.loads(r["spec"])
        r["spec"]["physics"].pop("wall_s")
    return rows


def _same_as(out: Path, ref: Path) -> None:
    assert _digests(out) == _digests(ref) and len(_digests(ref)) > 4
    assert _scenes(out) == _scenes(ref)
    for p in sorted((ref / paths.SCENES).glob("*.parquet")):  # footers: config, hash, stamp
        assert pq.read_schema(out / paths.SCENES / p.name).metadata == pq.read_schema(p).metadata


def test_a_converted_dataset_is_the_build_in_that_layout_and_converts_back(pair, tmp_path,
                                                                          capsys):
    ds = tmp_path / "ds"
    shutil.copytree(pair["sga1"], ds)
    assert cli.main(["convert", str(ds), "--images", "png"]) == 0
    line = capsys.readouterr().out
    assert "2 shards and 3 depth views files converted" in line and "read back equal" in line
    _same_as(ds, pair["png"])
    plan = cli_plan(ds)
    assert plan["config_hash"] == cli_plan(pair["png"])["config_hash"]
    assert plan["config"] == cli_plan(pair["png"])["config"]
    a, b = dataset.open(ds, verify=True), dataset.open(pair["png"])
    assert len(a) == len(b) > 0 and a[0]["sample_id"] == b[0]["sample_id"]
    assert cli.main(["status", str(ds)]) == 0 and "all shards complete" in capsys.readouterr().out
    assert cli.main(["convert", str(ds), "--images", "png"]) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert cli.main(["convert", str(ds), "--images", "sga1"]) == 0
    _same_as(ds, pair["sga1"])
    assert cli_plan(ds)["config_hash"] == cli_plan(pair["sga1"])["config_hash"]
    assert not list(ds.rglob("*.convert*")) and not (ds / "status" / "convert.json").exists()


def cli_plan(out: Path) -> dict:
    from scenegen.pipeline.plan import read_plan

    return read_plan(out)


def test_convert_refuses_a_dataset_with_a_shard_not_complete(pair, tmp_path, capsys):
    ds = tmp_path / "ds"
    shutil.copytree(pair["sga1"], ds)
    (ds / "crops" / "shard-00001.parquet").unlink()
    before = _digests(ds)
    assert cli.main(["convert", str(ds), "--images", "png"]) == 2
    err = capsys.readouterr().err
    assert "1 of 2 shards are not complete" in err and "shard 1 (scenes 1..1)" in err, err
    assert "finish the build first" in err
    assert _digests(ds) == before and not (ds / "status" / "convert.json").exists()


@pytest.mark.parametrize("damage", ["flipped byte", "rewritten without a column"])
def test_convert_refuses_a_damaged_depth_views_file_in_one_line_before_any_write(
        pair, tmp_path, capsys, damage):
    import pyarrow.parquet as pq

    ds = tmp_path / "ds"
    shutil.copytree(pair["sga1"], ds)
    path = sorted((ds / paths.DEPTH_VIEWS).glob("*.parquet"))[0]
    if damage == "flipped byte":
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))
    else:
        t = pq.read_table(path)
        pq.write_table(t.drop(["depth"]).replace_schema_metadata(t.schema.metadata), path)
    before = _digests(ds)
    assert cli.main(["convert", str(ds), "--images", "png"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and path.name in err[0] and "Traceback" not in err[0], err
    assert _digests(ds) == before and not (ds / "status" / "convert.json").exists()


@pytest.mark.parametrize("point, sig, then", [("convert-renames", "SIGKILL", "png"),
                                              ("convert-shard", "SIGTERM", "png"),
                                              ("convert-renames", "SIGKILL", "sga1")])
def test_a_conversion_stopped_at_any_moment_is_finished_by_the_same_command(
        pair, tmp_path, point, sig, then, capsys):
    """Stopped between a shard's record and its renames, or between shards: the same command
    finishes it, the reverse one undoes it (then: the layout asked for next)."""
    ds = tmp_path / "ds"
    shutil.copytree(pair["sga1"], ds)
    env = {**__import__("os").environ, **_paused(tmp_path, point)}
    proc = subprocess.Popen([sys.executable, "-m", "scenegen", "convert", str(ds), "--images",
                             "png"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    _wait_for_pause(proc, tmp_path, point)
    proc.send_signal(getattr(signal, sig))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == {"SIGKILL": -9, "SIGTERM": 143}[sig], out + err
    # half converted: nothing serves, plans, builds or exports it; status says what finishes it
    fix = f"scenegen convert {ds} --images png` finishes it"
    with pytest.raises(BuildError, match="reading refused: a conversion to output.images = png"):
        dataset.open(ds)
    assert cli.main(["status", str(ds)]) == 1
    assert fix in capsys.readouterr().out
    assert cli.main(["export", "bop", str(ds), str(tmp_path / "bop")]) == 2
    assert fix in capsys.readouterr().err
    record = (ds / "status" / "shard-00001.json").read_bytes()
    assert cli.main(["run-shard", str(ds), "--index", "1"]) == 1
    assert "run-shard refused" in capsys.readouterr().err
    assert (ds / "status" / "shard-00001.json").read_bytes() == record
    assert cli.main(["plan", "--out", str(ds)]) == 2
    assert "planning refused" in capsys.readouterr().err
    assert cli.main(["convert", str(ds), "--images", then]) == 0
    # png: the first shard was converted before the stop; sga1: the second was never
    assert "(1 already converted)" in capsys.readouterr().out
    _same_as(ds, pair[then])
    assert len(dataset.open(ds, verify=True)) > 0
    assert not list(ds.rglob("*.convert*")) and not list(ds.rglob(".*.tmp*"))


def test_png_images_hold_the_same_pixels_in_the_hugging_face_image_layout(pair, tmp_path):
    """output.images = png: the same scenes' crops, decoded equal to the SGA1 build's pixel
    for pixel, stored as Image cells (struct<bytes, path>, PNG; depth 16-bit) with the
    `huggingface` features every tool reads; another config hash, the default's unchanged."""
    import cv2
    import numpy as np

    from scenegen.pipeline.plan import plan_config, read_plan
    from scenegen.store import schema

    out, dest = pair["sga1"], pair["png"]
    cfg, png_cfg = plan_config(read_plan(out)), plan_config(read_plan(dest))
    assert png_cfg.hash() != cfg.hash() and "images" not in cfg.to_dict()["output"]
    a, b = dataset.open(out), dataset.open(dest)
    assert len(a) == len(b) > 0
    for i in range(len(a)):
        x, y = a[i], b[i]
        assert x["sample_id"] == y["sample_id"]
        for k in ("rgb", "mask", "depth"):
            assert x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k]), (i, k)
    batch = b.batch(list(range(len(b))))
    assert np.array_equal(batch["rgb"], a.batch(list(range(len(a))))["rgb"])
    path = dest / "crops" / "shard-00000.parquet"
    sch = pq.read_schema(path)
    features = json.loads(sch.metadata[b"huggingface"])["info"]["features"]
    assert list(features) == sch.names == [c[0] for c in schema.CROP_COLUMNS]
    for name in schema.IMAGE_COLUMNS:
        assert str(sch.field(name).type) == "struct<bytes: binary, path: string>"
        assert features[name] == {"_type": "Image"}
    assert features["cam_K"] == {"_type": "Sequence", "length": 9,
                                 "feature": {"_type": "Value", "dtype": "float64"}}
    row = pq.read_table(path).slice(0, 1).to_pylist()[0]
    assert row["rgb"]["bytes"][:8] == b"\x89PNG\r\n\x1a\n" and row["rgb"]["path"] is None
    depth = cv2.imdecode(np.frombuffer(row["depth"]["bytes"], np.uint8), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16
    # depth views: Image cells of 16-bit PNGs, the same arrays through the reader
    mid = next(iter(b.models))
    for n in (80, 168):
        assert np.array_equal(a.depth_views(mid, n), b.depth_views(mid, n))
    dv = pq.read_table(dest / "depth_views" / f"{mid}.parquet")
    assert str(dv.schema.field("depth").type) == "struct<bytes: binary, path: string>"
    assert json.loads(dv.schema.metadata[b"huggingface"])["info"]["features"]["depth"] == {
        "_type": "Image"}
    # whole frames: Image cells (RGB 8-bit, depth and instance ids 16-bit), which the BOP
    # export reads: its lossless rgb/ is the frame, its mask_visib/ the frame's ids
    frames = pq.read_table(dest / "frames" / "shard-00000.parquet")
    assert json.loads(frames.schema.metadata[b"huggingface"])["info"]["features"]["rgb"] == {
        "_type": "Image"}
    f0 = frames.slice(0, 1).to_pylist()[0]
    rgb = cv2.imdecode(np.frombuffer(f0["rgb"]["bytes"], np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    ids = cv2.imdecode(np.frombuffer(f0["instance"]["bytes"], np.uint8), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (f0["height"], f0["width"], 3) and ids.dtype == np.uint16 and ids.max() > 0
    from scenegen.export.bop import export_bop

    bop = tmp_path / "bop" / "sgpng"
    export_bop(dest, bop, rgb_format="png", progress=False)
    (folder,) = sorted((bop / "train_pbr").iterdir())
    per = cfg.cameras.n_oblique + cfg.cameras.n_overhead  # images a scene (BOP's grouping)
    im_id = int(f0["scene_index"]) % (1000 // per) * per + int(f0["camera_index"])
    assert np.array_equal(cv2.imread(str(folder / "rgb" / f"{im_id:06d}.png"))[:, :, ::-1], rgb)
    masks = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 0
             for p in sorted((folder / "mask_visib").glob(f"{im_id:06d}_*.png"))]
    assert masks and all(np.array_equal(m, ids == k + 1) for k, m in enumerate(masks))
    try:
        import datasets as hf
    except ImportError:
        return
    d = hf.load_dataset("parquet", data_files=f"{dest}/crops/*.parquet", split="train")
    assert np.array_equal(np.asarray(d[0]["rgb"]), a[0]["rgb"])
