"""The typed config: paper defaults, TOML round trip, overrides, hash."""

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
    with pytest.raises(ConfigError, match="not a int"):
        cfg.set("cameras.n_oblique", "many")
    with pytest.raises(ConfigError, match="unknown preset"):
        cfg.set("render.preset", "ultra")
        cfg.render.resolved()


def test_print_config_shows_overrides(capsys):
    assert cli.main(["build", "--print-config", "--set", "cameras.n_oblique=7"]) == 0
    out = capsys.readouterr().out
    assert "n_oblique = 7" in out and "[physics]" in out
    assert cli.main(["build", "--print-config", "--set", "cameras.bogus=1"]) == 2
