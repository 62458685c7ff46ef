"""The typed config: paper defaults, TOML round trip, overrides, hash."""

import json
import shutil
from pathlib import Path

import pytest

from scenegen import cli
from scenegen.config import Config, ConfigError


def test_defaults_are_the_papers_recipe():
    cfg = Config()
    assert cfg.cameras.n_oblique == 15 and cfg.cameras.radius_mean_m == 0.75
    assert cfg.cameras.height_mean_m == 0.5 and cfg.cameras.height_std_m == 0.1
    assert cfg.cameras.overhead_xy_m == 0.05
    assert cfg.catalog.max_diagonal_m == 0.3 and cfg.catalog.target_diagonal_m < 0.3
    assert cfg.crops.min_visib_fract == 0.1


def test_toml_round_trip_and_hash(tmp_path):
    cfg = Config()
    cfg.set("physics.time_limit_s", "3.5")
    cfg.set("render.preset", "preview")
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    back = Config.load(path)
    assert back.to_dict() == cfg.to_dict() and back.hash() == cfg.hash()
    assert Config().hash() != cfg.hash()
    more = Config()
    more.dataset.scenes = 17  # the scene count does not change the data of a scene
    assert more.hash() == Config().hash()


def test_bad_overrides_name_the_field():
    cfg = Config()
    with pytest.raises(ConfigError, match="no field 'nope'"):
        cfg.set("physics.nope", 1)
    with pytest.raises(ConfigError, match="not an int"):
        cfg.set("cameras.n_oblique", "many")
    with pytest.raises(ConfigError, match="must be one of preview, default, final"):
        cfg.set("render.preset", "ultra")  # refused where it is set


def test_print_config_shows_overrides(capsys):
    assert cli.main(["build", "--print-config", "--set", "cameras.n_oblique=7"]) == 0
    out = capsys.readouterr().out
    assert "n_oblique = 7" in out and "[physics]" in out
    assert cli.main(["build", "--print-config", "--set", "cameras.bogus=1"]) == 2


# ---- every bad value is refused before any work, naming the field ------------------------

def _bad_values(f):
    """Out-of-range and wrong-typed values for one field, from its declared rule."""
    r = f.metadata["rule"]
    if r.choices is not None:
        return ["definitely-not-a-choice"]
    bad = ["abc"]
    if r.ge is not None:
        bad.append(r.ge - 1)
    if r.gt is not None:
        bad.append(r.gt - 1 if "int" in str(f.type) else r.gt - 0.5)
    if r.le is not None:
        bad.append(r.le + 1)
    if r.lt is not None:
        bad.append(r.lt + 1)
    return bad


def test_every_config_field_declares_a_rule_and_refuses_bad_values():
    import dataclasses

    cfg = Config()
    for sf in dataclasses.fields(cfg):
        for f in dataclasses.fields(getattr(cfg, sf.name)):
            dotted = f"{sf.name}.{f.name}"
            assert "rule" in f.metadata, f"{dotted} has no rule (declare one with rule(...))"
            for bad in _bad_values(f):
                with pytest.raises(ConfigError, match=dotted.replace(".", r"\.")):
                    Config().set(dotted, bad, source="test")
                with pytest.raises(ConfigError, match="test"):  # and says where it came from
                    Config().set(dotted, bad, source="test")


def test_relations_are_checked_after_all_overrides_and_name_their_sources():
    cfg = Config()
    cfg.apply_overrides(["scene.objects_max=12", "scene.objects_min=10"])  # fine in this order
    with pytest.raises(ConfigError, match=r"objects_min <= objects_max.*--set scene\.objects_min=9"):
        Config().apply_overrides(["scene.objects_min=9", "scene.objects_max=2"])
    with pytest.raises(ConfigError, match="at least one camera"):
        Config().apply_overrides(["cameras.n_oblique=0", "cameras.n_overhead=0"])
    bad = Config()
    bad.light.power_min_w = 900.0  # set in code: caught by validate (and so by build)
    with pytest.raises(ConfigError, match="power_min_w <= power_max_w"):
        bad.validate()


def test_config_file_values_are_checked_with_the_file_named(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[crops]\nmin_visib_fract = 1.5\n")
    with pytest.raises(ConfigError, match=r"crops\.min_visib_fract = 1\.5 \(.*bad\.toml\): must be"):
        Config.load(path)


def test_print_config_shows_what_each_field_accepts(capsys):
    assert cli.main(["build", "--print-config"]) == 0
    out = capsys.readouterr().out
    assert "shard_size = 50  # >= 1" in out
    assert 'scale_policy = "fit"  # one of fit, shrink, none' in out
    assert "# and: objects_min <= objects_max" in out
    assert Config.from_dict(__import__("tomllib").loads(out)).hash() == Config().hash()


@pytest.mark.parametrize("argv, says", [
    (["--shard-size", "0"], "dataset.shard_size = 0 (--shard-size): must be >= 1"),
    (["--scenes", "-5"], "dataset.scenes = -5 (--scenes): must be >= 1"),
    (["--set", "scene.objects_min=9", "--set", "scene.objects_max=2"], "objects_min <= objects_max"),
    (["--set", "cameras.n_oblique=0", "--set", "cameras.n_overhead=0"], "at least one camera"),
    (["--workers", "0"], "--workers 0: must be at least 1"),
    (["--set", "render.spp=abc"], "'abc' is not an int"),
    (["--set", "render.nope=1"], "has no field 'nope'"),
])
def test_bad_command_lines_are_refused_with_one_line_and_nothing_written(argv, says, tmp_path,
                                                                         capsys):
    out = tmp_path / "never"
    assert cli.main(["build", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_out_that_is_a_file_and_models_without_cad_files_are_refused(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert cli.main(["build", "--out", str(afile)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no models here")
    assert cli.main(["build", "--models", str(empty), "--out", str(tmp_path / "o")]) == 2
    assert "no CAD or mesh file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, says", [
    (["models", "generate", "--formats", ",", "--out", "{out}"], "--formats: no format given"),
    (["models", "generate", "--seed", "-5", "--out", "{out}"], "--seed -5: a seed is a whole"),
    (["models", "generate", "--count", "100000000", "--out", "{out}"], "at most 1,000,000 parts"),
    (["models", "generate", "--count", "900000", "--out", "{out}"], "GB free"),
    (["models", "preview", "--seed", "-1", "--out", "{out}/sheet.png"], "--seed -1: a seed"),
])
def test_bad_generator_arguments_are_one_line_and_nothing_written(argv, says, tmp_path, capsys,
                                                                  monkeypatch):
    import shutil

    out = tmp_path / "never"
    usage = shutil.disk_usage(tmp_path)
    # a disk with 1 GB free: 900,000 parts (about 90 GB) do not fit
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage._replace(free=10**9))
    assert cli.main([a.replace("{out}", str(out)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_gpus_given_by_the_environment_are_refused_naming_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SCENEGEN_GPUS", "0")
    assert cli.main(["build", "--dry-run", "--scenes", "1", "--out", str(tmp_path / "o")]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("error: SCENEGEN_GPUS (environment) 0: render.device is CPU"), line


def test_a_symlink_loop_in_the_models_folder_is_a_rejected_file_not_a_traceback(tmp_path):
    from scenegen import catalog

    models = tmp_path / "m"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models / "nut.ply")
    (models / "a.stl").symlink_to("b.stl")
    (models / "b.stl").symlink_to("a.stl")
    found = {rel: why for rel, _, why in catalog.discover(models)}
    assert found["nut.ply"] is None
    assert "symlink loop" in found["a.stl"] and "symlink loop" in found["b.stl"]


@pytest.mark.parametrize("argv, says", [
    (["{ds}", "--batch", "0"], "--batch 0: at least 1"),
    (["{ds}", "--steps", "0"], "--steps 0: at least 1"),
    (["{ds}", "--steps", "-1"], "--steps -1: at least 1"),
    (["{ds}", "--lr", "nan"], "--lr nan: a finite rate above 0"),
    (["{tmp}/nothing"], "no manifest.json"),
    (["{ds}", "--split-file", "{tmp}/none.json"], "--split-file"),
])
def test_the_pose_example_refuses_bad_arguments_in_one_line(argv, says, tmp_path):
    import subprocess
    import sys

    ds = tmp_path / "ds"
    ds.mkdir()
    (ds / "manifest.json").write_text("{}")
    script = Path(__file__).resolve().parents[1] / "examples" / "train_pose.py"
    res = subprocess.run([sys.executable, str(script), *[a.format(ds=ds, tmp=tmp_path)
                                                         for a in argv]],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    line, = res.stderr.strip().splitlines()
    assert says in line, line


def test_a_split_file_naming_no_model_of_the_dataset_says_so(tmp_path):
    from scenegen.dataset.indexing import read_splits
    from scenegen.errors import UsageError

    models = {"nut-1": {"source_path": "nut.ply"}, "washer-2": {"source_path": "washer.ply"}}
    f = tmp_path / "split.json"
    f.write_text(json.dumps({"train": ["bolt.stl"], "test": ["gear.stl"]}))
    with pytest.raises(UsageError, match="none of its 2 entries is a model id or source path"):
        read_splits(f, models, 0)
    f.write_text("[1, 2]")
    with pytest.raises(UsageError, match="expected"):
        read_splits(f, models, 0)
    f.write_text(json.dumps({"train": ["nut.ply"], "test": ["washer-2", "gear.stl"]}))
    assert read_splits(f, models, 0) == {"nut-1": "train", "washer-2": "test", "gear.stl": "test"}
    f.write_text(json.dumps({"train": ["nut.ply"], "tset": ["washer-2"]}))
    with pytest.raises(UsageError, match="key 'tset' is not a split"):
        read_splits(f, models, 0)


def test_a_webdataset_shuffle_seed_out_of_range_is_one_line(tmp_path, capsys):
    from scenegen import cli

    for seed in ("-1", str(2 ** 63)):
        assert cli.main(["export", "webdataset", str(tmp_path / "ds"), str(tmp_path / "w"),
                         "--shuffle", seed]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"--shuffle {seed}: a seed is a whole number" in err[0], err


@pytest.mark.slow  # ingests the demo parts (into a temporary folder: a dry run writes nothing)
def test_a_dry_run_names_no_dataset_folder_it_did_not_make(tmp_path, capsys):
    from scenegen import catalog

    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models)
    out = tmp_path / "never"
    assert cli.main(["build", "--dry-run", "--scenes", "1", "--models", str(models),
                     "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "planned (dry run)" in printed and "dataset:" not in printed, printed
    assert not out.exists()


def test_the_default_preset_is_the_render_settings_own_defaults_and_added_fields_hash_as_before():
    """RenderPreset() is PRESETS["default"]; a field marked `added` at its default is in
    neither the written config nor the hash (so the configs before it keep theirs), and off
    its default it is in both."""
    import dataclasses

    from scenegen.config import PRESETS, RenderPreset

    assert RenderPreset() == PRESETS["default"]
    cfg = Config()
    added = [(sf.name, f.name) for sf in dataclasses.fields(cfg)
             for f in dataclasses.fields(getattr(cfg, sf.name)) if f.metadata.get("added")]
    assert ("output", "images") in added and ("lighting", "spot_cone_max_deg") in added
    cfg.set("scene.look", "varied")
    d, h = cfg.data_dict(), cfg.hash()
    for section, name in added:
        assert name not in d.get(section, {}) and name not in cfg.to_dict().get(section, {})
    cfg.set("lighting.spot_cone_max_deg", 80.0)
    assert cfg.data_dict()["lighting"]["spot_cone_max_deg"] == 80.0 and cfg.hash() != h
    assert cfg.to_dict()["lighting"]["spot_cone_max_deg"] == 80.0
    assert Config.from_dict(cfg.to_dict()).hash() == cfg.hash()


def test_a_rig_that_sees_past_the_16_bit_depth_range_is_refused_naming_both_values():
    """Depth is stored in 65535 steps of crops.depth_scale_mm: a rig that can see farther
    would store clipped depth (issue 54), so the config is refused before any work."""
    import numpy as np

    from scenegen.config import farthest_depth_m
    from scenegen.store.images import depth_to_uint16

    far, _ = farthest_depth_m(Config())
    assert 1.5 < far < 6.5535  # the paper's rig fits the default 0.1 mm step
    for sets in (["cameras.radius_mean_m=4", "crops.depth_scale_mm=0.05"],
                 ["cameras.radius_mean_m=10"]):
        cfg = Config()
        with pytest.raises(ConfigError) as err:
            cfg.apply_overrides(sets)
        msg = str(err.value)
        assert "cameras.radius_mean_m" in msg and "crops.depth_scale_mm" in msg, msg
        assert "set crops.depth_scale_mm=" in msg, msg
    cfg = Config()
    cfg.apply_overrides(["cameras.radius_mean_m=4", "crops.depth_scale_mm=0.1"])  # 6.55 m: fits
    assert np.array_equal(depth_to_uint16(np.float32([0.0, 6.5535]), 0.1), [0, 65535])
    with pytest.raises(ValueError, match="past the 6.5535 m"):
        depth_to_uint16(np.float32([6.56]), 0.1)
