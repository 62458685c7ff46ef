"""A dataset written by an older scenegen still reads: tests/data/schema3 is a real build
(one varied scene, three demo parts, 32 px crops) written by main at schema 3 (7c47500), the
schema before this one, committed as it was written (less its cache and locks)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from scenegen import dataset
from scenegen.store import schema

FIXTURE = Path(__file__).parent / "data" / "schema3"


def test_a_shard_of_the_previous_schema_reads_by_index_and_by_batch():
    meta = pq.read_schema(FIXTURE / "crops" / "shard-00000.parquet").metadata
    assert meta[b"scenegen.schema_version"] == b"3" != schema.SCHEMA_VERSION.encode()
    ds = dataset.open(FIXTURE)
    assert len(ds) == 6
    s = ds[0]
    assert s["rgb"].shape == (32, 32, 3) and s["mask"].any() and (s["depth"] > 0).any()
    assert set(schema.LABEL_FIELDS) <= set(s)
    b = ds.batch(range(len(ds)))
    assert b["rgb"].shape == (6, 32, 32, 3) and b["cam_R_m2c"].shape == (6, 3, 3)
    assert [b["sample_id"][i] for i in range(6)] == [ds[i]["sample_id"] for i in range(6)]
    assert np.array_equal(b["rgb"][3], ds[3]["rgb"])
    # the labels are what they were written as: the pose reprojects into the crop
    K = np.asarray(s["crop_K"]).reshape(3, 3)
    u = K @ np.asarray(s["cam_t_m2c"])
    x, y = u[:2] / u[2]
    assert 0 <= x < 32 and 0 <= y < 32


def test_a_column_an_older_shard_lacks_is_given_its_documented_value(tmp_path):
    """A shard written before a column existed (here: obj_id and the BOP boxes, added in
    schema 3, taken out of a copy of the fixture and its version set back to 2) serves it at
    schema.ABSENT's value, by index, batch and sampled rows."""
    from scenegen.store.hashing import sha256_file
    from scenegen.store.manifest import atomic_write_text

    out = tmp_path / "ds"
    shutil.copytree(FIXTURE, out)
    path = out / "crops" / "shard-00000.parquet"
    table = pq.read_table(path)
    gone = [n for n, (since, _) in schema.ABSENT.items() if since == "3"]
    table = table.drop_columns(gone)
    meta = {**table.schema.metadata, b"scenegen.schema_version": b"2"}
    pq.write_table(table.replace_schema_metadata(meta), path, write_page_checksum=True)
    man = json.loads((out / "manifest.json").read_text())
    for s in man["shards"]:
        s["files"]["crops"] = {"bytes": path.stat().st_size, "sha256": sha256_file(path)}
    atomic_write_text(out / "manifest.json", json.dumps(man, indent=1))
    ds = dataset.open(out)
    b = ds.batch([0, 1])
    for name in gone:
        _, value = schema.ABSENT[name]
        assert np.array_equal(b[name][0], np.asarray(value)), name
        assert np.array_equal(np.asarray(ds[1][name]), np.asarray(value)), name
        assert np.array_equal(np.asarray(ds.rows_sampled([1])[0][name]), np.asarray(value))
    assert b["rgb"].shape == (2, 32, 32, 3)


@pytest.mark.parametrize("name", list(schema.ABSENT))
def test_every_absent_value_is_a_crop_column_of_its_type(name):
    since, value = schema.ABSENT[name]
    kind = dict((n, t) for n, t, _ in schema.CROP_COLUMNS)[name]
    assert int(since) <= int(schema.SCHEMA_VERSION)
    if kind.endswith("]"):
        assert len(value) == int(kind[kind.rindex("[") + 1:-1])
    pa.array([value])  # an Arrow value


def test_finalize_of_the_schema_3_fixture_says_each_shard_is_stale_and_how_to_rebuild(
        tmp_path, capsys):
    """finalize judges the fixture by the one completeness rule: a schema-3 shard is stale to
    a scenegen that writes schema 4 (a dataset never mixes them), one line a shard naming
    both schemas and the fix, exit 1, nothing rewritten; the reader still serves it."""
    from scenegen import cli

    out = tmp_path / "ds"
    shutil.copytree(FIXTURE, out)
    before = (out / "manifest.json").read_bytes()
    assert cli.main(["finalize", str(out), "--no-qa"]) == 1
    got = capsys.readouterr()
    line, = [ln for ln in (got.out + got.err).splitlines() if ln.strip().startswith("shard 0")]
    assert f"written in schema 3, this scenegen writes schema {schema.SCHEMA_VERSION}" in line
    assert "re-running the build rewrites it" in line, line
    assert (out / "manifest.json").read_bytes() == before
    assert len(dataset.open(out)) == 6
