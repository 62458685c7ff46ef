"""The procedural catalog: deterministic, watertight, labelled by construction, and the
geometric estimator agrees with the construction labels."""

import json

import numpy as np
import pytest
import trimesh

from scenegen import catalog, cli
from scenegen.catalog import cad, generate, normalise
from scenegen.catalog import symmetry as est
from scenegen.config import CatalogConfig
from scenegen.posemath.symmetry import is_valid, normalize_orders


def test_same_seed_same_parts_and_labels(tmp_path):
    a = generate.generate(25, 3, tmp_path / "a", progress=False)
    b = generate.generate(25, 3, tmp_path / "b", progress=False)
    c = generate.generate(25, 4, tmp_path / "c", progress=False)
    la, lb = json.loads(a.read_text())["models"], json.loads(b.read_text())["models"]
    assert la == lb
    assert all((tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes() for n in la)
    assert json.loads(c.read_text())["models"] != la


def test_at_least_50_families_every_label_a_closed_group_every_part_watertight(tmp_path):
    assert len(generate.FAMILIES) >= 50
    labels = json.loads(generate.generate(2 * len(generate.FAMILIES), 0, tmp_path,
                                          threads=True, progress=False).read_text())["models"]
    assert {v["family"] for v in labels.values()} == set(generate.FAMILIES)
    for name, v in labels.items():
        assert is_valid(normalize_orders(v["sym_orders"])), name
        assert v["watertight"], name
        assert (tmp_path / name).stat().st_size > 0


def test_a_catalog_of_300_is_300_distinct_shapes_about_half_with_at_most_a_half_turn(
        tmp_path):
    """Families of a few standard sizes run out of them: a part repeating an earlier one's
    shape is drawn again (then from the next family), so no two files are alike; as in a
    hardware catalog, about half the parts have no symmetry or a single 2-fold axis."""
    import hashlib

    labels = json.loads(generate.generate(300, 11, tmp_path, progress=False).read_text())
    digests = {hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in labels["models"]}
    assert len(digests) == 300
    low = [v for v in labels["models"].values()
           if sorted(v["sym_orders"]) in ([1, 1, 1], [1, 1, 2])]
    assert 0.4 <= len(low) / 300 <= 0.6, len(low)
    with pytest.raises(ValueError, match="fewer distinct shapes"):
        generate.generate(40, 0, tmp_path / "few", families=["square_nut"], progress=False)


def test_a_small_feature_is_tested_the_socket_of_a_long_cap_screw():
    """An M10 x 100 socket cap screw: its 8 mm hex socket is a few tenths of a percent of the
    surface but 8 % of the screw's length across, which a crop resolves. The estimator's
    points on sharp edges find it (6-fold); with surface points alone
    (symmetry_edge_samples = 0) the screw passes as round."""
    d, _, *_ = generate.ISO["M10"]
    dk, kh, ss = generate.ISO["M10"][8:11]
    length = 100.0
    screw = (generate.cyl(dk / 2, kh, length) - generate.hex_af(ss, kh, length + kh * 0.45)
             + generate.cyl(d / 2, length, 0))
    m = screw.to_mesh()
    mesh, _, _ = normalise(trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3],
                                           np.asarray(m.tri_verts)), CatalogConfig())
    assert est.estimate(mesh.vertices, mesh.faces, CatalogConfig()).orders_int == [1, 1, 6]
    blind = est.estimate(mesh.vertices, mesh.faces, CatalogConfig(symmetry_edge_samples=0))
    assert blind.orders_int == [1, 1, 0]


def test_what_breaks_symmetry_is_in_the_label():
    Z, X = generate.Z, generate.X
    assert generate.frame_orders([(Z, 6), (X, 2)]) == [2, 2, 6]  # hex nut
    assert generate.frame_orders([(Z, 6)]) == [1, 1, 6]  # chamfer or flange on one face
    assert generate.frame_orders([(Z, 5), (X, 2)]) == [2, 1, 5]  # odd bolt circle
    assert generate.frame_orders([(X, 2)]) == [1, 1, 2]  # keyway: only the flip remains
    assert generate.frame_orders([(Z, generate.INF), (X, 2)]) == [2, 2, 0]  # washer
    assert generate.frame_orders([]) == [1, 1, 1]  # one off-centre hole


@pytest.mark.slow
def test_estimator_agrees_with_construction_on_a_sample_of_30(tmp_path):
    """The CI sample of the benchmark (benchmarks/catalog/bench_symmetry_catalog.py runs hundreds):
    random orientations, five formats, threads on every third part's family that has them."""
    cfg = CatalogConfig()
    agree, total = [], 0
    for threads, seed, n in ((False, 11, 20), (True, 12, 10)):
        folder = tmp_path / f"t{int(threads)}"
        labels = json.loads(generate.generate(n, seed, folder, threads=threads,
                                              formats=generate.FORMATS, random_orientation=True,
                                              progress=False).read_text())["models"]
        for name, v in labels.items():
            mesh, _, _ = normalise(cad.load(folder / name).mesh, cfg)
            got = est.estimate(mesh.vertices, mesh.faces, cfg).orders_int
            agree.append((name, v["sym_orders"], got))
            total += 1
    wrong = [a for a in agree if a[1] != a[2]]
    assert len(wrong) <= 0.02 * total, wrong


@pytest.mark.slow
def test_generated_folder_builds_like_any_models_folder(tmp_path):
    path = generate.generate(3, 5, tmp_path / "parts", families=["hex_nut", "washer", "plate"],
                             progress=False)
    res = catalog.ingest(tmp_path / "parts", tmp_path / "cat", CatalogConfig(), labels=path,
                         progress=False)
    assert len(res.ok) == 3
    for r in res.ok:
        assert r.sym_source == "label" and not r.sym_note, (r.source_path, r.sym_note)
        m = trimesh.load(tmp_path / "cat" / r.mesh_path)
        assert np.linalg.norm(m.extents) == pytest.approx(0.2, rel=1e-6)


def test_generate_command_writes_parts_and_says_how_to_build(tmp_path, capsys):
    assert cli.main(["models", "generate", "--count", "4", "--seed", "2", "--out",
                     str(tmp_path / "g"), "--formats", "ply,glb"]) == 0
    assert sorted(p.suffix for p in (tmp_path / "g").iterdir()) == [".glb", ".glb", ".json",
                                                                     ".ply", ".ply"]
    assert "scenegen build --models" in capsys.readouterr().out
    assert cli.main(["models", "generate", "--count", "2", "--out", str(tmp_path / "h"),
                     "--families", "hex_nut,bogus"]) == 2


def test_every_label_holds_about_the_frame_it_states(tmp_path):
    """About its own `source_to_symmetry` (not the file's axes), every labelled rotation maps
    the part onto itself, checked on one part of every family with exact point-to-mesh
    distances (not the estimator's): an outside tool can check a label without searching
    for its axes."""
    import math

    from scenegen.posemath.rotations import axis_angle_matrix

    path = generate.generate(len(generate.FAMILIES), 1, tmp_path, random_orientation=True,
                             formats=("stl",), progress=False)
    labels = json.loads(path.read_text())["models"]
    assert {v["family"] for v in labels.values()} == set(generate.FAMILIES)
    checked = 0
    for name, lab in labels.items():
        mesh = trimesh.load(tmp_path / name)
        T = np.asarray(lab["source_to_symmetry"]).reshape(4, 4)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
        assert np.linalg.det(T[:3, :3]) > 0
        pts = trimesh.sample.sample_surface(mesh, 600, seed=0)[0]
        diam = float(np.linalg.norm(mesh.extents))
        local = pts @ T[:3, :3].T + T[:3, 3]
        for axis, n in zip(np.eye(3), lab["sym_orders"]):
            angle = math.radians(37.0) if n == 0 else 2 * math.pi / n
            if n == 1:
                continue
            moved = (local @ axis_angle_matrix(axis, angle).T - T[:3, 3]) @ T[:3, :3]
            d = trimesh.proximity.closest_point(mesh, moved)[1]
            assert np.quantile(d, 0.99) < 0.005 * diam and d.max() < 0.015 * diam, (
                name, lab["sym_orders"], axis, float(d.max() / diam))
            checked += 1
    assert checked > 50


@pytest.mark.slow
def test_a_labelled_frame_is_the_model_frame_and_a_wrong_one_is_reported(tmp_path):
    src = tmp_path / "parts"
    path = generate.generate(8, 3, src, random_orientation=True, progress=False)
    doc = json.loads(path.read_text())
    res = catalog.ingest(src, tmp_path / "cat", CatalogConfig(), labels=path, progress=False)
    recs = {r.source_path: r for r in res.ok}
    assert len(recs) == 8
    for name, lab in doc["models"].items():
        r = recs[name]
        L = np.asarray(lab["source_to_symmetry"]).reshape(4, 4)
        T = np.asarray(r.source_to_model).reshape(4, 4)
        s = np.cbrt(np.linalg.det(T[:3, :3]))
        assert np.allclose(T[:3, :3] / s, L[:3, :3], atol=1e-6), name  # the label's axes
        origin = np.linalg.inv(L) @ [0, 0, 0, 1]
        assert np.allclose(T @ origin, [0, 0, 0, 1], atol=1e-6), name  # on the label's origin
        assert "labelled symmetry frame's Z axis" not in r.reason, (name, r.reason)
    # a label whose frame is turned 30 degrees off the part's axes: used, and reported
    from scenegen.posemath.rotations import axis_angle_matrix

    name = next(k for k, v in doc["models"].items() if v["sym_orders"][2] != 1)
    L = np.asarray(doc["models"][name]["source_to_symmetry"]).reshape(4, 4)
    L[:3] = np.block([[axis_angle_matrix([1.0, 0, 0], np.radians(30)), np.zeros((3, 1))]]) @ L
    doc["models"][name]["source_to_symmetry"] = L.ravel().tolist()
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(doc))  # the other parts come from the cache
    res = catalog.ingest(src, tmp_path / "cat", CatalogConfig(), labels=wrong, progress=False)
    r = next(r for r in res.ok if r.source_path == name)
    assert "labelled symmetry frame's Z axis is 30.0 degrees" in r.reason, r.reason


def test_a_label_may_take_any_of_several_equal_axes_as_its_z():
    """A D2 part's three half turns are alike: a labelled Z along the estimate's X is no
    disagreement; with one 2-fold axis it is."""
    from types import SimpleNamespace

    from scenegen.catalog.ingest import _frame_disagreement

    frame = np.eye(4)
    frame[:3, :3] = [[0, 1, 0], [0, 0, 1], [1, 0, 0]]  # the label's Z is the estimate's X
    d2 = SimpleNamespace(orders_int=[2, 2, 2], transform=lambda: np.eye(4))
    assert _frame_disagreement(frame, d2) == ""
    c2 = SimpleNamespace(orders_int=[1, 1, 2], transform=lambda: np.eye(4))
    assert "90.0 degrees" in _frame_disagreement(frame, c2)
