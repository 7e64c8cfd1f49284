"""The noisy ISAC sensor and the occupancy twin (skytwin.twin.occupancy, issue 23)."""

import math

import numpy as np
import pytest
from scipy.stats import binomtest

from skytwin.config import Config, ConfigError, SensingConfig
from skytwin.twin.footprint import grid_of
from skytwin.twin.occupancy import OccupancyTwin, detect, log_odds_steps, logit
from skytwin.twin.twinmap import TwinMap
from skytwin.world.city import height_map_m, scene_from_seed

PERFECT = {
    "sensing.model": "isac",
    "sensing.detection_probability": 1.0,
    "sensing.false_alarm_probability": 0.0,
    "sensing.height_error_m": 0.0,
    "sensing.position_error_m": 0.0,
}


def _pair(overrides, seed=0):
    cfg = Config().override(overrides)
    grid = grid_of(cfg.area)
    truth = height_map_m(scene_from_seed(cfg, 10**6 + seed), cfg.area)
    rng = np.random.default_rng(seed)
    occ = OccupancyTwin(grid, truth, cfg.sensing, cfg.area.height_m, rng)
    return cfg, grid, truth, TwinMap(grid, truth), occ


def test_a_perfect_sensor_builds_exactly_todays_twin():
    _, _, _, perfect, occ = _pair(PERFECT)
    path = [(80.0 + 37.0 * k, 60.0 + 29.0 * k, 30.0 + 4.0 * k) for k in range(25)]
    for x, y, z in path:
        occ.uav_m = (x, y, z)
        radius = z * math.tan(math.radians(45))
        assert occ.sense(x, y, radius) == perfect.sense(x, y, radius)
        assert np.array_equal(occ.known, perfect.known)
        assert np.array_equal(occ.known_height_m, perfect.known_height_m)
        assert np.array_equal(occ.snapshot, perfect.snapshot)
        assert np.array_equal(occ.snapshot_height_m(), perfect.snapshot_height_m())


def test_a_perfect_sensor_flies_every_mission_as_the_perfect_twin():
    from skytwin.agents.policies import load_policy
    from skytwin.env.factory import make_env
    from skytwin.methods import get_method, with_shield
    from skytwin.rollout import SENSING_KEYS, fly

    cases = (("scripted-ego-safe", "twin"), ("scripted-ego-safe", "strict"), ("planner-free", None))
    for name, shield in cases:
        runs = []
        for overrides in ({"slot.max_slots": 150}, {**PERFECT, "slot.max_slots": 150}):
            cfg = Config().override(overrides)
            m = with_shield(get_method(name), shield)
            env = make_env(m, cfg)
            runs.append(fly(env, load_policy(m, cfg), scene_from_seed(cfg, 10**6 + 3), seed=3))
        noisy = {k: runs[1].pop(k) for k in SENSING_KEYS}
        assert runs[0] == runs[1], (name, shield)
        assert noisy == {"spurious_vetoes": 0, "map_precision": 1.0, "map_recall": 1.0}


def test_log_odds_update_against_the_closed_form():
    p_d, p_fa = 0.9, 0.05
    hit, miss = log_odds_steps(p_d, p_fa)
    assert hit == pytest.approx(math.log(p_d / p_fa))
    assert miss == pytest.approx(math.log((1 - p_d) / (1 - p_fa)))
    overrides = {
        "sensing.model": "isac",
        "sensing.detection_probability": p_d,
        "sensing.false_alarm_probability": p_fa,
        "sensing.position_error_m": 0.0,
        "sensing.clamp_min_probability": 1e-9,
        "sensing.free_probability": 0.05,
        "sensing.clamp_max_probability": 1 - 1e-9,
    }
    cfg, grid, truth, _, occ = _pair(overrides, seed=1)
    hits = np.zeros(truth.shape, dtype=int)
    looks = np.zeros(truth.shape, dtype=int)
    for k in range(6):  # 6 misses (-13.5) stay inside the clamps (+-20.7)
        x, y, z = 300.0 + 3.0 * k, 420.0, 90.0
        occ.uav_m = (x, y, z)
        before = occ.hits.copy()
        occ.sense(x, y, 120.0)
        looked = occ.snapshot
        looks += looked
        hits += occ.hits - before
    # the closed form: prior 0 plus hits * l_hit + misses * l_miss, far from the clamps
    expected = hits * hit + (looks - hits) * miss
    assert np.allclose(occ.log_odds, expected)
    # and the posterior it stands for is Bayes' rule on the looks
    p = 1 / (1 + np.exp(-expected))
    bayes = p_d**hits * (1 - p_d) ** (looks - hits)
    bayes = bayes / (bayes + p_fa**hits * (1 - p_fa) ** (looks - hits))
    assert np.allclose(p, bayes)


def _brute_force_occupied(occ, threshold):
    """Neighbour support cell by cell, with explicit loops over the 8 neighbours."""
    m, n = occ.log_odds.shape
    out = np.zeros((m, n), dtype=bool)
    for i in range(m):
        for j in range(n):
            if occ.log_odds[i, j] <= threshold:
                continue
            supported = any(
                occ.log_odds[a, b] > threshold and occ.hits[a, b] >= 2
                for a in range(max(i - 1, 0), min(i + 2, m))
                for b in range(max(j - 1, 0), min(j + 2, n))
                if (a, b) != (i, j)
            )
            out[i, j] = occ.looks[i, j] < 2 or occ.hits[i, j] >= 3 or supported
    return out


@pytest.mark.parametrize("support", [True, False])
def test_neighbour_support_against_brute_force(support):
    overrides = {"sensing.model": "isac", "sensing.neighbour_support": support}
    _, _, truth, _, occ = _pair(overrides, seed=4)
    rng = np.random.default_rng(7)
    shape = (14, 11)
    occ.log_odds = rng.choice([-2.6, 0.84, 3.4, 4.3, 6.9], size=shape)
    occ.hits = rng.integers(0, 4, size=shape)
    occ.looks = occ.hits + rng.integers(0, 3, size=shape)
    expected = _brute_force_occupied(occ, 0.0) if support else occ.log_odds > 0.0
    assert np.array_equal(occ.occupied(), expected)
    assert 0 < np.count_nonzero(expected) < np.count_nonzero(occ.log_odds > 0.0) or not support


def test_neighbour_support_drops_a_lone_false_alarm_and_keeps_a_building_edge():
    _, _, _, _, occ = _pair({"sensing.model": "isac"}, seed=5)
    occ.log_odds = np.zeros((8, 8))
    occ.hits = np.zeros((8, 8), dtype=int)
    occ.looks = np.full((8, 8), 2)
    occ.log_odds[1, 1], occ.hits[1, 1] = 0.84, 1  # two looks, one detection, alone
    occ.log_odds[5, 5], occ.hits[5, 5] = 0.84, 1  # the same, beside a confirmed cell
    occ.log_odds[5, 6], occ.hits[5, 6], occ.looks[5, 6] = 6.9, 3, 3  # held alone
    occ.log_odds[2, 6], occ.hits[2, 6], occ.looks[2, 6] = 3.4, 1, 1  # one look: kept
    held = occ.occupied()
    assert not held[1, 1] and held[5, 5] and held[5, 6] and held[2, 6]


def test_clamping_keeps_the_log_odds_inside_its_bounds():
    overrides = {"sensing.model": "isac", "sensing.clamp_max_probability": 0.98}
    _, _, _, _, occ = _pair(overrides, seed=2)
    for _ in range(30):
        occ.uav_m = (500.0, 500.0, 100.0)
        occ.sense(500.0, 500.0, 150.0)
    assert occ.log_odds.max() <= logit(0.98) + 1e-12
    assert occ.log_odds.min() >= logit(0.01) - 1e-12


@pytest.mark.parametrize("p_d, p_fa", [(0.95, 0.03), (0.8, 0.1)])
def test_detection_and_false_alarm_rates_within_their_binomial_intervals(p_d, p_fa):
    sensing = SensingConfig(
        model="isac", detection_probability=p_d, false_alarm_probability=p_fa, position_error_m=3.0
    )
    rng = np.random.default_rng(7)
    n = 20_000
    true_h = np.where(np.arange(n) % 2 == 0, 60.0, 0.0)
    centres = rng.uniform(0, 1000, (n, 2))
    detected, xy, heights = detect(true_h, centres, (500.0, 500.0, 100.0), sensing, 150.0, rng)
    occupied = true_h > 0
    for mask, p in ((occupied, p_d), (~occupied, p_fa)):
        k, trials = int(detected[mask].sum()), int(mask.sum())
        lo, hi = binomtest(k, trials, p).proportion_ci(0.999)
        assert lo <= p <= hi, (k, trials, p)
    # a true detection's height errs by N(0, 2 m): its sample deviation within 5 %
    true_heights = heights[occupied[detected]]
    assert np.std(true_heights - 60.0) == pytest.approx(2.0, rel=0.05)
    # a position errs by N(0, 3 m) per axis
    moved = xy - centres[detected]
    assert np.std(moved) == pytest.approx(3.0, rel=0.05)
    assert (heights > 0).all() and (heights <= 150.0).all()


def test_errors_grow_with_range_when_asked():
    sensing = SensingConfig(model="isac", error_growth_per_100m=1.0, position_error_m=1.0)
    rng = np.random.default_rng(3)
    n = 20_000
    true_h = np.full(n, 50.0)
    near = np.full((n, 2), 500.0)
    far = np.tile([800.0, 500.0], (n, 1))  # 300 m out, 100 m up: slant range 316 m
    seen_near, xy_near, _ = detect(true_h, near, (500.0, 500.0, 100.0), sensing, 150.0, rng)
    seen_far, xy_far, _ = detect(true_h, far, (500.0, 500.0, 100.0), sensing, 150.0, rng)
    assert np.std(xy_near - near[seen_near]) == pytest.approx(2.0, rel=0.05)
    assert np.std(xy_far - far[seen_far]) == pytest.approx(1 + math.hypot(300, 100) / 100, rel=0.05)


def test_snapshot_reads_only_the_current_detections():
    overrides = {"sensing.model": "isac", "sensing.false_alarm_probability": 0.0}
    _, _, truth, _, occ = _pair(overrides, seed=4)
    occ.uav_m = (500.0, 500.0, 100.0)
    occ.sense(500.0, 500.0, 200.0)
    snap = occ.snapshot_height_m()
    assert np.array_equal(snap > 0, occ.snapshot & (occ.detected_height_m > 0))
    occ.uav_m = (100.0, 100.0, 100.0)
    occ.sense(100.0, 100.0, 50.0)
    far = ~occ.snapshot
    assert not (occ.snapshot_height_m()[far] > 0).any()
    assert (occ.known_height_m[far] > 0).any()  # the twin remembers what the snapshot forgot
    assert truth.shape == occ.known.shape


@pytest.mark.parametrize(
    "overrides, text",
    [
        ({"sensing.model": "radar"}, "sensing.model = 'radar' is unknown"),
        ({"sensing.false_alarm_probability": 0.99}, "must be below"),
        ({"sensing.occupied_probability": 0.05}, "need free_probability < occupied_probability"),
        ({"sensing.detection_probability": 0.0}, "out of range"),
    ],
)
def test_bad_sensing_values_name_what_is_allowed(overrides, text):
    with pytest.raises(ConfigError, match=text):
        Config().override(overrides)


def test_the_default_model_is_none_and_changes_nothing():
    assert Config().sensing.model == "none"
    cfg, grid, truth, _, _ = _pair({})
    from skytwin.twin.occupancy import make_twin

    assert type(make_twin(cfg, grid, truth, np.random.default_rng(0))) is TwinMap


def test_the_noisy_twin_figure_flies_both_modes_at_every_point(tmp_path):
    from skytwin.experiments.common import Budget, read_csv
    from skytwin.experiments.figures import fig_noisy_twin as fig
    from skytwin.experiments.registry import make_figure

    cfg = Config().override({"mission.n_users": 2, "slot.max_slots": 60})
    budget = Budget(scenarios=1, methods=("scripted-ego-link",), workers=1)
    made = make_figure("noisy_twin", cfg, out=tmp_path, budget=budget)
    rows = read_csv(tmp_path / "fig_noisy_twin.csv")
    assert made["png"].exists()
    assert len(rows) == len(fig.DETECTION) * len(fig.FALSE_ALARM) * 2
    assert {r["mode"] for r in rows} == {"twin", "snapshot"}
    for r in rows:
        assert 0.0 <= float(r["crash_free_rate"]) <= 1.0
        assert 0.0 <= float(r["map_precision_mean"]) <= 1.0
    slots = read_csv(tmp_path / "fig_noisy_twin_slots.csv")
    assert [int(r["slot"]) for r in slots] == list(range(len(slots)))  # one city, slot 0..T
