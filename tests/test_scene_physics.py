"""Scene specs, PyBullet settling and the camera rig, against analytic answers."""

import math

import numpy as np
import pytest
import trimesh

from scenegen import catalog, scene
from scenegen.config import CameraConfig, Config, PhysicsConfig
from scenegen.scene import cameras
from scenegen.scene.physics import Body, simulate


def _shape(tmp_path, mesh, name):
    path = tmp_path / f"{name}.obj"
    mesh.export(path)
    return str(path)


def test_sphere_dropped_on_the_table_rests_with_its_centre_at_its_radius(tmp_path):
    r = 0.03
    path = _shape(tmp_path, trimesh.creation.icosphere(subdivisions=4, radius=r), "sphere")
    cfg = PhysicsConfig()
    res = simulate([Body(path, 0.1, [0, 0, 0])], np.array([[0.0, 0.0, 0.2]]),
                   np.array([[1.0, 0, 0, 0]]), cfg)
    assert not res.hit_time_limit
    assert res.positions[0, 2] == pytest.approx(r, abs=1.5e-3)  # icosphere facets sit a bit low


def test_box_comes_to_rest_flat(tmp_path):
    path = _shape(tmp_path, trimesh.creation.box((0.1, 0.06, 0.02)), "box")
    q = np.array([[math.cos(0.3), math.sin(0.3) / math.sqrt(2), math.sin(0.3) / math.sqrt(2), 0]])
    res = simulate([Body(path, 0.2, [0, 0, 0])], np.array([[0.0, 0.0, 0.15]]), q, PhysicsConfig())
    from scenegen.posemath.rotations import quat_to_matrix

    up = quat_to_matrix(res.quats[0]).T @ np.array([0, 0, 1.0])  # world up in the box frame
    assert np.max(np.abs(up)) == pytest.approx(1.0, abs=2e-3)  # a face normal points up
    half = {0: 0.05, 1: 0.03, 2: 0.01}[int(np.argmax(np.abs(up)))]
    assert res.positions[0, 2] == pytest.approx(half, abs=1.5e-3)


def test_settled_demo_scenes_stay_on_and_above_the_table(demo_catalog):
    cfg = Config()
    recs = [r for r in catalog.read_catalog(demo_catalog) if r.status == "ok"]
    models = {r.model_id: r for r in recs}
    for i in range(6):
        spec = scene.settle_scene(scene.sample_scene(cfg, recs, 7, i), models, demo_catalog, cfg)
        assert spec["status"] == "ok", spec["reason"]
        for obj in spec["objects"]:
            R, t = scene.world_pose(obj)
            mesh = trimesh.load(demo_catalog / models[obj["model_id"]].mesh_path)
            z = (mesh.vertices @ R.T + t)[:, 2]
            assert z.min() > -cfg.physics.penetration_tolerance_m
            assert abs(t[0]) <= 0.5 and abs(t[1]) <= 0.5
        st = spec["physics"]
        assert st["steps"] > 0 and st["sim_time_s"] <= cfg.physics.time_limit_s + 1e-9


def test_scene_started_interpenetrating_is_resampled(demo_catalog):
    cfg = Config()
    recs = [r for r in catalog.read_catalog(demo_catalog) if r.status == "ok"]
    models = {r.model_id: r for r in recs}
    spec = scene.sample_scene(cfg, recs, 0, 0)
    n = len(spec["objects"])
    same_place = np.tile([0.0, 0.0, 0.2], (n, 1))
    ident = np.tile([1.0, 0, 0, 0], (n, 1))
    out = scene.settle_scene(spec, models, demo_catalog, cfg,
                             first_placement=(list(range(n)), same_place, ident))
    assert out["physics"]["restarts"] >= 1
    assert "interpenetrating" in out["physics"]["restart_reasons"][0]
    assert out["status"] == "ok"


def test_same_seed_same_json_and_another_seed_another_scene(demo_catalog):
    cfg = Config()
    recs = [r for r in catalog.read_catalog(demo_catalog) if r.status == "ok"]
    models = {r.model_id: r for r in recs}
    a = scene.settle_scene(scene.sample_scene(cfg, recs, 3, 5), models, demo_catalog, cfg)
    b = scene.settle_scene(scene.sample_scene(cfg, recs, 3, 5), models, demo_catalog, cfg)
    for s in (a, b):
        s["physics"].pop("wall_s")
    assert scene.spec_json(a) == scene.spec_json(b)
    c = scene.sample_scene(cfg, recs, 4, 5)
    assert scene.spec_json(c) != scene.spec_json(scene.sample_scene(cfg, recs, 3, 5))
    assert scene.sample_scene(cfg, recs, 0, 1)["cameras"] != scene.sample_scene(cfg, recs, 0, 2)["cameras"]


def test_two_settles_of_one_scene_give_identical_poses_in_any_process(demo_catalog):
    """A scene settled here after other scenes, and in a fresh process, comes to rest in
    bit-identical poses (bullet.connect sets PyBullet's deterministicOverlappingPairs)."""
    import subprocess
    import sys

    cfg = Config()
    recs = [r for r in catalog.read_catalog(demo_catalog) if r.status == "ok"]
    models = {r.model_id: r for r in recs}

    def poses(spec):
        return [(o["pose"]["t"], o["pose"]["q"]) for o in spec["objects"]]

    for i in (1, 2):  # other scenes first: nothing they leave behind may change the next
        scene.settle_scene(scene.sample_scene(cfg, recs, 9, i), models, demo_catalog, cfg)
    here = scene.settle_scene(scene.sample_scene(cfg, recs, 9, 0), models, demo_catalog, cfg)
    code = ("import json, sys; from pathlib import Path; from scenegen import catalog, scene;"
            "from scenegen.config import Config; d = Path(sys.argv[1]); cfg = Config();"
            "recs = [r for r in catalog.read_catalog(d) if r.status == 'ok'];"
            "s = scene.settle_scene(scene.sample_scene(cfg, recs, 9, 0),"
            " {r.model_id: r for r in recs}, d, cfg);"
            "print(json.dumps([(o['pose']['t'], o['pose']['q']) for o in s['objects']]))")
    res = subprocess.run([sys.executable, "-c", code, str(demo_catalog)], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    import json

    there = [tuple(p) for p in json.loads(res.stdout.strip().splitlines()[-1])]
    assert here["status"] == "ok" and len(here["objects"]) > 1
    assert [(list(t), list(q)) for t, q in poses(here)] == [(list(t), list(q)) for t, q in there]


def test_camera_rig_statistics_match_the_paper():
    cfg = CameraConfig()
    rng = np.random.default_rng(0)
    obl, over = [], []
    for _ in range(400):
        for c in cameras.sample_rig(rng, cfg, 640, 480):
            K, R, t = cameras.camera_arrays(c)
            C = cameras.camera_centre(R, t)
            (obl if c["kind"] == "oblique" else over).append(C)
            uvz = cameras.project(K, R, t, np.zeros((1, 3)))[0]
            if c["kind"] == "oblique":
                assert uvz[0] == pytest.approx(K[0, 2], abs=1e-6)  # looks at the origin
                assert uvz[1] == pytest.approx(K[1, 2], abs=1e-6)
                assert abs(R[0, 2]) < 1e-9  # upright: image x is horizontal
    obl, over = np.array(obl), np.array(over)
    assert len(obl) == 400 * 15 and len(over) == 400 * 2
    h = obl[:, 2]
    assert h.mean() == pytest.approx(0.50, abs=0.01) and h.std() == pytest.approx(0.10, abs=0.01)
    rho = np.linalg.norm(obl[:, :2], axis=1)
    resid = rho - np.sqrt(np.maximum(0.75 ** 2 - h ** 2, 0))
    assert resid.mean() == pytest.approx(0.0, abs=0.01)
    assert resid.std() == pytest.approx(0.10, abs=0.01)
    assert np.all(np.abs(over[:, :2]) <= 0.05) and np.allclose(over[:, 2], 0.75)


def test_overhead_camera_looks_straight_down():
    R, t = cameras.overhead(np.array([0.01, -0.02, 0.75]), 0.4)
    assert np.allclose(R[2], [0, 0, -1])
    assert np.allclose(cameras.camera_centre(R, t), [0.01, -0.02, 0.75])
