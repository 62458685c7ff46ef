"""Symmetry estimated from the geometry: analytic parts, the symmetry frame, ingest, BOP."""

import json
import math

import manifold3d as m3
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from scenegen import catalog, cli
from scenegen.catalog import symmetry as est
from scenegen.config import CatalogConfig
from scenegen.crops import depth_views
from scenegen.posemath import symmetry
from scenegen.posemath.rotations import random_rotations

CFG = CatalogConfig()


def solid(m: m3.Manifold) -> trimesh.Trimesh:
    mesh = m.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def orders_of(mesh: trimesh.Trimesh) -> list[int]:
    return est.estimate(mesh.vertices, mesh.faces, CFG).orders_int


def gear(teeth: int, holes: int = 0, hole_r: float = 2.0, width: float = 6.0
         ) -> trimesh.Trimesh:
    """A spur-gear-like plate: `teeth` trapezoid teeth on a 40 mm disc, a bore, and
    `holes` mounting holes evenly on a 14 mm circle, the first on +X (a tooth is on +X)."""
    pts = []
    for k in range(teeth):
        a = 2 * math.pi * k / teeth
        w = math.pi / teeth
        for da, r in ((-0.5 * w, 20.0), (-0.25 * w, 22.0), (0.25 * w, 22.0), (0.5 * w, 20.0)):
            pts.append((r * math.cos(a + da), r * math.sin(a + da)))
    body = m3.Manifold.extrude(m3.CrossSection([pts]), width) - \
        m3.Manifold.cylinder(20, 5.0, 5.0, 64).translate((0, 0, -5))
    for k in range(holes):
        a = 2 * math.pi * k / holes
        body -= m3.Manifold.cylinder(20, hole_r, hole_r, 32).translate(
            (14 * math.cos(a), 14 * math.sin(a), -5))
    return solid(body.translate((0, 0, -width / 2)))


def test_hex_nut_has_order_6_about_its_axis_and_2_across():
    nut = trimesh.load(catalog.DEMO_DIR / "hex_nut.ply")
    assert orders_of(nut) == [2, 2, 6]


def test_washer_is_a_surface_of_revolution_with_two_fold_flips():
    washer = trimesh.creation.annulus(r_min=4.3, r_max=9.0, height=1.6, sections=96)
    assert orders_of(washer) == [2, 2, 0]


def test_cube_has_order_4_about_every_axis():
    assert orders_of(trimesh.creation.box((10, 10, 10))) == [4, 4, 4]


def test_box_with_one_off_centre_hole_has_no_symmetry():
    box = m3.Manifold.cube((40, 30, 20), True) - \
        m3.Manifold.cylinder(40, 3.0, 3.0, 32).translate((10, 5, -20))
    assert orders_of(solid(box)) == [1, 1, 1]


def test_forty_tooth_gear_has_order_40_and_two_holes_break_it_to_two():
    assert orders_of(gear(40)) == [2, 2, 40]
    assert orders_of(gear(40, holes=2)) == [2, 2, 2]
    assert orders_of(gear(40, holes=5)) == [2, 1, 5]


def test_two_small_holes_break_a_gear_whatever_their_area():
    # a 44-tooth, 5 mm gear (66 mm pitch circle) with two holes of 0.6 mm radius: their walls
    # are under the outlier fraction (0.5% of the surface), but a one-tooth turn moves them
    # farther than 1.5% of the diameter, which a camera sees
    from scenegen.catalog import generate as gen
    from scenegen.catalog.normalise import normalise

    r = 1.5 * 44 / 2
    body = gen.bolt_circle(gen._toothed(44, r, 1.5, 5.0) - gen.cyl(r * 0.25, 1000, -500), 2,
                           r * 0.55, r * 0.018)
    mesh, _, _ = normalise(solid(body), CFG)
    unbounded = CatalogConfig(symmetry_outlier_max_move=0.49)  # the rule without the bound
    assert est.estimate(mesh.vertices, mesh.faces, unbounded).orders_int == [2, 2, 44]
    assert orders_of(mesh) == [2, 2, 2]


def test_slightly_noisy_mesh_keeps_its_orders():
    nut = trimesh.load(catalog.DEMO_DIR / "hex_nut.ply")
    v, f = trimesh.remesh.subdivide_to_size(nut.vertices, nut.faces, max_edge=1.0)
    diam = np.linalg.norm(np.ptp(v, axis=0))
    noisy = v + np.random.default_rng(0).normal(scale=0.0005 * diam, size=v.shape)
    assert orders_of(trimesh.Trimesh(noisy, f)) == [2, 2, 6]


def test_three_lobed_part_gets_an_origin_on_its_axis_not_its_box_centre():
    tri = [(10 * math.cos(a), 10 * math.sin(a)) for a in np.radians([90, 210, 330])]
    part = solid(m3.Manifold.extrude(m3.CrossSection([tri]), 5.0))
    part.apply_translation(-part.bounds.mean(axis=0))  # the box centre is off the axis
    e = est.estimate(part.vertices, part.faces, CFG)
    assert e.orders_int == [2, 1, 3]
    centroid_xy = part.triangles_center.T @ part.area_faces / part.area
    assert np.allclose(e.origin[:2], centroid_xy[:2], atol=1e-6)
    assert abs(e.origin[1]) > 0.5  # the box centre (origin of the input) is 1.25 mm away


@pytest.mark.slow
def test_rotated_nut_comes_back_with_the_same_orders_frame_and_depth_views(tmp_path):
    src = tmp_path / "models"
    src.mkdir()
    nut = trimesh.load(catalog.DEMO_DIR / "hex_nut.ply")
    nut.export(src / "nut.ply")
    R = random_rotations(np.random.default_rng(3), 1)[0]
    turned = nut.copy()
    turned.apply_transform(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
    turned.apply_translation([7.0, -3.0, 11.0])
    turned.export(src / "nut_turned.stl")
    res = catalog.ingest(src, tmp_path / "cat", CFG, progress=False)
    recs = {r.source_path: r for r in res.records}
    a, b = recs["nut.ply"], recs["nut_turned.stl"]
    assert a.sym_orders == b.sym_orders == [2, 2, 6]
    assert a.sym_source == b.sym_source == "estimated"
    k = 1e-3  # both files are in mm (the default unit): the transform includes mm -> m
    assert a.units == b.units == "mm"
    assert np.allclose(np.asarray(a.source_to_model).reshape(4, 4)[:3, :3], np.eye(3) * a.scale * k)
    # the stored transform undoes the rotation, up to an element of the nut's group
    Tb = np.asarray(b.source_to_model).reshape(4, 4)
    M = Tb[:3, :3] / (b.scale * k) @ R
    group = symmetry.group([2, 2, 6]).sampled()
    err = min(np.degrees(np.arccos(np.clip((np.trace(g.T @ M) - 1) / 2, -1, 1))) for g in group)
    assert err < 0.5, err
    # and maps the turned file's vertices onto the model mesh
    mb = trimesh.load(tmp_path / "cat" / b.mesh_path)
    ma = trimesh.load(tmp_path / "cat" / a.mesh_path)
    mapped = turned.vertices @ Tb[:3, :3].T + Tb[:3, 3]
    gap, _ = cKDTree(mb.vertices).query(mapped)  # the same vertices, moved by T
    assert gap.max() < 1e-3 * b.diameter
    # identical depth views: the two model meshes are the same point set
    da = depth_views.depth_views(ma.vertices, ma.faces, 80, 32)["depth"]
    db = depth_views.depth_views(mb.vertices, mb.faces, 80, 32)["depth"]
    assert np.mean(np.abs(da - db) > 0.05) < 0.01


def test_hand_label_wins_and_a_disagreement_is_reported(tmp_path):
    src = tmp_path / "models"
    src.mkdir()
    trimesh.creation.box((10, 10, 10)).export(src / "cube.stl")
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"models": {"cube.stl": {"sym_orders": [2, 2, 2]}}}))
    res = catalog.ingest(src, tmp_path / "cat", CFG, labels=labels, progress=False)
    (rec,) = res.records
    assert rec.sym_orders == [2, 2, 2] and rec.sym_source == "label"
    assert rec.sym_orders_estimated == [4, 4, 4]
    assert "disagrees" in rec.sym_note and "disagrees" in res.summary()


@pytest.mark.slow
def test_models_info_is_bop_shaped_and_round_trips_the_orders(demo_catalog):
    info = json.loads((demo_catalog / "models_info.json").read_text())
    recs = {r.model_id: r for r in catalog.read_catalog(demo_catalog) if r.status == "ok"}
    assert sorted(int(k) for k in info) == list(range(1, len(recs) + 1))
    for entry in info.values():
        rec = recs[entry["scenegen_model_id"]]
        assert entry["diameter"] == pytest.approx(rec.diameter * 1000)
        assert entry["size_x"] == pytest.approx(rec.extents[0] * 1000)
        assert symmetry.orders_to_ints(symmetry.from_bop(entry)) == rec.sym_orders


def test_textured_obj_and_glb_are_read_for_their_geometry(tmp_path):
    import cv2
    from PIL import Image

    src = tmp_path / "models"
    src.mkdir()
    cv2.imwrite(str(src / "wood.png"), np.full((8, 8, 3), 120, np.uint8))
    (src / "part.mtl").write_text("newmtl wood\nKd 1 1 1\nmap_Kd wood.png\n")
    b = trimesh.creation.box((10, 10, 10))
    lines = ["mtllib part.mtl", "usemtl wood"] + [f"v {x} {y} {z}" for x, y, z in b.vertices]
    lines += ["vt 0 0", "vt 1 0", "vt 0 1"] + [f"f {i + 1}/1 {j + 1}/2 {k + 1}/3"
                                              for i, j, k in b.faces]
    (src / "part.obj").write_text("\n".join(lines) + "\n")
    g = trimesh.creation.box((10, 20, 30))
    g.visual = trimesh.visual.TextureVisuals(
        uv=np.random.default_rng(1).random((len(g.vertices), 2)),
        image=Image.fromarray(np.full((8, 8, 3), 200, np.uint8)))
    g.export(src / "textured.glb")
    recs = {r.source_path: r for r in catalog.ingest(src, tmp_path / "cat", CFG,
                                                     progress=False).records}
    assert recs["part.obj"].status == "ok" and recs["part.obj"].sym_orders == [4, 4, 4]
    assert recs["textured.glb"].status == "ok" and recs["textured.glb"].sym_orders == [2, 2, 2]
    assert "wood.png" not in recs  # the texture is not a model


@pytest.mark.slow
def test_symmetry_command_scores_a_catalog_against_labels(demo_catalog, capsys, tmp_path):
    out = tmp_path / "sym.json"
    assert cli.main(["models", "symmetry", str(demo_catalog), "--eval",
                     str(catalog.DEMO_LABELS), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["eval"]["exact"] == 1.0 and doc["eval"]["class_mean_f1"] == 1.0
    assert "class-mean F1 1.000" in capsys.readouterr().out


def test_evaluate_counts_per_class_precision_and_recall():
    truth = {"a": [2, 2, 6], "b": [1, 1, 0], "c": [1, 1, 1]}
    pred = {"a": [2, 2, 6], "b": [1, 1, 0], "c": [1, 1, 2]}
    s = est.evaluate(pred, truth)
    assert s["exact"] == pytest.approx(2 / 3)
    assert s["per_class"]["1"]["recall"] == pytest.approx(4 / 5)
    assert s["per_class"]["2"]["precision"] == pytest.approx(2 / 3)
    assert list(s["disagreements"]) == ["c"]


def test_eval_prints_what_decided_each_disagreement(tmp_path, capsys):
    from scenegen.catalog import generate as gen

    r = 1.5 * 44 / 2
    body = gen.bolt_circle(gen._toothed(44, r, 1.5, 5.0) - gen.cyl(r * 0.25, 1000, -500), 2,
                           r * 0.55, r * 0.018)
    (tmp_path / "m").mkdir()
    solid(body).export(tmp_path / "m" / "gear.stl")
    (tmp_path / "labels.json").write_text(json.dumps({"models": {"gear.stl": {"sym_orders": [2, 2, 2]}}}))
    assert cli.main(["models", "ingest", str(tmp_path / "m"), "--out", str(tmp_path / "c")]) == 0
    assert cli.main(["models", "symmetry", str(tmp_path / "c"), "--eval", str(tmp_path / "labels.json"),
                     "--set", "catalog.symmetry_outlier_max_move=0.49"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "differs: gear.stl" in x)
    assert "Z: 0." in line and "farthest" in line and "limits:" in line, line
