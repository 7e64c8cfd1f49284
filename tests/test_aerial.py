"""The 3GPP TR 36.777 aerial channels (skytwin.radio.aerial) against the report's formulas
at stated points, and the simulator drawing LoS from their probabilities."""

import math

import numpy as np
import pytest

from skytwin.config import Config, ConfigError
from skytwin.radio.aerial import MODELS, free_space_db, los_probability, path_loss_db
from skytwin.radio.channel import large_scale_loss_db

GHZ2 = 2e9
ONE_METRE_2GHZ = 20 * math.log10(40 * math.pi * 2 / 3)  # 38.4624 dB


@pytest.mark.parametrize(
    ("model", "d2_m", "h_m", "expected"),
    [
        # UMa-AV, 22.5 < h <= 100: d1 = 460 log10 50 - 700 = 81.53, p1 = 3505.6
        ("3gpp-uma-av", 200.0, 50.0, 0.40763 + math.exp(-200 / 3505.571) * (1 - 0.40763)),
        ("3gpp-uma-av", 500.0, 50.0, 0.888748512),
        ("3gpp-uma-av", 60.0, 50.0, 1.0),  # d <= d1
        ("3gpp-uma-av", 2000.0, 150.0, 1.0),  # always LoS above 100 m
        # UMa at terrestrial heights (38.901): C'(h) = 0 below 13 m
        ("3gpp-uma-av", 100.0, 10.0, 0.18 + math.exp(-100 / 63) * 0.82),
        ("3gpp-uma-av", 100.0, 18.0,
         (0.18 + math.exp(-100 / 63) * 0.82) * (1 + 0.5**1.5 * 1.25 * math.exp(-100 / 150))),
        # UMi-AV: h = 300 m, d = 1 km: d1 = 295.5, p1 = 578.6
        ("3gpp-umi-av", 1000.0, 300.0, 0.42059),
        ("3gpp-umi-av", 100.0, 10.0, 0.18 + math.exp(-100 / 36) * 0.82),
        # RMa-AV: terrestrial below 10 m, the aerial rule to 40 m, LoS above
        ("3gpp-rma-av", 500.0, 5.0, math.exp(-490 / 1000)),
        # h = 30 m: d1 = 1350.8 log10 30 - 1602 = 393.3, p1 = 15021 log10 30 - 16053 = 6134.8
        ("3gpp-rma-av", 5000.0, 30.0, 0.078659 + math.exp(-5000 / 6134.84) * (1 - 0.078659)),
        ("3gpp-rma-av", 5000.0, 60.0, 1.0),
    ],
)  # fmt: skip
def test_los_probability_is_the_reports_at_stated_points(model, d2_m, h_m, expected):
    assert float(los_probability(model, d2_m, h_m)) == pytest.approx(expected, abs=2e-5)


@pytest.mark.parametrize("model", MODELS)
def test_los_probability_is_a_probability_falling_with_distance(model):
    d = np.linspace(0.0, 4000.0, 401)
    for h in (1.5, 5.0, 12.0, 20.0, 30.0, 60.0, 120.0, 299.0):
        p = los_probability(model, d, h)
        assert np.all((p >= 0) & (p <= 1)), (model, h)
        assert np.all(np.diff(p) <= 1e-12), (model, h)
        assert p[0] == 1.0


@pytest.mark.parametrize(
    ("model", "los", "expected"),
    [
        ("3gpp-uma-av", True, 28.0 + 66.0 + 20 * math.log10(2)),  # 100.02 dB
        ("3gpp-uma-av", False, -17.5 + (46 - 14) * 3 + ONE_METRE_2GHZ),  # 116.96 dB
        ("3gpp-umi-av", True, 30.9 + (22.25 - 1.0) * 3 + 20 * math.log10(2)),
        ("3gpp-umi-av", False, 32.4 + (43.2 - 15.2) * 3 + 20 * math.log10(2)),
        ("3gpp-rma-av", True, 20.3 * 3 + ONE_METRE_2GHZ),  # max(23.9 - 3.6, 20) = 20.3
        ("3gpp-rma-av", False, -12 + (35 - 10.6) * 3 + ONE_METRE_2GHZ),  # above its LoS
    ],
)
def test_path_loss_is_table_b2_at_1_km_and_100_m(model, los, expected):
    assert float(path_loss_db(model, 1000.0, 100.0, los, GHZ2)) == pytest.approx(expected, abs=1e-9)


def test_umi_los_never_beats_free_space_and_nlos_never_beats_los():
    d = np.geomspace(23.0, 4000.0, 60)
    for model in MODELS:
        for h in (23.0, 50.0, 140.0):
            los = path_loss_db(model, d, h, True, GHZ2)
            nlos = path_loss_db(model, d, h, False, GHZ2)
            assert np.all(nlos >= los - 1e-9), (model, h)
    umi = path_loss_db("3gpp-umi-av", d, 100.0, True, GHZ2)
    assert np.all(umi >= free_space_db(d, 2.0) - 1e-9)
    assert float(path_loss_db("3gpp-umi-av", 10.0, 100.0, True, GHZ2)) == pytest.approx(
        float(free_space_db(10.0, 2.0))
    )  # where the fit falls below free space, free space holds


def test_heights_outside_a_formula_are_clamped_into_it():
    at = lambda h: float(path_loss_db("3gpp-uma-av", 800.0, h, False, GHZ2))  # noqa: E731
    assert at(300.0) == at(100.0)  # NLoS holds to 100 m
    assert at(5.0) == at(10.0)
    assert at(50.0) != at(100.0)


def test_the_paper_model_ignores_the_height_and_3gpp_needs_it():
    radio = Config().radio
    d = np.array([30.0, 300.0])
    assert np.array_equal(
        large_scale_loss_db(d, True, radio), large_scale_loss_db(d, True, radio, 120.0)
    )
    uma = Config().override({"radio.model": "3gpp-uma-av"}).radio
    with pytest.raises(ValueError, match="needs the UAV's height_m"):
        large_scale_loss_db(d, True, uma)
    got = large_scale_loss_db(d, np.array([True, False]), uma, 50.0)
    want = [path_loss_db("3gpp-uma-av", 30.0, 50.0, True, 2e9),
            path_loss_db("3gpp-uma-av", 300.0, 50.0, False, 2e9)]  # fmt: skip
    assert np.allclose(got, want)


def test_probability_los_needs_a_3gpp_model():
    with pytest.raises(ConfigError, match="needs a 3GPP model"):
        Config().override({"radio.los": "probability"})
    with pytest.raises(ConfigError, match="radio.los = 'sometimes' is unknown"):
        Config().override({"radio.los": "sometimes"})


def _simulator(cfg, seed=0):
    from skytwin.simulator import Simulator
    from skytwin.world.city import scene_from_seed

    scene = scene_from_seed(cfg, 10**6)
    rng = np.random.default_rng(seed)
    return Simulator(cfg, scene, list(range(scene.n_users)), "twin", rng)


def test_drawn_los_follows_the_models_probability():
    """10 000 draws per link at one position: each LoS share within 4 sigma of P(LoS)."""
    cfg = Config().override({"radio.model": "3gpp-umi-av", "radio.los": "probability"})
    sim = _simulator(cfg)
    pos, user = (400.0, 300.0, 40.0), tuple(sim.scene.users_m[0])
    draws = np.array([sim._link_los(pos, user) for _ in range(10_000)])
    d2 = [math.dist(pos[:2], cfg.radio.bs_m[:2]), math.dist(pos[:2], user[:2])]
    p = los_probability("3gpp-umi-av", np.array(d2), 40.0)
    assert p.min() > 0.05 and p.max() < 0.95  # both links uncertain here
    sigma = np.sqrt(p * (1 - p) / len(draws))
    assert np.all(np.abs(draws.mean(axis=0) - p) < 4 * sigma)


def test_drawn_los_leaves_the_fading_stream_and_repeats_with_the_seed():
    from skytwin.evaluate import evaluate
    from skytwin.jobs.options import config_from  # noqa: F401 (the CLI's path, imported)

    cfg = Config().override({"radio.model": "3gpp-uma-av", "radio.los": "probability"})
    one = evaluate("scripted-ego-glide-safe", cfg, range(2), workers=1)
    two = evaluate("scripted-ego-glide-safe", cfg, range(2), workers=1)
    assert one["scenarios"] == two["scenarios"]
    sim = _simulator(cfg)
    plain = _simulator(cfg.override({"radio.los": "geometry"}))
    assert sim._rng.random() == plain._rng.random()  # the LoS draws have their own stream
