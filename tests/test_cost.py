"""The cost estimate of a planned build (`build --dry-run`, `plan`) from the measured rates."""

import dataclasses
import json
import math
import re
import shutil
import subprocess
import sys

import pytest

from scenegen.config import Config
from scenegen.errors import UsageError
from scenegen.pipeline import cost


def _table(cfg: Config) -> dict:
    """A measured entry for cfg's preset: 8 crops a view, 20 core-s a view, 2.5 a crop, at
    a measured mean of 5.5 objects a scene and the preset's own settings."""
    return {"machine": "a test machine", "presets": {cfg.render.preset: {
        "scenes": 2, "views": 34, "crops": 272, "wall_s": 340.0, "crops_per_view": 8.0,
        "crops_per_core_hour": 1440.0,
        "core_s_per_view": 20.0, "core_s_per_crop": 2.5, "crop_size": 128, "frames": False,
        "objects_mean": 5.5, "cameras": 17, "date": "2026-12-16",
        "render": dataclasses.asdict(cfg.render.resolved())}}}


@pytest.mark.parametrize("region", ["crops", "crop_cameras"])
def test_an_estimate_is_views_times_the_measured_rates(region):
    cfg = Config()
    cfg.render.region = region
    table = _table(cfg)
    est = cost.estimate(cfg, 5000, table)
    assert est.views == 5000 * 17 and est.crops == pytest.approx(5000 * 17 * 8.0)
    per = 2.5 * est.crops if region == "crop_cameras" else 20.0 * est.views
    assert est.core_hours == pytest.approx(per / 3600)
    assert est.crops_per_core_hour == pytest.approx(est.crops / est.core_hours)
    assert est.differences == []
    # fewer objects a scene: fewer crops, in proportion to the mean (1..4: 2.5 of 5.5)
    cfg.scene.objects_min, cfg.scene.objects_max = 1, 4
    fewer = cost.estimate(cfg, 5000, table)
    assert fewer.crops == pytest.approx(est.crops * 2.5 / 5.5)
    # what the measurement did not cover is named, not extrapolated
    cfg.render.spp, cfg.crops.size = 64, 96
    diffs = cost.estimate(cfg, 5000, table).differences
    assert any(d.startswith("render.spp=64 (measured:") for d in diffs)
    assert "crops.size=96 (measured: 128)" in diffs
    text = "\n".join(cost.estimate(cfg, 5000, table).lines(workers=2))
    assert "not measured with: render.spp=64" in text and "85,000" in text


def test_every_region_has_one_strategy_and_the_cost_model_asks_it():
    """render.region's choices are the strategies' names; output.frames renders whole frames
    (and is costed per view) whatever the region."""
    from scenegen.config import RenderPreset
    from scenegen.render.strategy import STRATEGIES, CropCameras, WholeFrames, strategy_for

    choices = next(f for f in dataclasses.fields(RenderPreset) if f.name == "region")
    assert set(STRATEGIES) == set(choices.metadata["rule"].choices)
    cfg = Config()
    for region, strategy in STRATEGIES.items():
        cfg.render.region = region
        assert type(strategy_for(cfg)) is strategy
    cfg.output.frames = True
    assert type(strategy_for(cfg)) is WholeFrames
    table = _table(cfg)
    assert cost.estimate(cfg, 10, table).core_hours == pytest.approx(10 * 17 * 20.0 / 3600)
    cfg.output.frames = False
    assert type(strategy_for(cfg)) is CropCameras and CropCameras.per == "crop"
    assert cost.estimate(cfg, 10, table).core_hours == pytest.approx(10 * 17 * 8 * 2.5 / 3600)


def test_a_preset_not_measured_has_no_estimate():
    cfg = Config()
    assert cost.estimate(cfg, 10, {"machine": "m", "presets": {}}) is None


def test_the_shipped_rates_cover_every_preset_and_agree_with_themselves():
    from scenegen.config import PRESETS

    table = cost.measured_table()
    assert set(PRESETS) <= set(table["presets"])
    for name, m in table["presets"].items():
        assert m["views"] == m["scenes"] * m["cameras"] and m["crops"] > 0
        assert m["core_s_per_view"] * m["views"] == pytest.approx(m["wall_s"] * m["cores"], rel=0.01)
        # the 5,000-scene figures are the estimate `build --dry-run` prints for the preset
        cfg = Config()
        cfg.render.preset = name
        est = cost.estimate(cfg, 5000, table)
        assert m["crops_5000_scenes"] == pytest.approx(est.crops, abs=1)
        assert m["core_hours_5000_scenes"] == pytest.approx(est.core_hours, abs=0.1)
        # measured with the preset as it is now (else the rates describe another preset)
        assert m["render"] == {k: v for k, v in dataclasses.asdict(PRESETS[name]).items()
                               if k in m["render"]}, name


@pytest.mark.slow  # a real catalog ingest and plan of 5,000 scenes, nothing rendered
def test_build_dry_run_and_plan_print_the_estimate_of_the_planned_scenes(tmp_path):
    from scenegen import catalog

    table = cost.measured_table()["presets"]["default"]
    # the estimate is of the measured rate, not of the catalog: one part keeps the ingest short
    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models)
    res = subprocess.run([sys.executable, "-m", "scenegen", "build", "--scenes", "5000",
                          "--models", str(models), "--dry-run", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    crops = float(re.search(r"crops\s+~([\d,]+)", res.stdout).group(1).replace(",", ""))
    hours = float(re.search(r"core-hours\s+~([\d,.]+)", res.stdout).group(1).replace(",", ""))
    assert crops == pytest.approx(table["crops_5000_scenes"], rel=0.001)
    assert hours == pytest.approx(table["core_hours_5000_scenes"], rel=0.01)
    assert "85,000" in res.stdout and "not measured with" not in res.stdout
    assert not (tmp_path / "o" / "crops").exists() or not any((tmp_path / "o" / "crops").iterdir())
    # plan (the cluster path) prints it too, for the scenes still to build
    res = subprocess.run([sys.executable, "-m", "scenegen", "plan", "--scenes", "100",
                          "--models", str(models), "--out", str(tmp_path / "p"),
                          "--set", "render.spp=64"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "estimate for 100 scenes" in res.stdout and "render.spp=64" in res.stdout
    json.loads((tmp_path / "p" / "plan.json").read_text())


def test_slurm_time_limits_parse_in_every_form_sbatch_takes():
    """One parser (pipeline/backends/common.py) for every backend's tasks and the cost
    model's warning."""
    from scenegen.pipeline.backends import common

    assert cost.slurm_seconds is common.slurm_seconds
    for bad in ("4h", "1-", "-02", "1:2:3:4", "", "04:00:00x"):
        assert cost.slurm_seconds(bad) is None, bad
        with pytest.raises(UsageError, match="--time"):
            common.time_limit_s(bad)
    assert cost.slurm_seconds("30") == 1800
    assert cost.slurm_seconds("30:15") == 1815
    assert cost.slurm_seconds("04:00:00") == 4 * 3600
    assert cost.slurm_seconds("1-02") == 86400 + 2 * 3600
    assert cost.slurm_seconds("1-02:30") == 86400 + 2 * 3600 + 1800
    assert cost.slurm_seconds("2-00:00:10") == 2 * 86400 + 10
    assert cost.slurm_seconds("UNLIMITED") == cost.slurm_seconds("infinite") == math.inf


def test_a_shard_estimated_over_the_time_limit_is_warned_about():
    cfg = Config()  # default, 17 cameras: 50 scenes are 850 views
    m = cost.measured_table()["presets"]["default"]
    hours = 50 * 17 * m["core_s_per_view"] / 2 / 3600  # on 2 CPUs
    over = cost.shard_over_limit(cfg, 50, 2, f"{int(hours * 60) - 1}")
    assert over is not None and "--shard-size" in over and f"~{hours:.1f} h on 2 CPUs" in over
    assert cost.shard_over_limit(cfg, 50, 2, f"{int(hours * 60) + 2}") is None
    assert cost.shard_over_limit(cfg, 50, 2, "UNLIMITED") is None


def test_a_varied_look_scales_the_estimate_by_its_measured_ratio():
    cfg = Config()
    table = _table(cfg)
    paper = cost.estimate(cfg, 100, table).core_hours
    cfg.set("lighting.mode", "varied")
    unmeasured = cost.estimate(cfg, 100, table)
    assert unmeasured.core_hours == pytest.approx(paper)
    assert any("its cost is not measured" in d for d in unmeasured.differences)
    table["look"] = {"preset": "preview", "width": 320, "date": "2026-12-17",
                     "render_ratio": {"lighting": 1.5, "sensor": 1.1, "surfaces": 0.9,
                                      "finishes": 1.0, "clutter": 1.2, "varied": 1.4},
                     "varied_factors": ["lighting", "surfaces", "finishes", "sensor", "clutter"]}
    assert cost.estimate(cfg, 100, table).core_hours == pytest.approx(1.5 * paper)
    cfg.set("sensor.mode", "varied")
    assert cost.estimate(cfg, 100, table).core_hours == pytest.approx(1.65 * paper)
    every = Config()
    every.set("scene.look", "varied")
    est = cost.estimate(every, 100, table)
    assert est.core_hours == pytest.approx(1.4 * paper)
    assert any(d.startswith("look varied (lighting, surfaces, finishes, sensor, clutter): x1.40")
               for d in est.differences)
    every.set("clutter.mode", "paper")  # not the measured whole: the product of its factors
    assert cost.estimate(every, 100, table).core_hours == pytest.approx(1.5 * 1.1 * 0.9 * paper)
