"""Real Blender Cycles at tiny resolutions: depth, masks, camera conversion, materials, memory."""

import math
import resource

import numpy as np
import pytest
import trimesh

from scenegen.appearance import library as materials
from scenegen.config import RenderPreset
from scenegen.crops import crop, depth_views
from scenegen.posemath import views
from scenegen.render import convert
from scenegen.scene import cameras

pytestmark = pytest.mark.blender
import bpy  # noqa: E402  (a broken Blender install fails these tests, it does not skip them)

from scenegen.render.blender import BlenderRenderer  # noqa: E402

TINY = RenderPreset(width=96, height=72, spp=2, adaptive_threshold=0.0, denoise=False,
                    max_bounces=1, threads=1, light_tree=True)


def cube_spec(tmp_path, cam, size=0.1, yaw=0.3):
    path = tmp_path / "cube.ply"
    trimesh.creation.box((size, size, size)).export(path)
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    spec = {"scene_id": "test", "objects": [{
        "instance_index": 0, "model_id": "cube", "material_id": "metal_steel",
        "material_jitter": {}, "pose": {"t": [0.0, 0.0, size / 2], "q": q}}],
        "table_material_id": "wood_oak_natural", "table_jitter": {},
        "light": {"position": [0.3, 0.2, 1.0], "power_w": 100.0, "ambient_strength": 0.3},
        "cameras": [cam]}
    return spec, {"cube": path}


def camera(eye, width=96, height=72, hfov=50.0):
    R, t = cameras.look_at(np.asarray(eye, dtype=float), np.array([0.0, 0.0, 0.05]))
    K = cameras.intrinsics(width, height, hfov)
    return cameras.camera_record(0, "oblique", K, R, t, width, height)


@pytest.fixture(scope="module")
def renderer():
    r = BlenderRenderer(TINY)
    yield r
    r.close()


def test_opencv_blender_camera_conversion_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(10):
        eye = rng.normal(size=3) + np.array([0, 0, 2.0])
        R, t = cameras.look_at(eye, np.zeros(3))
        m = convert.opencv_to_blender_matrix_world(R, t)
        R2, t2 = convert.blender_matrix_world_to_opencv(m)
        assert np.allclose(R, R2) and np.allclose(t, t2)
        # Blender's camera looks down its local -Z
        assert np.allclose(m[:3, :3] @ [0, 0, -1], R[2])
    K = cameras.intrinsics(640, 480, 55.0)
    K[0, 2] += 7.0
    K[1, 2] -= 3.0
    s = convert.opencv_to_blender_intrinsics(K, 640, 480)
    K2 = convert.blender_intrinsics_to_opencv(s["lens"], s["shift_x"], s["shift_y"], 640, 480)
    assert np.allclose(K, K2)


def test_cube_depth_at_the_centre_pixel_is_the_analytic_distance(tmp_path, renderer):
    # camera straight above the cube, looking down: centre pixel sees the top face at z = size
    R, t = cameras.overhead(np.array([0.0, 0.0, 0.6]), 0.0)
    K = cameras.intrinsics(95, 71, 40.0)  # odd sizes: a pixel centre sits on the optical axis
    cam = cameras.camera_record(0, "overhead", K, R, t, 95, 71)
    spec, paths = cube_spec(tmp_path, cam)
    frame = renderer.render_scene(spec, paths)[0]
    assert frame.depth[35, 47] == pytest.approx(0.6 - 0.1, abs=1e-3)
    assert frame.instance[35, 47] == 1
    # looking straight down, z-depth is constant on each horizontal plane and the cube's
    # sides face away: every cube pixel is its top (0.5 m), every other pixel the table (0.6 m)
    cube = frame.instance == 1
    assert np.allclose(frame.depth[cube], 0.5, atol=1e-4)
    assert np.allclose(frame.depth[~cube], 0.6, atol=1e-4)
    # and the top face covers the pixels its corners project around (f * 0.1 / 0.5 px across)
    side_px = K[0, 0] * 0.1 / 0.5
    assert abs(np.sqrt(cube.sum()) - side_px) < 1.5


def test_instance_mask_equals_the_projected_silhouette(tmp_path, renderer):
    # both sample pixel centres: they agree but where an edge passes within rounding of a
    # centre (an object about 60 px across)
    cam = camera([0.35, -0.25, 0.3], width=192, height=144)
    spec, paths = cube_spec(tmp_path, cam)
    frame = renderer.render_scene(spec, paths)[0]
    mesh = trimesh.load(paths["cube"])
    from scenegen.scene.spec import model_to_camera

    R, t = model_to_camera(spec["objects"][0], cam)
    K = np.asarray(cam["cam_K"]).reshape(3, 3)
    amodal, _ = crop.amodal_mask(mesh.vertices, mesh.faces, K, R, t, 192, 144)
    visible = frame.instance == 1
    assert (amodal != visible).sum() <= 2, ((amodal & ~visible).sum(), (visible & ~amodal).sum())
    assert set(np.unique(frame.instance)) <= {0, 1}  # no blended ids
    # depth inside the mask lies within the cube's depth range
    zc = (mesh.vertices @ R.T + t)[:, 2]
    d = frame.depth[visible]
    assert d.min() >= zc.min() - 1e-3 and d.max() <= zc.max() + 1e-3


def test_every_material_in_the_library_compiles_and_renders(tmp_path, renderer):
    lib = materials.library()
    entries = list(lib.woods) + list(lib.objects)
    assert len(lib.woods) == 45 and len(lib.objects) == 21
    n = len(entries)
    side = math.ceil(math.sqrt(n))
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2, radius=0.035).export(path)
    objs = []
    for i, e in enumerate(entries):
        x = (i % side - (side - 1) / 2) * 0.08
        y = (i // side - (side - 1) / 2) * 0.08
        objs.append({"instance_index": i, "model_id": "ball", "material_id": e["id"],
                     "material_jitter": materials.jitter(np.random.default_rng(i)),
                     "pose": {"t": [x, y, 0.035], "q": [1, 0, 0, 0]}})
    R, t = cameras.overhead(np.array([0.0, 0.0, 1.2]), 0.0)
    K = cameras.intrinsics(128, 128, 40.0)
    cam = cameras.camera_record(0, "overhead", K, R, t, 128, 128)
    spec = {"scene_id": "materials", "objects": objs, "table_material_id": "wood_oak_natural",
            "table_jitter": {},
            "light": {"position": [0, 0, 1.5], "power_w": 300.0, "ambient_strength": 0.25},
            "cameras": [cam]}
    frame = renderer.render_scene(spec, {"ball": path})[0]
    for i in range(n):
        m = frame.instance == i + 1
        assert m.sum() > 10, entries[i]["id"]
        assert frame.rgb[m].mean() > 3, entries[i]["id"]  # lit, not black


def test_memory_stays_flat_across_scenes(tmp_path, renderer):
    cam = camera([0.3, 0.3, 0.3], width=48, height=36)
    spec, paths = cube_spec(tmp_path, cam)
    for _ in range(3):
        renderer.render_scene(spec, paths)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _ in range(12):
        renderer.render_scene(spec, paths)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert after - before < 30_000, (before, after)  # KiB
    assert len(bpy.data.materials) == 0 and len(bpy.data.lights) == 0


def test_depth_view_of_a_sphere_is_a_disc_with_the_right_profile():
    r = 0.05
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    size = 64
    dv = depth_views.depth_views(sphere.vertices, sphere.faces, 80, size)
    assert dv["depth"].shape == (80, size, size)
    D, f = dv["distance_m"], dv["focal_px"]
    img = depth_views.denormalise(dv["depth"][0], dv["depth_min_m"][0], dv["depth_max_m"][0])
    c = (size - 1) / 2
    assert img[int(c), int(c)] == pytest.approx(D - r, abs=2e-3)  # near the centre pixel
    hit = img > 0
    # silhouette: a disc of radius f * tan(asin(r / D)) pixels
    rad = f * math.tan(math.asin(r / D))
    assert hit.sum() == pytest.approx(math.pi * rad ** 2, rel=0.06)
    # profile: along the optical axis ray the depth is D - r; off-axis deeper, monotonic
    row = img[int(c), int(c):][hit[int(c), int(c):]]
    assert np.all(np.diff(row) >= -1e-4)
    assert dv["depth"][0][hit].min() >= depth_views.EPS - 1e-6


def test_roll_images_equal_direct_ray_casts():
    box = trimesh.creation.box((0.1, 0.05, 0.02))
    box.apply_translation((0.01, 0.0, 0.0))
    size = 32
    dv = depth_views.depth_views(box.vertices, box.faces, 80, size)
    caster = depth_views.Caster(box.vertices, box.faces)
    D, f = dv["distance_m"], dv["focal_px"]
    R = views.view_rotations(80)
    for j in (1, 2, 3):
        # ray cast view j directly with its own rotation
        c = (size - 1) / 2.0
        u, v = np.meshgrid(np.arange(size), np.arange(size))
        d_cam = np.stack([(u - c) / f, (v - c) / f, np.ones((size, size))], -1).reshape(-1, 3)
        d_unit = d_cam / np.linalg.norm(d_cam, axis=1, keepdims=True)
        origin = views.view_directions(80)[j] * D
        t = caster.distances(np.broadcast_to(origin, d_unit.shape), d_unit @ R[j])
        z = (t * d_unit[:, 2]).reshape(size, size)
        n, _, _ = depth_views.normalise(z)
        assert np.allclose(n, dv["depth"][j], atol=1e-5), j


@pytest.fixture(scope="module")
def normal_renderer():
    r = BlenderRenderer(RenderPreset(width=160, height=120, spp=2, adaptive_threshold=0.0,
                                     denoise=False, max_bounces=1, threads=2, light_tree=True),
                         normals=True)
    yield r
    r.close()


def _shape_frame(tmp_path, renderer, mesh, name, yaw=0.3):
    path = tmp_path / f"{name}.ply"  # the renderer caches meshes by model id: one id each
    mesh.export(path)
    cam = camera([0.35, -0.25, 0.3], width=160, height=120)
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    spec = {"scene_id": "shape", "objects": [{
        "instance_index": 0, "model_id": name, "material_id": "metal_steel",
        "material_jitter": {}, "pose": {"t": [0.0, 0.0, 0.05], "q": q}}],
        "table_material_id": "wood_oak_natural", "table_jitter": {},
        "light": {"position": [0.3, 0.2, 1.0], "power_w": 100.0, "ambient_strength": 0.3},
        "cameras": [cam]}
    frame = renderer.render_scene(spec, {name: path})[0]
    inner = np.ones((3, 3), np.uint8)
    import cv2

    core = cv2.erode((frame.instance == 1).astype(np.uint8), inner).astype(bool)  # no edge pixels
    return frame, cam, core


def _angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def test_cube_normals_are_its_six_face_normals_not_averaged_across_edges(tmp_path,
                                                                         normal_renderer):
    frame, _, core = _shape_frame(tmp_path, normal_renderer, trimesh.creation.box((0.1,) * 3),
                                  "cube")
    yaw = 0.3
    Rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                   [0, 0, 1.0]])
    faces = np.concatenate([Rz.T, -Rz.T])  # rows: the six world face normals
    import cv2

    n = frame.normal / np.maximum(np.linalg.norm(frame.normal, axis=2, keepdims=True), 1e-9)
    err = _angle_deg(n[:, :, None, :], faces[None, None]).min(axis=2)
    face = _angle_deg(n[:, :, None, :], faces[None, None]).argmin(axis=2)
    # a pixel straddling an edge between two faces filters both normals: keep the pixels
    # whose 3 x 3 neighbourhood lies on one face
    lo = cv2.erode(face.astype(np.uint8), np.ones((3, 3), np.uint8))
    hi = cv2.dilate(face.astype(np.uint8), np.ones((3, 3), np.uint8))
    inside = core & (lo == hi)
    assert inside.sum() > 0.8 * core.sum() > 500
    assert err[inside].max() < 1.0, err[inside].max()


def test_cylinder_side_is_smooth_not_faceted(tmp_path, normal_renderer):
    """The shading normal on the side of a 16-sided cylinder follows the radial direction of
    the hit point: flat facets would be off by 5.6 degrees on average (up to 11.25, half the
    facet angle); what remains here is the pixel footprint (the normal pass is filtered over
    the pixel, the depth is one sample)."""
    frame, cam, core = _shape_frame(tmp_path, normal_renderer,
                                    trimesh.creation.cylinder(radius=0.05, height=0.1, sections=16),
                                    "cylinder")
    K, R, t = cameras.camera_arrays(cam)
    vs, us = np.nonzero(core)
    z = frame.depth[vs, us]
    pc = np.stack([(us - K[0, 2]) * z / K[0, 0], (vs - K[1, 2]) * z / K[1, 1], z], axis=1)
    pw = (pc - t) @ R  # camera -> world
    n = frame.normal[vs, us]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    side = np.abs(n[:, 2]) < 0.5
    radial = np.concatenate([pw[side, :2], np.zeros((side.sum(), 1))], axis=1)
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    err = _angle_deg(n[side], radial)
    assert side.sum() > 300
    assert np.mean(err) < 1.5 and np.quantile(err, 0.95) < 3.5, (np.mean(err), err.max())


def test_crop_near_the_frame_edge_moves_inside_the_frame():
    from scenegen.config import CropConfig

    H, W = 48, 64
    rgb = np.full((H, W, 3), 200, np.uint8)
    depth = np.full((H, W), 0.5, np.float32)
    vis = np.zeros((H, W), bool)
    vis[10:20, 0:6] = True  # an object cut by the left edge
    K = cameras.intrinsics(W, H, 50.0)
    cfg = CropConfig(size=16, context_margin=0.2)
    c = crop.make_crop(rgb, depth, vis, K, [-4.0, 10.0, 10.0, 10.0], cfg)
    x0, y0, x1, y1 = c.crop_box
    assert x0 == 0.0 and x1 == pytest.approx(12.0)  # shifted right, not padded
    assert (c.rgb == 200).all() and (c.depth == 0.5).all()  # no black padding
    assert c.mask.sum() > 0
    # crop_K still maps frame pixels into the crop: the mask's frame pixels land on it
    A = c.crop_K @ np.linalg.inv(K)
    u, v = A[:2] @ [2.5, 15.0, 1.0]
    assert c.mask[int(round(v)), int(round(u))]
    # an object larger than the frame: centred and padded
    big = crop.make_crop(rgb, depth, vis, K, [-20.0, -20.0, 100.0, 90.0], cfg)
    assert big.crop_box[0] < 0 and (big.rgb == 0).any()


def test_windows_render_exactly_the_pixels_of_a_whole_frame(tmp_path):
    """Rendering only some windows (no denoiser, fixed samples): inside each window every
    pass equals the whole frame's, byte for byte; outside, nothing was rendered."""
    renderer = BlenderRenderer(TINY)  # the module's renderers were reset by later ones
    cam = camera([0.35, -0.25, 0.3])
    spec, paths = cube_spec(tmp_path, cam)
    whole = renderer.render_scene(spec, paths)[0]
    boxes = [(5, 7, 40, 30), (50, 20, 96, 72)]  # one touches the frame's right and bottom
    part = renderer.render_scene(spec, paths, regions={0: boxes})[0]
    inside = np.zeros((72, 96), bool)
    for x0, y0, x1, y1 in boxes:
        inside[y0:y1, x0:x1] = True
    for a, b in ((whole.rgb, part.rgb), (whole.depth, part.depth), (whole.instance, part.instance)):
        assert np.array_equal(a[inside], b[inside])
    assert not part.rgb[~inside].any() and not part.depth[~inside].any()
    assert whole.depth[inside].any() and (whole.instance[inside] == 1).any()
    renderer.close()


def test_windows_cover_every_crop_and_merge_when_that_is_cheaper():
    from scenegen.crops.rows import merge_boxes

    a, b = (0, 0, 10, 10), (12, 0, 22, 10)  # 200 px apart by a 2 px gap: join (220 < 200 + 64)
    assert merge_boxes([a, b], merge_px=64) == [(0, 0, 22, 10)]
    far = (200, 200, 210, 210)
    assert merge_boxes([a, far], merge_px=64) == [a, far]
    assert merge_boxes([a, far], merge_px=10 ** 6) == [(0, 0, 210, 210)]


def test_a_gpu_device_that_is_absent_is_an_error_not_a_silent_cpu_render(tmp_path):
    """`build --set render.device=X` where Cycles has no X: exit 2 before any work, with
    the devices it does have (a fresh process: a second renderer would reset this one's)."""
    import json
    import subprocess
    import sys

    found = json.loads(subprocess.run(
        [sys.executable, "-c", "import json; from scenegen.render.blender import "
         "available_devices as a; print(json.dumps(a()))"],
        capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])
    missing = [d for d in ("CUDA", "OPTIX", "HIP", "ONEAPI") if d not in found]
    if not missing:
        pytest.skip(f"every GPU backend is present here: {found}")
    res = subprocess.run([sys.executable, "-m", "scenegen", "build", "--scenes", "1",
                          "--out", str(tmp_path / "o"), "--set", f"render.device={missing[0]}"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    assert f"render.device={missing[0]}: Cycles finds no {missing[0]} device" in res.stderr
    assert "CPU" in res.stderr and not (tmp_path / "o" / "crops").exists()


# ---- crop cameras (render.region = "crop_cameras") -------------------------------------------

def _crop_of(spec, paths, cam, size):
    """The frame, its ids-only pass, the crop its object gets from a camera of its own at
    size x size and the crop cut from the frame (a fresh renderer: one made by a later test
    resets the module's)."""
    from scenegen.config import CropConfig
    from scenegen.scene.spec import model_to_camera

    mesh = trimesh.load(next(iter(paths.values())))
    K = np.asarray(cam["cam_K"]).reshape(3, 3)
    R, t = model_to_camera(spec["objects"][0], cam)
    box = crop.bbox_of_points(crop.project(K, R, t, mesh.vertices)[:, :2])
    cfg = CropConfig(size=size)
    crop_box, crop_K, crop_cam = crop.crop_camera(cam, K, box, cfg)
    renderer = BlenderRenderer(TINY)
    with renderer.scene_built(spec, paths):
        frame = renderer.render_camera(cam)
        with renderer.ids_only():
            ids = renderer.render_camera(cam)
        c = crop.rendered_crop(renderer.render_camera(crop_cam), crop_box, crop_K, 1,
                               cam["width"], cam["height"])
    renderer.close()
    return frame, ids, c, crop.make_crop(frame.rgb, frame.depth, frame.instance == 1, K, box,
                                         cfg), mesh, R, t


def test_a_crop_camera_renders_the_crop_window_at_crop_resolution(tmp_path):
    """The crop camera's mask is the model projected through crop_K (IoU >= 0.98 at 64 px,
    no blended ids), its depth lies in the cube's z-range, and it is the window the frame's
    crop is cut from (the same crop_K; the resampled mask agrees). The ids-only pass gives
    the frame's ids and depth byte for byte."""
    cam = camera([0.35, -0.25, 0.3], width=192, height=144)
    spec, paths = cube_spec(tmp_path, cam)
    frame, ids, c, cut, mesh, R, t = _crop_of(spec, paths, cam, 64)
    assert np.array_equal(ids.instance, frame.instance) and np.array_equal(ids.depth, frame.depth)
    assert np.allclose(c.crop_K, cut.crop_K) and c.crop_box == cut.crop_box
    sil, _ = crop.amodal_mask(mesh.vertices, mesh.faces, c.crop_K, R, t, 64, 64)
    assert (sil & c.mask).sum() / (sil | c.mask).sum() >= 0.98
    assert (cut.mask & c.mask).sum() / (cut.mask | c.mask).sum() >= 0.9
    zc = (mesh.vertices @ R.T + t)[:, 2]
    d = c.depth[c.mask]
    assert len(d) > 500 and d.min() >= zc.min() - 1e-3 and d.max() <= zc.max() + 1e-3
    assert c.rgb.shape == (64, 64, 3) and c.rgb[c.mask].any()


def test_a_sphere_seen_by_a_crop_camera_has_the_analytic_depth(tmp_path):
    """Every crop pixel inside a sphere's disc holds the z of the ray through it hitting the
    sphere: within how much z changes over one crop pixel (Cycles' first sample lies inside
    the pixel's filter footprint, not on its centre)."""
    radius = 0.05
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=5, radius=radius).export(path)
    cam = camera([0.3, -0.2, 0.35], width=160, height=120)
    spec = {"scene_id": "ball", "objects": [{
        "instance_index": 0, "model_id": "ball", "material_id": "metal_steel",
        "material_jitter": {}, "pose": {"t": [0.0, 0.0, radius], "q": [1.0, 0, 0, 0]}}],
        "table_material_id": "wood_oak_natural", "table_jitter": {},
        "light": {"position": [0.3, 0.2, 1.0], "power_w": 100.0, "ambient_strength": 0.3},
        "cameras": [cam]}
    _, _, c, _, _, R, t = _crop_of(spec, {"ball": path}, cam, 64)
    centre = t  # the model origin is the sphere's centre
    Kinv = np.linalg.inv(c.crop_K)

    def z_hit(u, v):
        d = np.stack([u, v, np.ones_like(u)], -1) @ Kinv.T  # rays with d_z = 1
        b = d @ centre
        disc = b ** 2 - (d * d).sum(-1) * (centre @ centre - radius ** 2)
        return (b - np.sqrt(np.maximum(disc, 0))) / (d * d).sum(-1), disc

    inner = cv2_erode(c.mask)
    v, u = np.nonzero(inner)
    z, disc = z_hit(u.astype(float), v.astype(float))
    assert len(z) > 800 and (disc > 0).all()
    slope = np.max([np.abs(z_hit(u + du, v + dv)[0] - z) for du in (-1, 1) for dv in (-1, 1)], 0)
    err = np.abs(c.depth[v, u] - z)
    assert (err <= slope + 2e-4).all(), err.max()
    assert np.median(err) < 1e-3


def cv2_erode(mask: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def test_crop_camera_pixels_outside_the_frame_are_zero_as_a_cut_crop_is_padded():
    from scenegen.render.blender import Frame

    S, W, H = 84, 64, 48
    full = Frame(0, np.full((S, S, 3), 9, np.uint8), np.full((S, S), 0.5, np.float32),
                 np.ones((S, S), np.int32), 0.0)
    box = [-10.0, -18.0, 74.0, 66.0]  # a window larger than the frame, one px per crop px
    c = crop.rendered_crop(full, box, np.eye(3), 1, W, H)
    inside = np.zeros((S, S), bool)
    inside[18:18 + H, 10:10 + W] = True  # crop pixel j is frame pixel j - 10 (x), - 18 (y)
    assert np.array_equal(c.mask, inside)
    assert (c.rgb[~inside] == 0).all() and (c.depth[~inside] == 0).all()
    assert (c.rgb[inside] == 9).all() and (c.depth[inside] == 0.5).all()


def test_run_options_reach_the_renderer(tmp_path):
    """The run's threads and passes folder (config.RunOptions, built by the CLI) are the
    renderer's; the preset it was given is left alone."""
    from scenegen.config import RunOptions

    r = BlenderRenderer(TINY, RunOptions(threads=2, passes_dir=tmp_path / "passes"))
    try:
        assert r.scene.render.threads_mode == "FIXED" and r.scene.render.threads == 2
        assert TINY.threads == 1
        spec, paths = cube_spec(tmp_path, camera([0.4, -0.3, 0.4]))
        frame = r.render_scene(spec, paths)[0]
        kept = sorted(p.name for p in (tmp_path / "passes").iterdir())
        assert kept == ["test-cam00.exr"] and (frame.instance == 1).any()
    finally:
        r.close()


def test_a_warmer_light_raises_red_over_blue_of_a_grey_card(tmp_path):
    """The look's light rig (spec["look"]["lights"]) in Kelvin: a 2700 K light makes a neutral
    grey surface redder than a 6500 K one of the same power; a sun and a panel light it too."""
    from scenegen.appearance.look import blackbody_rgb

    r = BlenderRenderer(TINY)
    try:
        R, t = cameras.overhead(np.array([0.0, 0.0, 0.6]), 0.0)
        cam = cameras.camera_record(0, "overhead", cameras.intrinsics(96, 72, 60.0), R, t, 96, 72)
        spec, paths = cube_spec(tmp_path, cam)
        spec["table_material_id"] = "surface_steel_painted_grey"  # 110, 115, 118: a grey card
        spec["light"]["ambient_strength"] = 0.0
        ratio = {}
        for kelvin in (2700.0, 6500.0):
            spec["look"] = {"lights": [{"kind": "point", "temperature_k": kelvin,
                                        "color": blackbody_rgb(kelvin), "power_w": 60.0,
                                        "position": [0.2, 0.1, 1.0], "target": [0.0, 0.0, 0.0],
                                        "radius_m": 0.05}]}
            f = r.render_scene(spec, paths)[0]
            table = f.rgb[f.instance == 0].astype(float)
            assert 20 < table.mean() < 220, table.mean()  # neither black nor clipped
            ratio[kelvin] = table[:, 0].mean() / table[:, 2].mean()
        assert ratio[2700.0] > 1.5 * ratio[6500.0] and 0.85 < ratio[6500.0] < 1.15, ratio
        for kind, extra in (("sun", {"angle_deg": 2.0}), ("area", {"size_m": 0.6}),
                            ("spot", {"cone_deg": 60.0, "radius_m": 0.05})):
            spec["look"] = {"lights": [{"kind": kind, "temperature_k": 5000.0,
                                        "color": blackbody_rgb(5000.0), "power_w": 60.0,
                                        "position": [0.0, 0.0, 1.2], "target": [0.0, 0.0, 0.0],
                                        **extra}],
                            "world": {"strength": 0.3, "azimuth_deg": 0.0, "elevation_deg": 60.0,
                                      "temperature_k": 7000.0, "color": blackbody_rgb(7000.0),
                                      "ground": 0.3}}
            f = r.render_scene(spec, paths)[0]
            assert 20 < f.rgb[f.instance == 0].mean() < 250, kind
    finally:
        r.close()


def test_a_distractor_in_front_of_a_part_lowers_its_visib_fract_and_stays_out_of_its_mask(
        tmp_path):
    """[clutter]: a box between the camera and the cube has its own instance id; the cube's
    crop row sees fewer of its pixels (visib_fract) and none of the box's."""
    from types import SimpleNamespace

    from scenegen.config import Config
    from scenegen.crops.rows import scene_rows
    from scenegen.scene import distractors

    r = BlenderRenderer(TINY)
    try:
        cam = camera([0.45, 0.0, 0.3])
        spec, paths = cube_spec(tmp_path, cam)
        spec.update({"scene_index": 0, "dataset_seed": 0})
        box = {"distractor_index": 0, "kind": "box", "size_m": [0.03, 0.08, 0.2],
               "material_id": "metal_steel", "material_jitter": {}, "instance_index": 1,
               "pose": {"t": [0.2, 0.06, 0.1], "q": [1.0, 0.0, 0.0, 0.0]}}
        box["key"] = distractors.key(box)
        paths[box["key"]] = distractors.files(box, tmp_path)[0]
        cube = trimesh.load(paths["cube"], process=False)
        meshes = {"cube": (np.asarray(cube.vertices), np.asarray(cube.faces))}
        rec = SimpleNamespace(obj_id=1, sym_orders=[4, 4, 4], sym_source="label")
        cfg = Config()
        cfg.crops.size = 64
        rows = {}
        for name, extra in (("alone", []), ("behind a box", [box])):
            spec["distractors"] = extra
            frame = r.render_scene(spec, paths)[0]
            got, skipped = scene_rows(spec, [frame], {"cube": rec}, meshes, cfg)
            assert got, (name, skipped, (frame.instance == 1).sum(), (frame.instance == 2).sum())
            rows[name] = (got[0], frame)
        alone, (hidden, frame) = rows["alone"][0], rows["behind a box"]
        assert (frame.instance == 2).sum() > 100  # the box is in view, with its own id
        assert hidden["visib_fract"] < alone["visib_fract"] - 0.1, (hidden["visib_fract"],
                                                                    alone["visib_fract"])
        assert hidden["px_count_all"] == alone["px_count_all"]  # the amodal silhouette
        from scenegen.store.images import decode_mask

        K = np.asarray(hidden["crop_K"]).reshape(3, 3) @ np.linalg.inv(
            np.asarray(hidden["cam_K"]).reshape(3, 3))
        import cv2

        box_in_crop = cv2.warpAffine((frame.instance == 2).astype(np.uint8), K[:2], (64, 64),
                                     flags=cv2.INTER_NEAREST).astype(bool)
        mask = decode_mask(hidden["mask_visib"])
        assert box_in_crop.sum() > 50 and not (mask & box_in_crop).any()
    finally:
        r.close()


def test_the_camera_look_is_on_the_whole_frame_and_crop_cameras_see_the_same_camera(tmp_path):
    """[sensor] varied: the stored frame (output.frames, the BOP export's images) carries the
    camera's exposure, white balance and noise, before crops are cut from it; crops rendered
    by their own cameras (crop_cameras) get the same camera. The scene is auto-exposed: four
    times the light gives the same frame. Depth stays exact."""
    from types import SimpleNamespace

    from scenegen.appearance.sensor import srgb_to_linear
    from scenegen.config import Config
    from scenegen.render.strategy import CropCameras, SceneInputs, WholeFrames
    from scenegen.store.images import decode_rgb

    cfg = Config()
    cfg.crops.size, cfg.output.frames = 32, True
    rec = SimpleNamespace(obj_id=1, sym_orders=[4, 4, 4], sym_source="label")
    plain = {"fstop": 0, "sensor_width_m": 0.00845, "exposure_ev": 0.0, "wb_r": 1.0,
             "wb_b": 1.0, "noise_gain": 0.0, "noise_read": 0.0, "jpeg_quality": 0, "seed": 5}
    r = BlenderRenderer(TINY)
    try:
        spec, paths = cube_spec(tmp_path, camera([0.35, 0.0, 0.25]))
        spec.update({"scene_index": 0, "dataset_seed": 0})
        got = {}
        for name, watts, camera_look in (
                ("clean", 40.0, None), ("plain", 40.0, plain), ("bright", 160.0, plain),
                ("bright, clean", 160.0, None), ("wb", 40.0, {**plain, "wb_r": 1.4, "wb_b": 0.7}),
                ("noise", 40.0, {**plain, "noise_read": 0.03})):
            spec["look"] = {} if camera_look is None else {"sensor": camera_look}
            spec["light"].update(power_w=watts, ambient_strength=0.3 * watts / 40.0)
            for strategy in (WholeFrames(cfg), CropCameras(cfg)):
                out = strategy.render(r, spec, SceneInputs({"cube": rec}, dict(paths)))
                assert out.rows, (name, strategy.name)
                crop = srgb_to_linear(decode_rgb(out.rows[0]["rgb"]) / 255.0)
                frame = srgb_to_linear(out.frames[0].rgb / 255.0) if out.frames else None
                got[name, strategy.name] = (crop, frame, out.frames)
        lin = {k: v[1] for k, v in got.items() if k[1] == "frame"}
        mean = {k: v.reshape(-1, 3).mean(0) for k, v in lin.items()}
        assert np.array_equal(got["wb", "frame"][2][0].depth, got["clean", "frame"][2][0].depth)
        # auto-exposure: 4x every light, the same picture (2x: what clipped without it)
        assert mean["bright, clean", "frame"][1] > 2.0 * mean["clean", "frame"][1]
        assert mean["bright", "frame"] == pytest.approx(mean["plain", "frame"], rel=0.01)
        # white balance on the frame, and on the crops both ways
        unclipped = lin["plain", "frame"].max(axis=2) < 0.7
        assert unclipped.mean() > 0.6
        ratio = lin["wb", "frame"][unclipped].mean(0) / lin["plain", "frame"][unclipped].mean(0)
        assert ratio == pytest.approx([1.4, 1.0, 0.7], rel=0.05), ratio
        for mode in ("frame", "crop_cameras"):
            c, w = got["plain", mode][0], got["wb", mode][0]
            ok = c.max(axis=2) < 0.7
            crop_ratio = w[ok].mean(0) / c[ok].mean(0)
            assert crop_ratio == pytest.approx([1.4, 1.0, 0.7], rel=0.06), (mode, crop_ratio)
        b_frame = got["bright", "crop_cameras"][0].mean() / got["plain", "crop_cameras"][0].mean()
        assert b_frame == pytest.approx(1.0, rel=0.01)
        lit = (lin["plain", "frame"] > 0.1) & (lin["plain", "frame"] < 0.8)
        noise = lin["noise", "frame"] - lin["plain", "frame"]
        assert noise[lit].std() == pytest.approx(0.03, rel=0.15)
    finally:
        r.close()


def test_wear_darkens_a_white_board_in_patches_and_grime_marks_only_the_part(tmp_path):
    """[surfaces] wear: dirt on white painted MDF lowers its mean and makes it uneven;
    [finishes] grime on the part changes the part's pixels and not the table's."""
    spec, paths = cube_spec(tmp_path, camera([0.0, 0.01, 0.6]))
    spec["light"].update(power_w=40.0)
    spec["table_material_id"] = "surface_mdf_painted_white"
    spec["objects"][0]["material_id"] = "finish_stainless"

    def render(table_jitter, part_jitter):
        spec["table_jitter"], spec["objects"][0]["material_jitter"] = table_jitter, part_jitter
        return renderer.render_scene(spec, paths)[0]

    renderer = BlenderRenderer(TINY)  # its own (a renderer closed before ends the module's)
    try:
        clean = render({"seed": 1}, {"seed": 2})
        worn = render({"seed": 1, "wear": 1.0, "wear_size_m": 0.03, "scuffs": True}, {"seed": 2})
        grimy = render({"seed": 1}, {"seed": 2, "wear": 1.0, "wear_size_m": 0.01, "grime": True})
    finally:
        renderer.close()
    table = clean.instance == 0
    lum = lambda f: f.linear @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    ratio = lum(worn)[table] / lum(clean)[table]  # the light's falloff divided out
    assert ratio.mean() < 0.9 and ratio.std() > 0.05, (ratio.mean(), ratio.std())
    part = clean.instance == 1
    assert np.abs(lum(grimy) - lum(clean))[part].mean() > 0.01
    far = table & (np.abs(np.indices(table.shape) - np.array(table.shape)[:, None, None] // 2)
                   .max(0) > 30)  # away from the part (and its reflections)
    assert np.abs(lum(grimy) - lum(clean))[far].max() < 1e-3


def test_a_pass_file_cut_short_by_a_full_disk_is_a_disk_error_not_a_scene_failure(tmp_path,
                                                                                    monkeypatch):
    """Blender reports nothing when a full disk cuts its pass EXR short: the file then reads
    with no channels, or OpenEXR cannot open it at all. On a disk with under 256 MB free
    either is ENOSPC, which stops the build (workers.DISK_ERRNOS) instead of failing every
    scene after it. (Filling the real disk is not done here; its free space is what is
    replaced.) The files are a real EXR cut after its header, and one never written."""
    import errno
    import shutil
    from collections import namedtuple

    import OpenEXR

    from scenegen.render import exr

    path = tmp_path / "s0-000000-cam00.exr"
    with pytest.raises(KeyError, match="no channel ending in"):  # a roomy disk: a bad file
        exr._pick({}, path, "Combined.R")
    px = np.linspace(0, 1, 64 * 64, dtype=np.float32).reshape(64, 64)
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {"R": px, "G": px, "B": px}).write(str(path))
    whole = path.read_bytes()
    half, empty = tmp_path / "half.exr", tmp_path / "empty.exr"
    half.write_bytes(whole[:len(whole) // 2])
    empty.write_bytes(b"")
    with pytest.raises(KeyError, match="no channel ending in"):  # a roomy disk: as it was
        exr.read_exr(half)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**12, 10**12 - 3 * 2**20, 3 * 2**20))
    for cut in (half, empty):
        with pytest.raises(OSError) as err:
            exr.read_exr(cut)
        assert err.value.errno == errno.ENOSPC and "3 MB free" in str(err.value)
        assert str(tmp_path) in str(err.value) and "TMPDIR" in str(err.value)
