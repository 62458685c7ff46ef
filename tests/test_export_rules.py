"""Every export under the one skeleton (scenegen/export/publish.py): the completeness rule with
digests, DEST's writer lock, a folder per process, no DEST that is, holds or lies inside
the source, and the final rename. Each case is one a hostile user found (issue 54): before
the skeleton, `export hf` exited 0 on every one of them."""

import hashlib
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from conftest import _paused, _wait_for_pause

from scenegen import cli, dataset
from scenegen.store import paths

pytestmark = pytest.mark.blender


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _scenegen(*args, env=None):
    import os

    return subprocess.Popen([sys.executable, "-m", "scenegen", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **(env or {})})


@pytest.fixture
def ds(tiny_build, tmp_path):
    """A copy of the tiny build to damage."""
    _, out, *_ = tiny_build
    copy = tmp_path / "ds"
    shutil.copytree(out, copy)
    return copy


def _one_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


@pytest.mark.parametrize("fmt", ["hf", "bop"])
def test_a_dest_that_is_holds_or_lies_in_the_dataset_is_refused_and_nothing_changes(
        ds, tmp_path, capsys, fmt):
    (tmp_path / "keep.txt").write_text("the parent's own file")
    before = _digests(tmp_path)
    for dest, words in ((ds, "is the dataset itself"), (ds / "sub", "lies inside the dataset"),
                        (ds / "crops" / "x", "lies inside the dataset"),
                        (ds / "..", "holds the dataset"), (tmp_path, "holds the dataset")):
        assert cli.main(["export", fmt, str(ds), str(dest), "--force"]) == 2, dest
        assert words in _one_error(capsys), dest
        assert _digests(tmp_path) == before, dest


@pytest.mark.parametrize("fmt", ["hf", "bop"])
def test_a_shard_whose_bytes_differ_from_its_record_is_never_exported(ds, tmp_path, capsys, fmt):
    """The same rows and footer, one pose moved by 50 m: `status` calls it corrupt, and so
    does every export (before a byte of it is written anywhere)."""
    path = paths.shard_path(ds, paths.CROPS, 0)
    table = pq.read_table(path)
    t = table.column("cam_t_m2c").to_pylist()
    t[0] = [t[0][0] + 50.0, *t[0][1:]]
    table = table.set_column(table.column_names.index("cam_t_m2c"), "cam_t_m2c", [t])
    pq.write_table(table, path, compression="zstd", write_page_checksum=True)
    dest = tmp_path / "out"
    assert cli.main(["export", fmt, str(ds), str(dest)]) == 2
    line = _one_error(capsys)
    assert "shard 0 (scenes 0..0): corrupt: crops/shard-00000.parquet" in line, line
    assert not dest.exists() and not list(tmp_path.glob(".out.partial*"))


def test_a_shard_changed_after_the_judgement_is_refused_as_it_is_read(ds):
    from scenegen.errors import DamagedFileError
    from scenegen.export.publish import Source, complete_shards

    man, shards, _ = complete_shards(ds)
    source = Source(ds, man, shards, [], "x")
    assert len(source.rows(paths.CROPS, shards[0])) > 0
    path = paths.shard_path(ds, paths.CROPS, 0)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 1
    path.write_bytes(bytes(data))
    with pytest.raises(DamagedFileError, match="bytes are not those recorded"):
        source.rows(paths.CROPS, shards[0])
    path.unlink()
    with pytest.raises(DamagedFileError, match="missing"):
        source.rows(paths.CROPS, shards[0])


@pytest.mark.parametrize("fmt", ["hf", "bop"])
def test_a_deleted_crop_file_is_one_line_naming_it(ds, tmp_path, capsys, fmt):
    paths.shard_path(ds, paths.CROPS, 1).unlink()
    assert cli.main(["export", fmt, str(ds), str(tmp_path / "out")]) == 2
    assert "crops/shard-00001.parquet is missing" in _one_error(capsys)
    assert not (tmp_path / "out").exists()


def test_hf_refuses_a_split_file_listing_a_model_twice_and_a_binary_citation(ds, tmp_path, capsys):
    mids = sorted(dataset.open(ds).models)
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"train": mids[:2], "test": mids[1:]}))
    assert cli.main(["export", "hf", str(ds), str(tmp_path / "a"), "--split-file", str(split)]) == 2
    line = _one_error(capsys)
    assert mids[1] in line and "'train' and 'test'" in line, line
    with pytest.raises(Exception, match="in both"):
        dataset.open(ds, split_file=split)  # the reader keeps the same rule
    binary = tmp_path / "cite.bib"
    binary.write_bytes(bytes(range(256)))
    assert cli.main(["export", "hf", str(ds), str(tmp_path / "b"), "--citation", str(binary)]) == 2
    assert "not UTF-8" in _one_error(capsys)
    binary.write_bytes(b"@article{x,\x00\x01 title={y}}")
    assert cli.main(["export", "hf", str(ds), str(tmp_path / "b"), "--citation", str(binary)]) == 2
    assert "control characters" in _one_error(capsys)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_hf_never_replaces_a_folder_that_holds_no_export(ds, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    assert cli.main(["export", "hf", str(ds), str(mine), "--force"]) == 2
    assert "not a scenegen export" in _one_error(capsys)
    assert (mine / "notes.txt").read_text() == "mine"


def test_two_hf_exports_into_one_dest_cannot_both_succeed(tiny_build, tmp_path):
    """The second is refused at once naming the first (or waits with --wait); DEST is then
    the whole of one export, never a card without its data."""
    _, ds, *_ = tiny_build
    dest = tmp_path / "hf"
    first = _scenegen("export", "hf", ds, dest, env=_paused(tmp_path, "export-locked", 8))
    _wait_for_pause(first, tmp_path, "export-locked")
    second = _scenegen("export", "hf", ds, dest, "--force")
    out, err = second.communicate(timeout=120)
    assert second.returncode == 2, out + err
    line, = err.strip().splitlines()
    assert f"pid {first.pid}" in line and "scenegen export hf" in line and "--wait" in line, line
    # the folder named is DEST, not the parent its lock lies in
    assert line.startswith(f"error: {dest}: ") and "is writing it now" in line, line
    waiting = _scenegen("export", "hf", ds, dest, "--force", "--wait")
    out, err = waiting.communicate(timeout=300)
    assert waiting.returncode == 0 and "waiting for it" in err, out + err
    assert first.wait(timeout=60) == 0, first.communicate()
    assert (dest / "README.md").exists() and list((dest / "data").glob("*.parquet"))
    rows = sum(pq.read_metadata(p).num_rows for p in (dest / "data").glob("*.parquet"))
    assert rows == len(dataset.open(ds))
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name or ".old-" in p.name]


def test_an_export_stopped_between_its_final_renames_leaves_the_last_export(tiny_build, tmp_path):
    """SIGKILL after DEST was renamed aside and before the new export took its name: the next
    export puts the last one back first, then replaces it whole."""
    _, ds, *_ = tiny_build
    dest = tmp_path / "hf"
    assert cli.main(["export", "hf", str(ds), str(dest)]) == 0
    want = _digests(dest)
    proc = _scenegen("export", "hf", ds, dest, "--force", env=_paused(tmp_path, "export-swap"))
    _wait_for_pause(proc, tmp_path, "export-swap")
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert not dest.exists() and list(tmp_path.glob(".hf.old-*"))
    assert cli.main(["export", "hf", str(ds), str(dest), "--force"]) == 0
    assert _digests(dest) == want
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name or ".old-" in p.name]


def test_bop_eval_with_a_python_that_is_not_one_is_one_line(tmp_path, capsys):
    dest = tmp_path / "mine"
    dest.mkdir()
    (dest / "bop_dataset_params.py").write_text("")
    result = tmp_path / "m_mine-train-pbr.csv"
    result.write_text("scene_id,im_id,obj_id,score,R,t,time\n")
    assert cli.main(["export", "bop-eval", str(dest), str(result), "--python", "/bin/true"]) == 2
    assert "did not say where bop_toolkit_lib is" in _one_error(capsys)


@pytest.mark.parametrize("flag, words", [(["--max-parallel", "0"], "--max-parallel 0"),
                                         (["--cpus-per-task", "0"], "--cpus-per-task 0"),
                                         (["--time", "0"], "--time 0"),
                                         (["--memory", "8XB"], "--memory 8XB")])
def test_a_cluster_ingest_refuses_task_options_that_cannot_work_before_planning(
        tmp_path, capsys, flag, words):
    from scenegen import catalog

    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models)
    out = tmp_path / "cat"
    assert cli.main(["models", "ingest", str(models), "--out", str(out), "--backend", "slurm",
                     "--dry-run", *flag]) == 2
    assert words in _one_error(capsys)
    assert not (out / "ingest").exists()
