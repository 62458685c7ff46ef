"""Every file a dataset's data depends on under the digest its writer recorded
(scenegen/store/assets.py), changed after a build the way a user (or a disk) changes it:
another part's mesh copied over one, one byte of a mesh or a collision shape, a doubled
diameter or deleted symmetries in models_info.json, models.parquet, views.parquet or a
model's depth views rewritten with the same rows. Every command that reads it refuses in
one line naming the file (status, qa, export bop / webdataset / hf, the reader, convert), and
a build that grows the dataset writes the file again from its source and renders what a
correct build renders (issue 61: before, the exports published the wrong mesh with exit 0
and the growth rendered another part under the same model id and config hash)."""

import hashlib
import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from scenegen import cli, dataset
from scenegen.config import RunOptions
from scenegen.errors import DamagedFileError
from scenegen.pipeline import build
from scenegen.store import paths

QUIET = RunOptions(progress_bars=False)

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def built(tmp_path_factory, small_config, three_demo_models):
    """Two scenes in two shards, with whole frames (what the BOP and webdataset exports
    need): (config, dataset, models folder, labels)."""
    root = tmp_path_factory.mktemp("digests")
    models, labels = three_demo_models(root / "models")
    cfg = small_config()
    cfg.dataset.scenes, cfg.dataset.shard_size = 2, 1
    cfg.output.frames = True
    rep = build(cfg, root / "ds", models_dir=models, labels_path=labels, workers=2, run=QUIET)
    assert rep.ok, rep.failures
    return cfg, root / "ds", models, labels


def _used_model(ds: Path) -> dict:
    """A models.parquet row of a model shard 0's scenes drew."""
    scenes = pq.read_table(paths.shard_path(ds, paths.SCENES, 0)).to_pylist()
    used = {m for s in scenes for m in s["model_ids"]}
    rows = pq.read_table(ds / paths.MODELS).to_pylist()
    return next(r for r in rows if r["status"] == "ok" and r["model_id"] in used)


def _other_model(ds: Path, than: dict) -> dict:
    rows = pq.read_table(ds / paths.MODELS).to_pylist()
    return next(r for r in rows if r["status"] == "ok" and r["model_id"] != than["model_id"])


def _flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[-20] ^= 0x01  # a vertex or face value near the end: same size, other geometry
    path.write_bytes(bytes(data))


def _rewrite(path: Path, change=None) -> None:
    """The same rows (one value changed by `change`, if given), written again: other bytes."""
    table = pq.read_table(path)
    meta = table.schema.metadata
    rows = table.to_pylist()
    if change is not None:
        change(rows)
    out = type(table).from_pylist(rows, schema=table.schema).replace_schema_metadata(meta)
    pq.write_table(out, path, compression="gzip")
    assert pq.read_metadata(path).num_rows == len(rows)


def _depth_view_nudged(rows: list[dict]) -> None:
    rows[0]["depth_max_m"] = rows[0]["depth_max_m"] + 0.01


def _info(ds: Path, change) -> None:
    p = ds / "models_info.json"
    info = json.loads(p.read_text())
    change(info)
    p.write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")


def _doubled_diameter(info: dict) -> None:
    for e in info.values():
        e["diameter"] *= 2


def _no_symmetries(info: dict) -> None:
    for e in info.values():
        e.pop("symmetries_discrete", None)
        e.pop("symmetries_continuous", None)


# (name, the change, the file it names, whether the reader reads it)
CASES = {
    "another part's mesh over one": (
        lambda ds: shutil.copy(ds / _other_model(ds, _used_model(ds))["mesh_path"],
                               ds / _used_model(ds)["mesh_path"]),
        lambda ds: _used_model(ds)["mesh_path"], None),
    "a byte of a mesh": (lambda ds: _flip(ds / _used_model(ds)["mesh_path"]),
                         lambda ds: _used_model(ds)["mesh_path"], None),
    "a byte of a collision shape": (lambda ds: _flip(ds / _used_model(ds)["collision_path"]),
                                    lambda ds: _used_model(ds)["collision_path"], None),
    "models_info.json diameters doubled": (lambda ds: _info(ds, _doubled_diameter),
                                           lambda ds: "models_info.json", None),
    "models_info.json symmetries deleted": (lambda ds: _info(ds, _no_symmetries),
                                            lambda ds: "models_info.json", None),
    "models.parquet rewritten, same rows": (lambda ds: _rewrite(ds / paths.MODELS),
                                            lambda ds: paths.MODELS, "open"),
    "views.parquet rewritten, same rows": (lambda ds: _rewrite(ds / paths.VIEWS),
                                           lambda ds: paths.VIEWS, "views"),
    "a depth views file, one value": (
        lambda ds: _rewrite(paths.depth_view_path(ds, _used_model(ds)["model_id"]),
                            _depth_view_nudged),
        lambda ds: f"depth_views/{_used_model(ds)['model_id']}.parquet", "depth_views"),
}


@pytest.fixture
def copy(built, tmp_path):
    _, ds, *_ = built
    dst = tmp_path / "ds"
    shutil.copytree(ds, dst)
    return dst


def _err_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.strip().splitlines() if ln.startswith("error:")]
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("case", list(CASES))
def test_a_catalog_file_changed_after_the_build_is_refused_by_every_command(
        copy, tmp_path, capsys, case):
    change, named, reads = CASES[case]
    rel = named(copy)
    change(copy)
    # status: the shards that use it are corrupt, naming the file
    assert cli.main(["status", str(copy)]) == 1
    out = capsys.readouterr().out
    assert f"corrupt: {rel} (a catalog file its scenes use)" in out, out
    # every export: one line naming it, nothing published
    for fmt in ("bop", "webdataset", "hf"):
        dest = tmp_path / f"out-{fmt}"
        assert cli.main(["export", fmt, str(copy), str(dest)]) == 2, fmt
        line = _err_line(capsys)
        assert rel in line and "re-run the build command" in line, (fmt, line)
        assert not dest.exists() and not list(tmp_path.glob(f".out-{fmt}.*")), fmt
    # QA fails the catalog check, naming it (models.parquet: the dataset does not open, and
    # QA refuses in one line, as the reader does)
    if reads == "open":
        assert cli.main(["qa", str(copy), "--out", str(tmp_path / "qa")]) == 2
        assert rel in _err_line(capsys)
    else:
        assert cli.main(["qa", str(copy), "--out", str(tmp_path / "qa")]) == 1
        qa = json.loads((tmp_path / "qa" / "qa.json").read_text())
        check = next(c for c in qa["checks"] if c["name"].startswith("catalog files"))
        assert not check["passed"] and rel in check["detail"], check
    # convert refuses before writing anything
    before = hashlib.sha256((copy / paths.PLAN).read_bytes()).hexdigest()
    assert cli.main(["convert", str(copy), "--images", "png"]) == 2
    assert rel in _err_line(capsys)
    assert hashlib.sha256((copy / paths.PLAN).read_bytes()).hexdigest() == before
    # the reader, where it reads the file
    if reads is not None:
        with pytest.raises(DamagedFileError, match=rel.replace(".", r"\.")):
            ds = dataset.open(copy)
            if reads == "views":
                ds.views(80)
            if reads == "depth_views":
                ds.depth_views(_used_model(copy)["model_id"], 80)


def test_a_finalize_hashes_every_catalog_byte_whatever_the_stat_cache_says(copy, capsys):
    """A mesh changed in place where the stat cache cannot see it (its entry says the new
    stat is the recorded digest's, as on a file system whose timestamps are too coarse):
    status trusts the cache, finalize hashes every byte anyway and names the mesh."""
    from scenegen.store import assets
    from scenegen.store.manifest import _stat_key

    rel = _used_model(copy)["mesh_path"]
    assert cli.main(["status", str(copy)]) == 0  # the cache now holds every file's stat
    cache = assets.StatCache(copy)
    _flip(copy / rel)
    cache.keys[rel] = _stat_key((copy / rel).stat(), cache.keys[rel][5])
    cache.changed = True
    cache.save()
    assert cli.main(["status", str(copy)]) == 0
    capsys.readouterr()
    assert cli.main(["finalize", str(copy), "--no-qa"]) == 1
    err = capsys.readouterr().err
    assert f"{rel} checksum differs" in err and "re-run the build command" in err, err


def test_growing_a_dataset_whose_mesh_was_replaced_renders_what_a_correct_build_renders(
        built, tmp_path):
    """The hex nut's mesh replaced by another part's after the build; `build` with one more
    scene writes the mesh again from its source file (byte for byte the one it wrote),
    keeps the two shards built before (they were built from the right mesh) and renders
    the new scene exactly as the growth of an untouched copy does."""
    cfg, ds, models, labels = built
    pristine, changed = tmp_path / "pristine", tmp_path / "changed"
    shutil.copytree(ds, pristine)
    shutil.copytree(ds, changed)
    victim = _used_model(changed)
    good = (changed / victim["mesh_path"]).read_bytes()
    shutil.copy(changed / _other_model(changed, victim)["mesh_path"],
                changed / victim["mesh_path"])
    grown = cfg.__class__.from_dict(cfg.to_dict())
    grown.dataset.scenes = 3
    for out in (pristine, changed):
        rep = build(grown, out, models_dir=models, labels_path=labels, workers=1, run=QUIET)
        assert rep.ok and rep.shards_built == 1 and rep.shards_skipped == 2, (out, rep)
    assert (changed / victim["mesh_path"]).read_bytes() == good
    for kind in (paths.CROPS, paths.FRAMES):
        a = paths.shard_path(pristine, kind, 2).read_bytes()
        b = paths.shard_path(changed, kind, 2).read_bytes()
        assert a == b, kind
    assert cli.main(["status", str(changed)]) == 0
