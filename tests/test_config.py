import math

import pytest

from skytwin.config import Config, ConfigError, load_config, to_dict


def test_defaults_are_the_papers():
    cfg = Config()
    assert cfg.area.size_x_m == 1000 and cfg.area.grid_m == 100 and cfg.area.cell_x_m == 10
    assert cfg.mission.n_users == 10 and cfg.mission.data_mbit == 10
    assert cfg.uav.v_max_mps == 40 and cfg.uav.z_min_m == 10 and cfg.uav.z_max_m == 140
    assert math.isclose(cfg.slot.slot_s, 1.2)
    assert cfg.radio.p_bs_dbm == 40 and cfg.radio.noise_dbm == -75
    assert cfg.scheduler.t0 == 2000 and cfg.scheduler.iterations == 4000
    assert cfg.reward.w7 == 500 and cfg.td3.batch_size == 256


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"uav.v_max_mps": -1.0}, ["v_max_mps", "-1", "(0.0"]),
        ({"mission.n_users": 0}, ["n_users", "0", "[1"]),
        ({"uav.z_min_m": 140.0}, ["z_min_m", "140"]),
        ({"uav.speed": 3}, ["uav.speed", "unknown"]),
        ({"radio.noise_dbm": math.inf}, ["noise_dbm", "inf", "finite"]),
        ({"radio.p_bs_dbm": math.nan}, ["p_bs_dbm", "nan"]),
        ({"area.grid_m": 10.5}, ["grid_m", "integer"]),
        ({"nosuch.key": 1}, ["nosuch"]),
    ],
)
def test_bad_values_name_field_value_and_range(change, words):
    with pytest.raises(ConfigError) as err:
        Config().override(change)
    for word in words:
        assert word in str(err.value)


def test_configs_are_frozen():
    with pytest.raises(AttributeError):
        Config().uav.v_max_mps = 1.0  # type: ignore[misc]


def test_toml_round_trip_and_override(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[mission]\nn_users = 12\n[uav]\nstart_m = [20.0, 20.0, 30.0]\n")
    cfg = load_config(path, {"reward.w1": 50.0})
    assert cfg.mission.n_users == 12 and cfg.uav.start_m == (20.0, 20.0, 30.0)
    assert cfg.reward.w1 == 50.0 and cfg.mission.data_mbit == 10
    assert to_dict(cfg)["mission"]["n_users"] == 12


def test_unknown_key_in_file_is_an_error(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[mission]\nusers = 12\n")
    with pytest.raises(ConfigError, match="users"):
        load_config(path)
