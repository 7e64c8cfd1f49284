"""The least-energy reference (skytwin.planning.frugal, planner-oracle-energy)."""

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.energy import min_energy_speed_mps, min_power_speed_mps
from skytwin.planning.frugal import SpeedCapped, cap_speeds, energy_portfolio
from skytwin.planning.portfolio import Candidate, best_flight
from skytwin.world.kinematics import move_floats


class _Full:
    name = "full"

    def reset(self, env):
        pass

    def act(self, obs, env):
        return np.array([1.0, -1.0, 0.3], dtype=np.float32)


def test_a_capped_policy_flies_at_most_its_speed_and_keeps_the_heading():
    cfg = Config()
    capped = SpeedCapped(_Full(), 0.25)
    a = capped.act(None, None)
    _, speed = move_floats((0.0, 0.0, 50.0), a, cfg.uav.v_max_mps, cfg.slot.slot_s)
    assert speed == pytest.approx(0.25 * cfg.uav.v_max_mps)
    assert a[1:].tolist() == pytest.approx([-1.0, 0.3])
    assert SpeedCapped(_Full(), 1.0).act(None, None)[0] == 1.0
    with pytest.raises(ValueError, match="must lie in"):
        SpeedCapped(_Full(), 0.0)


def test_the_caps_are_the_range_and_endurance_speeds():
    cfg = Config()
    caps = cap_speeds(cfg)
    assert caps["range"] * 40.0 == pytest.approx(min_energy_speed_mps(cfg.energy))  # 18.3 m/s
    assert caps["endurance"] * 40.0 == pytest.approx(min_power_speed_mps(cfg.energy))  # 10.2
    assert 18.0 < caps["range"] * 40.0 < 18.6 and 10.0 < caps["endurance"] * 40.0 < 10.4


def test_the_energy_portfolio_slows_the_rules_only():
    from skytwin.methods import METHODS

    method = METHODS["planner-oracle"]
    cands = [Candidate(label, method, _Full) for label in ("plan", "on-the-move", "scripted-x")]
    cands.append(Candidate("dt-td3", method, _Full))
    labels = [c.label for c in energy_portfolio(cands, Config())]
    assert labels[:4] == ["plan", "on-the-move", "scripted-x", "dt-td3"]
    assert set(labels[4:]) == {
        "on-the-move@range",
        "scripted-x@range",
        "on-the-move@endurance",
        "scripted-x@endurance",
    }


def test_the_energy_reference_spends_no_more_than_the_time_reference():
    """Its portfolio holds the time reference's flight: on each city its energy is at most
    that flight's, and here (paper city 0) far less, in more time."""
    from skytwin.evaluate import evaluate

    cfg = Config()
    time_ref = evaluate("planner-oracle", cfg, range(1), workers=1)["scenarios"][0]
    energy_ref = evaluate("planner-oracle-energy", cfg, range(1), workers=1)["scenarios"][0]
    assert time_ref["completed"] and energy_ref["completed"]
    assert energy_ref["energy_j"] <= time_ref["energy_j"]
    assert energy_ref["energy_j"] < 0.85 * time_ref["energy_j"]
    assert energy_ref["mission_time_s"] >= time_ref["mission_time_s"]


def test_best_flight_refuses_an_unknown_objective():
    with pytest.raises(ValueError, match="allowed: time, energy"):
        best_flight(None, [], "speed")
