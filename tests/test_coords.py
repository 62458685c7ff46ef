"""output.object_coords: each crop's XYZ map, back-projected with its pose and crop_K, lands on
the pixel it is stored at and at the depth Cycles rendered there; its normals are unit and
face the camera; off by default, where the config and its hash are unchanged."""

import json

import numpy as np
import pytest
from conftest import QUIET

from scenegen import dataset
from scenegen.config import Config
from scenegen.pipeline import build

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def coords_build(tmp_path_factory, small_config, three_demo_models):
    """One scene rendered per crop (render.region = crop_cameras: every pass sampled at the
    crop's pixel centres), with the coordinate maps."""
    root = tmp_path_factory.mktemp("coords")
    models, labels = three_demo_models(root / "models")
    cfg = small_config(width=160, height=120)
    cfg.render.region = "crop_cameras"
    cfg.output.object_coords = True
    cfg.dataset.scenes, cfg.dataset.shard_size = 1, 1
    out = root / "out"
    assert build(cfg, out, models_dir=models, labels_path=labels, workers=1, run=QUIET).ok
    return out


def test_xyz_back_projects_onto_its_pixel_and_the_rendered_depth(coords_build):
    ds = dataset.open(coords_build)
    assert len(ds) > 0
    masked = hits = 0
    dz, du = [], []
    for i in range(len(ds)):
        s = ds[i]
        xyz, mask, depth, K = s["xyz"], s["mask"], s["depth"], s["crop_K"]
        valid = ~np.isnan(xyz[..., 0])
        assert not (valid & ~mask).any(), i  # only visible pixels have a point
        masked, hits = masked + mask.sum(), hits + valid.sum()
        p = xyz.astype(np.float64) @ s["cam_R_m2c"].T + s["cam_t_m2c"]  # camera frame
        vv, uu = np.nonzero(valid)
        q = p[vv, uu] @ K.T
        du.append(np.abs(q[:, :2] / q[:, 2:] - np.stack([uu, vv], 1)).max(initial=0.0))
        # inside the silhouette (3 x 3 neighbourhood visible): the rendered depth there
        inner = valid.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                inner[1:-1, 1:-1] &= valid[1 + dy:valid.shape[0] - 1 + dy,
                                           1 + dx:valid.shape[1] - 1 + dx]
        inner[[0, -1]] = inner[:, [0, -1]] = False
        dz.append(np.abs(p[inner][:, 2] - depth[inner]))
    dz = np.concatenate(dz)
    print(f"xyz: {hits} of {masked} mask pixels hit; |u, v| error max {max(du):.2e} px; "
          f"|z - depth| median {np.median(dz) * 1e3:.4f} mm, 99th {np.quantile(dz, 0.99) * 1e3:.4f}"
          f" mm, max {dz.max() * 1e3:.4f} mm over {len(dz)} inner pixels")
    assert hits >= 0.99 * masked
    assert max(du) < 5e-3  # the 16-bit steps of xyz (0.3 um on these parts)
    assert len(dz) > 500 and np.quantile(dz, 0.99) < 1e-4  # 0.1 mm (depth_scale_mm 0.1)


def test_normals_are_unit_and_face_the_camera(coords_build):
    ds = dataset.open(coords_build)
    facing = total = 0
    for i in range(len(ds)):
        s = ds[i]
        valid = ~np.isnan(s["xyz"][..., 0])
        n = s["normals"][valid].astype(np.float64)
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-3)
        assert not s["normals"][~valid].any()
        p = s["xyz"][valid].astype(np.float64) @ s["cam_R_m2c"].T + s["cam_t_m2c"]
        facing += ((n @ s["cam_R_m2c"].T * p).sum(axis=1) < 0).sum()
        total += len(n)
    assert total > 0 and facing >= 0.99 * total, (facing, total)


def test_batch_gives_the_maps_of_each_sample(coords_build):
    ds = dataset.open(coords_build)
    b = ds.batch(list(range(len(ds))))
    for i in range(len(ds)):
        s = ds[i]
        assert np.array_equal(b["xyz"][i], s["xyz"], equal_nan=True)
        assert np.array_equal(b["normals"][i], s["normals"])


def test_off_by_default_with_the_config_and_its_hash_unchanged():
    cfg = Config()
    assert cfg.output.object_coords is False and "object_coords" not in cfg.to_dict()["output"]
    on = Config()
    on.output.object_coords = True
    assert on.hash() != cfg.hash() and on.to_dict()["output"]["object_coords"] is True


def test_finalize_verifies_a_build_with_coordinate_maps(coords_build, tmp_path, capsys):
    """The writer, the reader and finalize share one column rule (schema.shard_columns):
    a build with output.object_coords finalizes (it was refused: "columns differ")."""
    import shutil

    from scenegen import cli

    out = tmp_path / "ds"
    shutil.copytree(coords_build, out)
    assert cli.main(["finalize", str(out), "--no-qa"]) == 0, capsys.readouterr()
    man = json.loads((out / "manifest.json").read_text())
    assert man["verified"] and man["samples"] == len(dataset.open(out)) > 0
