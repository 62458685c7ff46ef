"""The scene's look (scene.look and [lighting], [surfaces], [finishes], [sensor]): the paper
look draws nothing and keeps its hash; each factor draws from its own seeded generator into
the spec; the sensor model against its own equations; ranges checked like every field."""

import hashlib
import json

import numpy as np
import pytest

from scenegen.appearance import look, rig, sensor
from scenegen.config import Config
from scenegen.errors import ConfigError
from scenegen.scene import sample_scene


@pytest.fixture(scope="module")
def recs(demo_catalog):
    from scenegen import catalog

    return [r for r in catalog.read_catalog(demo_catalog) if r.status == "ok"]


def _varied(*factors):
    cfg = Config()
    for f in factors:
        cfg.set(f"{f}.mode", "varied")
    return cfg.validate()


def test_the_paper_look_draws_nothing_and_keeps_the_config_hash(recs):
    cfg = Config()
    assert look.varied(cfg) == [] and "look" not in sample_scene(cfg, recs, 0, 3)
    d = cfg.data_dict()
    assert not set(look.FACTORS) & set(d) and "look" not in d["scene"]
    # a range changed while its factor is off makes the same data
    other = Config()
    other.set("sensor.fstop_max", 8.0)
    assert other.hash() == cfg.hash()
    assert _varied("sensor").hash() != cfg.hash()
    every = Config()
    every.set("scene.look", "varied")
    assert look.varied(every) == list(look.FACTORS)
    every.set("lighting.mode", "paper")  # a factor's own mode wins over scene.look
    assert "lighting" not in look.varied(every)


def test_each_factor_draws_alone_from_the_seed_and_is_recorded_in_the_spec(recs):
    paper = sample_scene(Config(), recs, 0, 3)
    light = sample_scene(_varied("lighting"), recs, 0, 3)
    both = sample_scene(_varied("lighting", "sensor"), recs, 0, 3)
    assert set(light["look"]) == {"lights", "world"} and set(both["look"]) == {"lights", "world",
                                                                             "sensor"}
    assert both["look"]["lights"] == light["look"]["lights"]  # sensor draws shift nothing else
    for key in ("objects", "cameras", "light", "table_material_id"):
        assert light[key] == paper[key], key
    assert sample_scene(_varied("lighting"), recs, 0, 3) == light  # same seed, same draws
    assert sample_scene(_varied("lighting"), recs, 0, 4)["look"] != light["look"]
    n = [len(sample_scene(_varied("lighting"), recs, 0, i)["look"]["lights"]) for i in range(40)]
    assert min(n) == 1 and max(n) == 4
    kinds = {lt["kind"] for i in range(40)
             for lt in sample_scene(_varied("lighting"), recs, 0, i)["look"]["lights"]}
    assert kinds == set(rig.KINDS)
    fin = sample_scene(_varied("finishes", "surfaces"), recs, 0, 3)
    lib_ids = {m["id"] for m in look.library.library().finishes}
    assert fin["look"]["finishes"] == [o["material_id"] for o in fin["objects"]]
    assert any(m in lib_ids for i in range(10)
               for m in sample_scene(_varied("finishes"), recs, 0, i)["look"]["finishes"])
    surf = {sample_scene(_varied("surfaces"), recs, 0, i)["table_material_id"] for i in range(30)}
    assert any(s.startswith("surface_") for s in surf) and any(s.startswith("wood_") for s in surf)


def test_every_look_is_a_rig_of_typed_lights_read_from_its_spec(recs):
    """The paper look is the rig of one white point light and a plain world of the ambient
    strength; a varied rig reads back exactly as drawn (its spec JSON unchanged)."""
    from scenegen.appearance import rig

    paper = sample_scene(Config(), recs, 0, 3)
    r = rig.rig_of(paper)
    assert r.is_paper and r.lights == (rig.Light("point", tuple(paper["light"]["position"]),
                                                 paper["light"]["power_w"], radius_m=0.05),)
    assert r.world == rig.World("plain", Config().light.ambient_strength)
    varied = sample_scene(_varied("lighting"), recs, 0, 3)
    v = rig.rig_of(varied)
    assert not v.is_paper and [lt.to_spec() for lt in v.lights] == varied["look"]["lights"]
    assert v.world.kind == "gradient" and v.world.to_spec() == varied["look"]["world"]
    assert all(lt.temperature_k and lt.target for lt in v.lights)
    with pytest.raises(ValueError, match="light kind 'ies'"):
        rig.Light("ies", (0.0, 0.0, 1.0), 10.0)


def test_what_the_look_draws_has_exactly_the_fields_its_types_name(recs):
    """look.Look, Sensor, Distractor and PaperLight (TypedDicts) name every field drawn:
    a field added to a draw without its type fails here."""
    every = Config()
    every.set("scene.look", "varied")
    spec = sample_scene(every, recs, 0, 5)
    assert set(spec["look"]) == set(look.Look.__annotations__)
    assert set(spec["look"]["sensor"]) == set(look.Sensor.__annotations__)
    assert spec["distractors"] and all(set(d) == set(look.Distractor.__annotations__)
                                       for d in spec["distractors"])
    assert set(spec["light"]) == set(look.PaperLight.__annotations__)


def test_the_usable_models_are_sorted_once_per_list_and_never_taken_from_another(recs):
    """sample_scene keeps the sorted usable models of the list it was last given (a shard
    passes one list for all its scenes); another list, or the same one grown, is sorted
    anew: the specs are those of a fresh list."""
    from scenegen.scene import sample as sampler

    cfg = Config()
    a = list(recs)
    assert sampler.usable(a) is sampler.usable(a)
    b = a[1:]
    for models in (a, b, a, b):
        assert sample_scene(cfg, models, 0, 7) == sample_scene(cfg, list(models), 0, 7)
    a.append(a[0])  # grown in place: sorted again
    assert len(sampler.usable(a)) == len([r for r in a if r.status == "ok"])


def test_colour_temperature_runs_from_warm_to_daylight():
    warm, d65, cold = look.blackbody_rgb(2700), look.blackbody_rgb(6504), look.blackbody_rgb(12000)
    assert warm[0] / warm[2] > 2.5 and cold[2] > cold[0]
    assert max(d65) / min(d65) < 1.07  # near white: D65 lies Duv 0.003 off the Planckian locus
    rb = [look.blackbody_rgb(k)[0] / look.blackbody_rgb(k)[2] for k in range(2000, 10001, 500)]
    assert all(a > b for a, b in zip(rb, rb[1:]))


@pytest.mark.parametrize("key, value, words", [
    ("lighting.lights_max", 0, "lighting.lights_max = 0"),
    ("sensor.fstop_min", 0.1, "sensor.fstop_min = 0.1"),
    ("sensor.jpeg_quality_max", 101, "sensor.jpeg_quality_max = 101"),
    ("scene.look", "photo", "scene.look = 'photo'"),
    ("finishes.mode", "shiny", "finishes.mode = 'shiny'"),
    ("lighting.spot_cone_max_deg", 200.0, "lighting.spot_cone_max_deg = 200"),
    ("lighting.world_ground_max", 1.5, "lighting.world_ground_max = 1.5")])
def test_bad_ranges_are_refused_in_one_line(key, value, words):
    with pytest.raises(ConfigError, match=words) as e:
        Config().set(key, value)
    assert "\n" not in str(e.value)
    cfg = Config()
    cfg.set("lighting.lights_min", 4)
    cfg.set("lighting.lights_max", 2)
    with pytest.raises(ConfigError, match="lights_min <= lights_max"):
        cfg.validate()


def test_every_range_the_look_draws_from_is_a_config_value(recs):
    """The ranges of look.py are config fields: a narrowed one bounds its draws, a crossed
    pair is refused, and a new field at its default leaves the config's hash and written
    form as they were (the hash of the varied look below is the one it had before)."""
    cfg = _varied("lighting", "surfaces", "finishes")
    blob = json.dumps({"v": 4, **_varied("lighting").data_dict()}, sort_keys=True,
                      separators=(",", ":")).encode()
    assert hashlib.sha256(blob).hexdigest()[:16] == "e64b91d19717dd71"  # as at 7c47500 (v 4)
    assert "spot_cone_min_deg" not in _varied("lighting").to_dict()["lighting"]
    narrow = _varied("lighting", "surfaces", "finishes")
    for key, value in (("lighting.spot_cone_min_deg", 40.0), ("lighting.spot_cone_max_deg", 41.0),
                       ("lighting.area_size_min_m", 0.5), ("lighting.area_size_max_m", 0.5),
                       ("lighting.world_ground_min", 0.2), ("lighting.world_ground_max", 0.25),
                       ("lighting.world_temperature_min_k", 6000.0),
                       ("lighting.world_temperature_max_k", 6100.0),
                       ("surfaces.wear_size_min_m", 0.05), ("surfaces.wear_size_max_m", 0.06)):
        narrow.set(key, value)
    narrow.validate()
    assert narrow.hash() != cfg.hash()
    assert narrow.to_dict()["lighting"]["spot_cone_min_deg"] == 40.0
    specs = [sample_scene(narrow, recs, 0, i) for i in range(30)]
    lights = [lt for sp in specs for lt in sp["look"]["lights"]]
    assert {lt["kind"] for lt in lights} >= {"spot", "area"}
    assert all(40.0 <= lt["cone_deg"] <= 41.0 for lt in lights if lt["kind"] == "spot")
    assert all(lt["size_m"] == 0.5 for lt in lights if lt["kind"] == "area")
    assert all(0.2 <= sp["look"]["world"]["ground"] <= 0.25 for sp in specs)
    assert all(6000.0 <= sp["look"]["world"]["temperature_k"] <= 6100.0 for sp in specs)
    assert all(0.05 <= sp["table_jitter"]["wear_size_m"] <= 0.06 for sp in specs
               if "wear_size_m" in sp["table_jitter"])
    crossed = _varied("lighting")
    crossed.set("lighting.sun_angle_min_deg", 20.0)
    with pytest.raises(ConfigError, match="sun_angle_min_deg <= sun_angle_max_deg"):
        crossed.validate()


def test_sensor_noise_has_the_variance_of_its_model():
    rng = np.random.default_rng(0)
    for x, gain, read in ((0.25, 1e-3, 0.0), (0.6, 2e-4, 0.01), (0.02, 1e-4, 0.005)):
        out = sensor.add_noise(np.full((400, 400), x), gain, read, rng)
        assert out.mean() == pytest.approx(x, abs=1e-3)
        assert out.var() == pytest.approx(gain * x + read * read, rel=0.03)


def test_depth_of_field_blurs_the_background_and_not_the_focused_part():
    rng = np.random.default_rng(1)
    img = rng.uniform(0.2, 0.8, (96, 96, 3))
    depth = np.full((96, 96), 1.5)
    depth[32:64, 32:64] = 0.5  # the target, in focus
    coc = sensor.coc_px(depth, 0.5, 1.4, focal_px=800.0, pitch_m=10e-6)  # an 8 mm lens
    assert np.all(coc[32:64, 32:64] < 1e-9) and coc[0, 0] > 4.0
    out = sensor.depth_of_field(img, coc)
    assert np.array_equal(out[32:64, 32:64], img[32:64, 32:64])
    hf = lambda a: np.abs(np.diff(a, axis=1)).mean()  # noqa: E731
    assert hf(out[:24, :24]) < 0.3 * hf(img[:24, :24])
    # thin lens: the circle of confusion doubles when the aperture opens two stops (N / 2)
    assert sensor.coc_px(depth, 0.5, 0.7, 800.0, 10e-6)[0, 0] == pytest.approx(2 * coc[0, 0])


def test_the_sensor_leaves_a_crop_alone_with_every_effect_off_and_changes_it_with_them():
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    depth = np.full((32, 32), 0.7)
    off = {"fstop": 0, "exposure_ev": 0.0, "noise_gain": 0.0, "noise_read": 0.0, "wb_r": 1.0,
           "wb_b": 1.0, "jpeg_quality": 0}
    assert np.array_equal(sensor.apply(rgb, depth, off, 300.0, rng), rgb)
    warm = sensor.apply(rgb, depth, {**off, "wb_r": 1.2, "wb_b": 0.8}, 300.0, rng)
    assert warm[..., 0].mean() > rgb[..., 0].mean() and warm[..., 2].mean() < rgb[..., 2].mean()
    jpeg = sensor.apply(rgb, depth, {**off, "jpeg_quality": 60}, 300.0, rng)
    assert not np.array_equal(jpeg, rgb) and jpeg.shape == rgb.shape


def test_the_camera_focuses_where_its_axis_meets_the_table():
    from scenegen.scene import cameras

    for eye in ([0.6, 0.0, 0.4], [-0.3, 0.5, 0.7]):
        R, t = cameras.look_at(np.asarray(eye), np.zeros(3))
        cam = cameras.camera_record(0, "oblique", cameras.intrinsics(64, 48, 55.0), R, t, 64, 48)
        assert sensor.autofocus_m(cam) == pytest.approx(np.linalg.norm(eye))  # the origin
    R, t = cameras.look_at(np.array([0.0, 0.0, 0.3]), np.array([1.0, 0.0, 0.3]))  # level
    cam = cameras.camera_record(0, "oblique", cameras.intrinsics(64, 48, 55.0), R, t, 64, 48)
    assert sensor.autofocus_m(cam) == 1.0  # its axis never meets the table


def test_crop_noise_has_the_grain_of_the_frame_pixels_under_it():
    """A crop at the frame's scale gets independent unit-variance noise per pixel; a crop
    magnifying the frame 3x gets grains 3 crop pixels wide (neighbours correlated), as a
    crop cut from a noisy frame has."""
    rng = np.random.default_rng(4)

    def stats(scale):
        from scenegen.crops.crop import crop_affine

        g = sensor.frame_grain(crop_affine(10.0, 20.0, 200 / scale, 200), 200, rng)[..., 0]
        return g.var(), np.corrcoef(g[:, :-1].ravel(), g[:, 1:].ravel())[0, 1]

    var1, corr1 = stats(1.0)
    var3, corr3 = stats(3.0)
    assert var1 == pytest.approx(1.0, rel=0.05) and abs(corr1) < 0.03
    assert corr3 > 0.6 and 0.3 < var3 < 1.0  # bilinear between frame pixels: less variance


def test_the_blur_of_a_crop_window_ignores_the_pixels_never_rendered():
    """render.region = "crops" renders windows; the rest of the frame is black. The blur
    averages over the rendered pixels only: a grey window stays grey to its edge."""
    lin = np.zeros((60, 80, 3))
    valid = np.zeros((60, 80), dtype=bool)
    valid[10:40, 20:60] = True
    lin[valid] = 0.4
    coc = np.full((60, 80), 12.0)  # sigma 5 px everywhere
    edge = (slice(10, 12), slice(20, 60))
    assert sensor.depth_of_field(lin, coc)[edge].mean() < 0.3  # black bleeds in
    out = sensor.depth_of_field(lin, coc, valid=valid)
    assert np.allclose(out[valid], 0.4) and np.all(out[~valid] == 0.0)


def test_distractors_are_drawn_settled_on_the_table_and_numbered_after_the_objects(
        recs, demo_catalog, tmp_path):
    import shutil

    from scenegen import scene

    cfg = _varied("clutter")
    spec = sample_scene(cfg, recs, 0, 5)
    assert 1 <= len(spec["distractors"]) <= 4
    assert spec["look"]["clutter"] == [d["kind"] for d in spec["distractors"]]
    assert sample_scene(Config(), recs, 0, 5)["objects"] == spec["objects"]
    root = tmp_path / "cat"
    shutil.copytree(demo_catalog, root)
    models = {r.model_id: r for r in recs}
    settled = scene.settle_scene(spec, models, root, cfg)
    assert settled["status"] == "ok", settled["reason"]
    n = len(settled["objects"])
    assert settled["distractors"], "every distractor left the table"
    for j, d in enumerate(settled["distractors"]):
        assert d["instance_index"] == n + j and abs(d["pose"]["t"][0]) <= 0.5
        assert 0.0 < d["pose"]["t"][2] < 0.3  # resting on the table or a part
        assert (root / "distractors" / f"{d['key']}.ply").exists()
    plain = scene.settle_scene(sample_scene(Config(), recs, 0, 5), models, root, Config())
    assert plain["status"] == "ok" and "distractors" not in plain


def test_shards_built_before_a_data_change_are_other_data():
    """Hash version 5 changed every config's silhouettes (exact amodal masks): a plan of
    version 4, paper look or varied, is other data, and one of version 5 resumes. (Version
    4 had changed only varied cameras, surfaces and finishes; 5 supersedes it.)"""
    from scenegen.pipeline.plan import _makes_same_data

    def plan_of(cfg, version):
        return {"config_hash_version": version, "config_hash": "0" * 16,
                "config": cfg.to_dict()}

    for factors in ((), ("lighting",), ("sensor",), ("surfaces",), ("finishes", "clutter")):
        cfg = _varied(*factors) if factors else Config()
        assert cfg.data_since()[0] == 5, factors
        assert not _makes_same_data(plan_of(cfg, 3), cfg), factors
        assert not _makes_same_data(plan_of(cfg, 4), cfg), factors
        assert _makes_same_data(plan_of(cfg, 5), cfg), factors
    assert "pixel centres" in Config().data_since()[1]


def test_the_meter_puts_the_log_average_at_middle_grey_and_keeps_a_black_bench_dark():
    grey = np.full((20, 20, 3), 0.045)  # two stops under middle grey...
    grey[:10] = 0.72  # ... half of it four stops brighter: log-average 0.18
    assert sensor.meter_ev(grey) == pytest.approx(0.0, abs=0.01)
    assert sensor.meter_ev(grey * 8) == pytest.approx(-3.0, abs=0.01)  # a white board, lit
    assert sensor.meter_ev(np.full((8, 8, 3), 0.02)) == 1.0  # black: lifted one stop only
    valid = np.zeros((20, 20), dtype=bool)
    valid[10:] = True
    assert sensor.meter_ev(grey, valid=valid) == pytest.approx(1.0)  # only the dark half


@pytest.mark.blender
@pytest.mark.slow
def test_a_varied_build_shows_each_factor_in_the_qa_report(tmp_path, small_config,
                                                          three_demo_models):
    """A real 3-scene varied build: QA passes, its look section summarises the draws and
    shows one example strip per factor, the lighting strip ordered warm to cool with one
    thumbnail a scene, the surfaces strip one a kind drawn, the finishes one a finish."""
    import cv2

    from scenegen import dataset
    from scenegen.config import RunOptions
    from scenegen.pipeline import build
    from scenegen.qa import checks as qa_checks
    from scenegen.qa import report

    models, labels = three_demo_models(tmp_path / "models")
    cfg = small_config()
    cfg.set("scene.look", "varied")
    cfg.dataset.scenes, cfg.dataset.shard_size = 3, 3
    out = tmp_path / "ds"
    assert build(cfg, out, models_dir=models, labels_path=labels, workers=1,
                 run=RunOptions(progress_bars=False)).ok
    path, doc, ok = report.run_qa(out)
    assert ok, [c for c in doc["checks"] if not c["passed"]]
    assert doc["figures"]["look"]["scenes"] == 3
    html = path.read_text()
    ds = dataset.open(out)
    built = report._built(out, ds.manifest)
    _, info = qa_checks.run_checks(ds)
    figs = dict(report._look_examples(built, info["decoded"]))
    for caption in figs:
        assert caption in html
    width = {k: cv2.imdecode(np.frombuffer(v, np.uint8), 1).shape[1] for k, v in figs.items()}
    tile = 2 * (cfg.render.width // 2)  # a half-size thumbnail shown at 2x
    assert width["lighting: scenes from the warmest to the coolest mean light"] == 3 * tile
    kinds = {lk["surface"] for lk in built["looks"]}
    assert width["surfaces: one scene of each kind drawn (up to 8)"] == len(kinds) * tile
    finishes = {s["material_id"] for s in info["decoded"].values()}
    assert width["finishes: a sampled crop of each finish (up to 10)"] == min(10, len(finishes)) * 192
    assert {"camera: from the widest to the narrowest aperture",
            "clutter: from the fewest to the most distractors"} <= set(figs)
    # the scenes table records the rig rendered, every light of it; the paper light's columns
    # are null (they describe a light this look does not render)
    import json

    from scenegen.store import parquet

    rows = parquet.read(out / "scenes" / "shard-00000.parquet")
    for row in rows:
        drawn = json.loads(row["spec"])["look"]
        table = json.loads(row["rig"])
        assert table["lights"] == drawn["lights"] and len(table["lights"]) >= 1
        assert table["world"] == {"kind": "gradient", **drawn["world"]}
        assert row["light_position"] is None and row["light_power_w"] is None


def test_light_kinds_default_is_frozen_not_the_registry():
    """lighting.kinds' default is a frozen list in the hash's terms, written out as a string
    literal, never derived from the registry (LIGHT_KINDS grows when a kind is added: a
    default that followed it would change every default varied build's data under its
    hash). Read from the source, so it fails the moment the default is computed."""
    import ast
    import dataclasses
    import inspect

    from scenegen.config import sections

    tree = ast.parse(inspect.getsource(sections))
    frozen = [n.value for n in tree.body if isinstance(n, ast.Assign)
              and any(getattr(t, "id", "") == "DEFAULT_LIGHT_KINDS" for t in n.targets)]
    assert len(frozen) == 1 and isinstance(frozen[0], ast.Constant)
    assert frozen[0].value == "point,area,spot,sun"
    (cls,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "LightingConfig"]
    (kinds,) = [n for n in cls.body if isinstance(n, ast.AnnAssign) and n.target.id == "kinds"]
    assert isinstance(kinds.value.args[0], ast.Name)
    assert kinds.value.args[0].id == "DEFAULT_LIGHT_KINDS"
    (field,) = [f for f in dataclasses.fields(sections.LightingConfig) if f.name == "kinds"]
    assert field.default == "point,area,spot,sun"


def test_light_kinds_are_one_registry_drawn_from_the_configs_kinds():
    """Each kind's draw (appearance/rig.py KINDS) and Blender object (render/lights.py
    BLENDER) are named by config.LIGHT_KINDS; a config draws from the kinds `lighting.kinds`
    names, which at its default (the frozen DEFAULT_LIGHT_KINDS) stays out of the hash: a
    kind added later changes no existing config's hash or draws."""
    from scenegen.config import LIGHT_KINDS
    from scenegen.render import lights

    assert tuple(rig.KINDS) == LIGHT_KINDS == tuple(lights.BLENDER)
    cfg = _varied("lighting")
    assert "kinds" not in cfg.data_dict()["lighting"]
    cfg.set("lighting.kinds", "area,sun")
    cfg.validate()
    assert "kinds" in cfg.data_dict()["lighting"] and cfg.hash() != _varied("lighting").hash()
    for bad in ("point,torch", "point,point", ""):
        other = _varied("lighting")
        with pytest.raises(ConfigError, match="comma-separated list, none twice, of point"):
            other.apply_overrides([f"lighting.kinds={bad}"])


def test_a_configs_light_kinds_are_the_only_ones_drawn(recs):
    cfg = _varied("lighting")
    cfg.apply_overrides(["lighting.kinds=area,sun"])
    kinds = {lt["kind"] for i in range(30)
             for lt in sample_scene(cfg, recs, 0, i)["look"]["lights"]}
    assert kinds == {"area", "sun"}


def test_draw_returns_its_draws_and_leaves_the_spec_it_is_given_alone(recs):
    """look.draw reads the paper's draws and returns the factors' (Draws.apply puts them in
    a spec), so the spec a sampler builds is never changed under it."""
    import copy

    cfg = _varied("surfaces", "finishes", "clutter")
    paper = sample_scene(Config(), recs, 0, 5)
    before = copy.deepcopy(paper)
    drawn = look.draw(cfg, 0, 5, paper)
    assert paper == before
    varied = drawn.apply(paper)
    assert paper == before
    assert {**varied, "config_hash": cfg.hash()} == sample_scene(cfg, recs, 0, 5)
    assert varied["distractors"] == drawn.distractors and varied["look"] == drawn.look
