"""Reward terms on hand-made slot outcomes: each term's closed form and the shaping g."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.env.reward import TERM_NAMES, distance_term, reward_terms, shaped

CFG = Config()
RC = CFG.reward


def _outcome(**kw):
    base = dict(
        t=7,
        speed_mps=40.0,
        averted=False,
        crash=False,
        target_user=2,
        target_dist_before_m=300.0,
        target_dist_after_m=300.0,
        served_user=-1,
        rate_uk_bps=0.0,
        completed_user=-1,
        covered_cells=5,
        done=False,
    )
    base.update(kw)
    return SimpleNamespace(**base)


def test_g_matches_the_paper_formula_and_never_overflows():
    for x in np.linspace(-30, 30, 61):
        assert shaped(x) == pytest.approx(2.0 / (1.0 + math.exp(-x)) - 1.0, abs=1e-12)
    assert shaped(1e308) == 1.0 and shaped(-1e308) == -1.0 and shaped(0.0) == 0.0


def test_a_move_closing_more_than_jdr_gives_w51_delta():
    terms = reward_terms(_outcome(target_dist_before_m=300.0, target_dist_after_m=252.0), CFG)
    assert terms["r5"] == pytest.approx(RC.w51 * 48.0)


@pytest.mark.parametrize(
    ("delta", "expected"),
    [(48.0, 3.0 * 48.0), (20.0, 20.0), (5.0, 5.0), (0.0, 0.0), (-20.0, 20.0), (-20.5, -61.5)],
)
def test_distance_bands(delta, expected):
    assert distance_term(delta, RC) == pytest.approx(expected)


def test_no_target_gives_no_distance_term():
    terms = reward_terms(_outcome(target_dist_before_m=math.nan, target_dist_after_m=math.nan), CFG)
    assert terms["r5"] == 0.0


def test_collision_speed_time_service_exploration_terms():
    t = reward_terms(_outcome(averted=True, speed_mps=23.9, covered_cells=0), CFG)
    assert (t["r1"], t["r2"], t["r3"], t["r4"], t["r6"]) == (-100.0, -3.0, -0.07, 0.0, -0.5)
    t = reward_terms(_outcome(crash=True, speed_mps=24.0, served_user=3, rate_uk_bps=17e6), CFG)
    assert t["r1"] == -100.0 and t["r2"] == 0.0
    assert t["r4"] == pytest.approx(2.0 * 17.0 + 1.0) and t["r6"] == pytest.approx(2.5)


def test_shaped_and_total_sum_the_terms():
    t = reward_terms(_outcome(target_dist_after_m=290.0, covered_cells=2), CFG)
    r_s = sum(t[f"r{i}"] for i in range(1, 7))
    assert r_s == pytest.approx(-0.07 + 10.0 + 1.0)
    assert t["shaped"] == pytest.approx(shaped(r_s)) and t["total"] == t["shaped"]
    assert set(t) == set(TERM_NAMES) and t["r7"] == 0.0


def test_the_completing_slot_adds_w7_minus_tf():
    t = reward_terms(_outcome(t=123, done=True, completed_user=4, served_user=4), CFG)
    assert t["r7"] == pytest.approx(RC.w7 - 123)
    assert t["total"] == pytest.approx(t["shaped"] + 500.0 - 123.0)
