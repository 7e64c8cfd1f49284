import dataclasses
import math

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.radio.channel import bs_uav_rate_bps, uav_gu_rates_bps
from skytwin.simulator import SHIELD_MODES, Simulator, SlotOutcome
from skytwin.twin.footprint import disk_mask
from skytwin.world.city import height_map_m, scene_from_seed
from skytwin.world.geometry import segments_hit_boxes
from skytwin.world.kinematics import propose_move
from skytwin.world.scene import Scene

CFG = Config()
NO_FADING = CFG.override({"radio.fading": False})
HOVER = np.array([-1.0, 0.0, 0.0])  # speed 0
EAST = np.array([1.0, 0.0, -1.0])  # v_max, psi_ver = pi/2, psi_hor = 0: +x at 48 m a slot
UP = np.array([1.0, -1.0, 0.0])  # v_max straight up


def _scene(users, boxes=()) -> Scene:
    lo = np.array([b[0] for b in boxes], dtype=float).reshape(-1, 3)
    hi = np.array([b[1] for b in boxes], dtype=float).reshape(-1, 3)
    return Scene(box_min_m=lo, box_max_m=hi, users_m=np.array(users, dtype=float))


def _sim(scene, cfg=NO_FADING, mode="twin", schedule=None, seed=0) -> Simulator:
    schedule = list(range(scene.n_users)) if schedule is None else schedule
    return Simulator(cfg, scene, schedule, mode, np.random.default_rng(seed))


def test_the_forward_map_is_equation_1():
    """move_floats (the simulator's) against eq. 1 written out in numpy, clipped actions."""
    from skytwin.world.kinematics import move_floats

    rng = np.random.default_rng(0)
    for a in rng.uniform(-1.5, 1.5, (2000, 3)):
        p = rng.uniform(0, 1000, 3)
        u = (np.clip(a, -1, 1) + 1) / 2
        v, ver, hor = 40.0 * u[0], np.pi * u[1], 2 * np.pi * u[2]
        step = (
            1.2 * v * np.array([np.sin(ver) * np.cos(hor), np.sin(ver) * np.sin(hor), np.cos(ver)])
        )
        got, speed = move_floats(tuple(p), a, 40.0, 1.2)
        assert np.allclose(got, p + step, rtol=0, atol=1e-9) and speed == pytest.approx(v)
        assert np.array_equal(propose_move(p, a, 40.0, 1.2)[0], np.array(got))
    got, _ = move_floats((0.0, 0.0, 0.0), [1, 0, -1], 40.0, 1.2)  # a plain list works too
    assert np.allclose(got, [48.0, 0.0, 0.0])


@pytest.mark.parametrize("bad", [[0.0, np.nan, 0.0], [0.0, 0.0], [0.0, 0.0, np.inf]])
def test_bad_actions_raise(bad):
    sim = _sim(_scene([[500, 500, 0]]))
    with pytest.raises(ValueError, match="action"):
        sim.step(np.array(bad))
    assert sim.t == 0


def test_fast_outcome_is_a_plain_frozen_slot_outcome():
    out = _sim(_scene([[500, 500, 0]])).step(HOVER)
    fields = {f.name: getattr(out, f.name) for f in dataclasses.fields(SlotOutcome)}
    assert out == SlotOutcome(**fields) and type(out) is SlotOutcome
    assert set(vars(out)) == set(fields)
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.bits = 1.0


def test_bad_mode_or_schedule_raise():
    scene = _scene([[500, 500, 0], [600, 600, 0]])
    with pytest.raises(ValueError, match="shield_mode"):
        _sim(scene, mode="dt")
    for bad in ([0, 0], [0], [1, 2], [0.0, 1.0]):
        with pytest.raises(ValueError, match="permutation"):
            _sim(scene, schedule=bad)


def test_initial_sensing_and_footprint():
    sim = _sim(_scene([[500, 500, 0]]))
    start = np.array(CFG.uav.start_m)
    z = start[2]
    assert sim.t == 0 and np.array_equal(sim.position_m, start) and len(sim.trail_m) == 1
    sens = disk_mask(start, z * math.tan(CFG.radio.beta_sen_rad), CFG.area)
    assert np.array_equal(sim.known, sens) and np.array_equal(sim.snapshot, sens)
    assert np.array_equal(
        sim.covered, disk_mask(start, z * math.tan(CFG.radio.beta_com_rad), CFG.area)
    )
    assert sim.target_user() == 0


@pytest.mark.parametrize("footprint", ["cone", "disk"])
def test_the_footprint_reading_sets_the_sensed_and_covered_radius(footprint):
    """``cone``: z tan(beta); ``disk``: z / cos(beta) (the paper's d read horizontally)."""
    cfg = NO_FADING.override({"radio.footprint": footprint})
    sim = _sim(_scene([[500, 500, 0]]), cfg)
    start, z = np.array(CFG.uav.start_m), CFG.uav.start_m[2]
    per_m = {"cone": math.tan, "disk": lambda b: 1.0 / math.cos(b)}[footprint]
    sens = disk_mask(start, z * per_m(CFG.radio.beta_sen_rad), CFG.area)
    com = disk_mask(start, z * per_m(CFG.radio.beta_com_rad), CFG.area)
    assert np.array_equal(sim.known, sens) and np.array_equal(sim.covered, com)
    cone = disk_mask(start, z * math.tan(CFG.radio.beta_sen_rad), CFG.area)
    assert (sens.sum() > cone.sum()) == (footprint == "disk")


def test_an_unknown_footprint_is_refused():
    from skytwin.config import ConfigError

    with pytest.raises(ConfigError, match="footprint = 'slant' is unknown; allowed: cone, disk"):
        CFG.override({"radio.footprint": "slant"})


def test_hovering_above_a_gu_serves_it_in_the_expected_slots():
    cfg = NO_FADING.override({"mission.data_mbit": 100.0})
    scene = _scene([[10.0, 10.0, 0.0]])  # right under the start (10, 10, 20)
    sim = _sim(scene, cfg)
    uav = np.array(CFG.uav.start_m)
    r_uk = float(uav_gu_rates_bps(uav, scene.users_m, np.array([True]), cfg.radio)[0])
    r_bu = float(bs_uav_rate_bps(uav, cfg.radio))
    per_slot = min(r_bu, r_uk) * cfg.slot.delta2_s
    expected_slots = math.ceil(100e6 / per_slot)
    assert expected_slots == 3  # 68 Mbit/s * 0.5 s a slot
    for t in range(1, expected_slots + 1):
        out = sim.step(HOVER)
        assert out.served_user == 0 and out.bits == pytest.approx(per_slot)
        assert out.rate_uk_bps == pytest.approx(r_uk)
        assert out.done == (t == expected_slots)
        assert out.completed_user == (0 if t == expected_slots else -1)
    assert sim.served.all() and sim.target_user() == -1
    assert sim.delivered_bit[0] == pytest.approx(expected_slots * per_slot)
    after = sim.step(HOVER)  # after done: nobody to serve
    assert after.served_user == -1 and after.bits == 0.0 and after.target_user == -1


def test_target_is_preferred_over_a_nearer_gu():
    users = [[12.0, 10.0, 0.0], [25.0, 10.0, 0.0]]  # both inside the 20 m cone at z = 20
    out = _sim(_scene(users), schedule=[1, 0]).step(HOVER)
    assert out.target_user == 1 and out.served_user == 1


def test_nearest_gu_is_served_when_the_target_is_out_of_the_cone():
    users = [[500.0, 500.0, 0.0], [22.0, 10.0, 0.0], [14.0, 14.0, 0.0]]
    out = _sim(_scene(users), schedule=[0, 1, 2]).step(HOVER)
    assert out.target_user == 0 and out.served_user == 2
    assert math.isclose(out.target_dist_before_m, math.dist(CFG.uav.start_m, users[0]))


def test_data_is_the_smaller_rate_times_delta2():
    cfg = NO_FADING.override({"radio.p_bs_dbm": -10.0})  # a weak BS: R_bu binds
    scene = _scene([[10.0, 10.0, 0.0]])
    out = _sim(scene, cfg).step(HOVER)
    uav = np.array(CFG.uav.start_m)
    r_bu = float(bs_uav_rate_bps(uav, cfg.radio))
    r_uk = float(uav_gu_rates_bps(uav, scene.users_m, np.array([True]), cfg.radio)[0])
    assert r_bu < r_uk and out.rate_uk_bps == pytest.approx(r_uk)
    assert out.bits == pytest.approx(r_bu * cfg.slot.delta2_s)


def test_a_building_between_uav_and_gu_makes_the_link_nlos():
    users = [[60.0, 10.0, 0.0]]
    wall = ((40.0, 0.0, 0.0), (45.0, 20.0, 50.0))
    blocked, clear = _sim(_scene(users, [wall])), _sim(_scene(users))
    out, ref = blocked.step(UP), clear.step(UP)  # to z = 68: the GU is in the cone
    assert not out.averted and not out.crash and out.position_m[2] == pytest.approx(68.0)
    uav, user = out.position_m, np.array(users)
    nlos = float(uav_gu_rates_bps(uav, user, np.array([False]), CFG.radio)[0])
    los = float(uav_gu_rates_bps(uav, user, np.array([True]), CFG.radio)[0])
    assert out.served_user == 0 and out.rate_uk_bps == pytest.approx(nlos)
    assert ref.served_user == 0 and ref.rate_uk_bps == pytest.approx(los)
    assert los > 20 * nlos


def test_unknown_building_crashes_in_twin_mode_but_not_in_strict():
    scene = _scene([[900, 900, 0]], boxes=[((40.0, 0.0, 0.0), (100.0, 50.0, 100.0))])
    crash = _sim(scene, mode="twin").step(EAST)
    assert crash.crash and not crash.averted and crash.moved_m == 0.0
    assert np.array_equal(crash.position_m, CFG.uav.start_m)
    assert np.allclose(crash.proposed_m, np.add(CFG.uav.start_m, [48.0, 0.0, 0.0]))
    strict = _sim(scene, mode="strict")
    out = strict.step(EAST)
    assert out.averted and not out.crash and strict.crashes_total == 0


def test_a_revealed_building_is_averted_in_twin_mode():
    scene = _scene([[900, 900, 0]], boxes=[((40.0, 0.0, 0.0), (100.0, 50.0, 100.0))])
    sim = _sim(scene, mode="twin")
    climb = sim.step(UP)  # 48 m up: z = 68, sensing radius 39 m
    assert not climb.averted and climb.position_m[2] == pytest.approx(68.0)
    assert climb.revealed_cells > 0 and sim.known_height_m[4, 1] == 100.0
    out = sim.step(EAST)
    assert out.averted and not out.crash and sim.averted_total == 1 and sim.crashes_total == 0


def test_leaving_the_altitude_band_is_averted():
    sim = _sim(_scene([[900, 900, 0]]))
    out = sim.step(np.array([0.0, 1.0, 0.0]))  # 24 m down from z = 20
    assert out.averted and out.moved_m == 0.0 and sim.t == 1


def test_same_seed_same_scene_and_same_outcomes():
    a, b = scene_from_seed(CFG, 11), scene_from_seed(CFG, 11)
    for name in ("box_min_m", "box_max_m", "users_m"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    actions = np.random.default_rng(0).uniform(-1, 1, (400, 3))
    actions[:, 0] = np.where(np.arange(400) % 3 == 0, -1.0, actions[:, 0])  # some hovers
    runs = []
    for scene in (a, b):
        sim = Simulator(CFG, scene, list(range(scene.n_users)), "twin", np.random.default_rng(5))
        runs.append((sim, [sim.step(x) for x in actions]))
    (sa, oa), (sb, ob) = runs
    for x, y in zip(oa, ob, strict=True):
        for f in dataclasses.fields(SlotOutcome):
            u, v = getattr(x, f.name), getattr(y, f.name)
            assert np.array_equal(u, v, equal_nan=True), f.name
    for name in ("known", "known_height_m", "snapshot", "covered", "delivered_bit", "served"):
        assert np.array_equal(getattr(sa, name), getattr(sb, name)), name


def _walk(mode: str, seed: int, slots: int, flat: bool = False):
    """A random walk in a 14-building city; ``flat`` keeps it near its altitude."""
    cfg = CFG.override({"city.n_buildings": 14})
    scene = scene_from_seed(cfg, seed)
    sim = Simulator(cfg, scene, list(range(scene.n_users)), mode, np.random.default_rng(seed))
    actions = np.random.default_rng(100 + seed).uniform(-1, 1, (slots, 3))
    if flat:
        actions[:, 1] *= 0.3  # psi_ver near pi/2: low, fast, mostly horizontal flight
    return sim, [sim.step(x) for x in actions]


def test_strict_mode_never_crashes_over_10000_random_moves():
    executed = twin_crashes = 0
    for seed in range(4):
        sim, outs = _walk("strict", seed, 2500, flat=True)
        assert sim.crashes_total == 0 and not any(o.crash for o in outs)
        executed += sum(not o.averted for o in outs)
        twin_crashes += _walk("twin", seed, 2500, flat=True)[0].crashes_total
    assert executed > 1000  # it did fly
    assert twin_crashes > 0  # the same walks do crash with the twin shield


@pytest.mark.parametrize("mode", SHIELD_MODES)
def test_slot_bookkeeping_over_a_random_walk(mode):
    sim, outs = _walk(mode, 7, 600)
    boxes = (sim.scene.box_min_m, sim.scene.box_max_m)
    assert len(sim.trail_m) == sim.t + 1 == 601
    assert sim.path_length_m == pytest.approx(sum(o.moved_m for o in outs))
    assert sim.averted_total == sum(o.averted for o in outs)
    assert sim.crashes_total == sum(o.crash for o in outs)
    start_known = disk_mask(np.array(CFG.uav.start_m), 20 * math.tan(math.pi / 6), CFG.area).sum()
    assert sim.known.sum() == start_known + sum(o.revealed_cells for o in outs)
    assert np.array_equal(sim.known_height_m, np.where(sim.known, sim.true_height_m, 0.0))
    assert np.array_equal(sim.true_height_m, height_map_m(sim.scene, CFG.area))
    for before, o in zip(sim.trail_m[:-1], outs, strict=True):
        assert o.moved_m == pytest.approx(float(np.linalg.norm(o.position_m - before)))
        assert o.moved_m == 0.0 or np.allclose(o.position_m, o.proposed_m)
        if o.crash:  # stopped by a true building it did not know
            assert segments_hit_boxes(before, o.proposed_m, *boxes, CFG.uav.clearance_m).any()
        if o.target_user >= 0:
            user = sim.scene.users_m[o.target_user]
            assert o.target_dist_after_m == pytest.approx(
                float(np.linalg.norm(o.position_m - user))
            )
    believed = sim.state_height_m()
    if mode == "snapshot":
        assert np.array_equal(believed, np.where(sim.snapshot, sim.known_height_m, 0.0))
    else:
        assert believed is sim.known_height_m
