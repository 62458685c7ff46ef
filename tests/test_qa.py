"""`scenegen qa`: a valid dataset passes; each check fails on a dataset corrupted on purpose."""

import base64
import json
import re
import shutil
from html.parser import HTMLParser

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from scenegen import cli
from scenegen.qa.report import run_qa
from scenegen.store import images, paths
from scenegen.store.hashing import sha256_file

pytestmark = [pytest.mark.blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def dataset_dir(tiny_build):
    return tiny_build[1]


def corrupted(src, dst, edit):
    """A copy of the dataset with shard 0's crops table edited, its manifest entry and status
    record updated as a buggy writer would have recorded it (size, checksum, rows)."""
    shutil.copytree(src, dst)
    f = paths.shard_path(dst, paths.CROPS, 0)
    t = pq.read_table(f)
    meta = t.schema.metadata
    t = edit(t)
    pq.write_table(t.replace_schema_metadata(meta), f, compression="zstd", row_group_size=64)
    man = json.loads((dst / paths.MANIFEST).read_text())
    man["shards"][0]["files"]["crops"]["bytes"] = f.stat().st_size
    man["shards"][0]["files"]["crops"]["sha256"] = sha256_file(f)
    man["shards"][0]["rows"] = t.num_rows
    (dst / paths.MANIFEST).write_text(json.dumps(man))
    rec = json.loads(paths.record_path(dst, 0).read_text())
    rec["files"]["crops"] = man["shards"][0]["files"]["crops"]
    rec["rows"] = t.num_rows
    paths.record_path(dst, 0).write_text(json.dumps(rec))
    paths.hashed_path(dst, 0).unlink(missing_ok=True)
    return dst


def set_column(t, name, fn):
    col = t.column(name).to_pylist()
    col = fn(col)
    return t.set_column(t.column_names.index(name), name, pa.array(col, t.schema.field(name).type))


def failed(doc):
    return {c["name"] for c in doc["checks"] if not c["passed"]}


def test_valid_dataset_passes_and_every_embedded_image_decodes(dataset_dir, capsys):
    assert cli.main(["qa", str(dataset_dir)]) == 0
    doc = json.loads((dataset_dir / "qa" / "qa.json").read_text())
    assert doc["ok"] and not failed(doc)
    html = (dataset_dir / "qa" / "report.html").read_text()

    class Imgs(HTMLParser):
        srcs = []

        def handle_starttag(self, tag, attrs):
            if tag == "img":
                self.srcs.append(dict(attrs)["src"])

    p = Imgs()
    p.feed(html)
    assert len(p.srcs) >= 10
    for src in p.srcs:
        assert src.startswith("data:image/png;base64,")  # self-contained
        img = cv2.imdecode(np.frombuffer(base64.b64decode(src.split(",", 1)[1]), np.uint8), 1)
        assert img is not None and img.size > 0
    assert not re.search(r'src="(?!data:)', html)
    assert "Summary" in html and "Integrity checks" in html
    assert any("camera 0" in c for c in re.findall(r"<figcaption[^>]*>(.*?)</figcaption>", html,
                                                   re.S))


def test_flipped_pose_fails_rotation_and_reprojection_checks(dataset_dir, tmp_path):
    def flip(t):
        def edit(col):  # turn the first rows' model by 90 degrees: R' = R Rz(90)
            for k in range(min(5, len(col))):
                R = np.asarray(col[k]).reshape(3, 3) @ np.array([[0, -1, 0], [1, 0, 0],
                                                                [0, 0, 1.0]])
                col[k] = R.ravel().tolist()
            return col
        return set_column(t, "cam_R_m2c", edit)
    _, doc, ok = run_qa(corrupted(dataset_dir, tmp_path / "d", flip), sample_size=1000)
    assert not ok and "rotations orthonormal, quaternions match" in failed(doc)


def test_shifted_mask_fails_the_reprojection_check(dataset_dir, tmp_path):
    def shift(t):
        def edit(col):
            out = []
            for data in col:
                out.append(images.encode_mask(np.roll(images.decode_mask(data), 12, axis=1)))
            return out
        return set_column(t, "mask_visib", edit)
    _, doc, ok = run_qa(corrupted(dataset_dir, tmp_path / "d", shift), sample_size=1000)
    assert not ok and "visible mask inside the reprojected silhouette (>= 99%)" in failed(doc)


def test_wrong_view_label_fails_the_recomputed_labels_check(dataset_dir, tmp_path):
    def wrong(t):
        return set_column(t, "view_80", lambda col: [(v + 40) % 80 for v in col])
    _, doc, ok = run_qa(corrupted(dataset_dir, tmp_path / "d", wrong))
    assert not ok and "view labels are the nearest views (recomputed)" in failed(doc)


def test_a_labeller_that_forgets_the_ray_correction_fails_qa(dataset_dir, tmp_path):
    """quat_allo written as the egocentric rotation, view labels computed from it (so they
    agree with the stored quat_allo): only recomputing quat_allo from the pose catches it."""
    from scenegen.posemath import labels, symmetry

    def egocentric(t):
        ego = t.column("quat_m2c").to_pylist()
        orders = t.column("sym_orders").to_pylist()
        t = set_column(t, "quat_allo", lambda col: ego)
        for n in (80, 168):
            lab = [int(labels.view_labels(np.asarray([q]), symmetry.group(o), n)["nearest"][0])
                   for q, o in zip(ego, orders)]
            t = set_column(t, f"view_{n}", lambda col, lab=lab: lab)
        return t
    _, doc, ok = run_qa(corrupted(dataset_dir, tmp_path / "d", egocentric))
    assert not ok
    assert failed(doc) == {"quat_allo is the stored pose's allocentric rotation (recomputed)"}


def test_duplicated_row_fails_the_duplicate_check(dataset_dir, tmp_path):
    def dup(t):
        return pa.concat_tables([t, t.slice(0, 1)])
    _, doc, ok = run_qa(corrupted(dataset_dir, tmp_path / "d", dup))
    assert not ok and "no duplicate sample_id" in failed(doc)


def test_truncated_shard_is_reported_not_a_crash(dataset_dir, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(dataset_dir, d)
    f = paths.shard_path(d, paths.CROPS, 1)
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    assert cli.main(["qa", str(d)]) == 1
    doc = json.loads((d / "qa" / "qa.json").read_text())
    assert "row counts match the manifest" in failed(doc)
    assert "every shard file reads" in failed(doc)


def test_partial_dataset_says_what_is_missing(dataset_dir, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(dataset_dir, d)
    man = json.loads((d / paths.MANIFEST).read_text())
    man["shards"][1]["status"] = "partial"
    (d / paths.MANIFEST).write_text(json.dumps(man))
    rec = json.loads(paths.record_path(d, 1).read_text())  # its worker died while it ran
    paths.record_path(d, 1).write_text(json.dumps({**rec, "status": "running"}))
    _, doc, ok = run_qa(d)
    assert ok and "1 of 2 shards not complete" in doc["missing"]
