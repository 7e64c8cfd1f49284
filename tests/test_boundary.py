"""uav.boundary: ``veto`` is the paper's behaviour unchanged, ``clamp`` keeps every move
inside the flight box and spends the commanded distance along the band."""

import hashlib
import math

import numpy as np
import pytest

from skytwin.config import Config, ConfigError
from skytwin.simulator import Simulator
from skytwin.world.city import scene_from_seed
from skytwin.world.kinematics import clamp_into_box, heading_rad, propose_move

BOX = (1000.0, 1000.0, 10.0, 140.0)


def _inside(q, box=BOX, tol=1e-9):
    sx, sy, lo, hi = box
    return -tol <= q[0] <= sx + tol and -tol <= q[1] <= sy + tol and lo - tol <= q[2] <= hi + tol


def test_a_move_inside_the_box_is_left_alone():
    q, clamped = clamp_into_box((500.0, 500.0, 50.0), (520.0, 480.0, 60.0), 0.3, BOX)
    assert q == (520.0, 480.0, 60.0) and not clamped


def test_straight_up_at_the_ceiling_becomes_level_flight_at_full_speed():
    p = (500.0, 500.0, 140.0)
    q, _ = propose_move(np.array(p), np.array([1.0, -1.0, 0.0]), 40.0, 1.2)  # 48 m up
    got, clamped = clamp_into_box(p, tuple(q), heading_rad([1.0, -1.0, 0.0]), BOX)
    assert clamped and got[2] == 140.0
    assert math.isclose(math.dist(p, got), 48.0) and math.isclose(got[0], 452.0)  # psi = pi


def test_a_climb_through_the_ceiling_stops_there_and_keeps_its_length():
    p = (300.0, 300.0, 120.0)
    action = np.array([1.0, -0.5, -0.5])  # 45 degrees up, heading +y
    q, _ = propose_move(np.array(p), action, 40.0, 1.2)
    got, _ = clamp_into_box(p, tuple(q), heading_rad(action), BOX)
    assert got[2] == 140.0 and math.isclose(math.dist(p, got), 48.0)
    assert math.isclose(got[0], 300.0, abs_tol=1e-9) and got[1] > q[1]


def test_a_wall_is_slid_along():
    got, clamped = clamp_into_box((995.0, 500.0, 50.0), (1030.0, 520.0, 50.0), 0.5, BOX)
    assert clamped and got == (1000.0, 520.0, 50.0)


@pytest.mark.parametrize("seed", range(40))
def test_clamped_end_points_lie_in_the_box_and_are_no_longer_than_commanded(seed):
    rng = np.random.default_rng(seed)
    p = (rng.uniform(0, 1000), rng.uniform(0, 1000), rng.uniform(10, 140))
    action = rng.uniform(-1, 1, 3)
    q, _ = propose_move(np.array(p), action, 40.0, 1.2)
    got, _ = clamp_into_box(p, tuple(q), heading_rad(action), BOX)
    assert _inside(got) and math.dist(p, got) <= math.dist(p, q) + 1e-9


@pytest.mark.parametrize("mode", ["twin", "strict", "snapshot"])
def test_with_clamp_no_executed_position_leaves_the_box(mode):
    cfg = Config().override({"uav.boundary": "clamp"})
    box = (cfg.area.size_x_m, cfg.area.size_y_m, cfg.uav.z_min_m, cfg.uav.z_max_m)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        scene = scene_from_seed(cfg, seed)
        sim = Simulator(cfg, scene, list(range(scene.n_users)), mode, rng)
        pushes = [np.array([1.0, -1.0, 0.2]), np.array([1.0, 1.0, 0.5]), np.array([1.0, 0.0, -1.0])]
        for t in range(400):
            sim.step(pushes[(t // 40) % 3] if t % 2 else rng.uniform(-1, 1, 3))
        assert all(_inside(p, box) for p in sim.trail_m)
        assert sim.clamped_total > 0 and sim.averted_total < 400


def test_veto_is_exactly_the_paper_behaviour_of_before():
    """A digest of two 300-slot random flights made with the code before uav.boundary."""
    cfg = Config()
    assert cfg.uav.boundary == "veto"
    out = []
    for seed in (3, 4):
        scene = scene_from_seed(cfg, seed)
        rng = np.random.default_rng(seed)
        sim = Simulator(cfg, scene, list(range(scene.n_users)), "twin", np.random.default_rng(seed))
        for _ in range(300):
            a = rng.uniform(-1, 1, 3)
            a[1] = rng.choice([-1.0, 1.0, a[1]])
            sim.step(a)
        assert sim.clamped_total == 0
        out.append(np.round(np.array(sim.trail_m), 6))
        out.append(np.array([sim.averted_total, sim.crashes_total, sim.served.sum()]))
    digest = hashlib.sha256(b"".join(o.tobytes() for o in out)).hexdigest()[:16]
    assert digest == "00b281f65c14f432"


def test_an_unknown_boundary_mode_is_a_clear_error():
    with pytest.raises(ConfigError, match=r"boundary = 'bounce' is unknown; allowed: veto, clamp"):
        Config().override({"uav.boundary": "bounce"})
