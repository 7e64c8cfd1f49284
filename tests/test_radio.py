import math

import numpy as np
import pytest

from skytwin.config import Config
from skytwin.radio.channel import (
    bs_uav_rate_bps,
    comm_range_m,
    effective_rate_bps,
    free_space_loss_db,
    in_comm_cone,
    large_scale_loss_db,
    rate_bps,
    slot_data_bit,
    uav_gu_rates_bps,
)
from skytwin.radio.fading import fading_power, k_factor_moments_db, rayleigh_power, rician_power

RADIO = Config().radio
N_DRAWS = 200_000


def _los_rate_mbps(distance_m: float, los: bool = True) -> float:
    uav = np.array([0.0, 0.0, distance_m])
    user = np.zeros((1, 3))
    return float(uav_gu_rates_bps(uav, user, np.array([los]), RADIO)[0]) / 1e6


def test_free_space_loss_at_100m_2ghz():
    assert abs(float(free_space_loss_db(100.0, 2e9)) - 78.46) < 0.01


def test_free_space_loss_grows_20db_per_decade_and_is_vectorised():
    d = np.array([10.0, 100.0, 1000.0])
    pl = free_space_loss_db(d, 2e9)
    assert pl.shape == (3,)
    assert np.allclose(np.diff(pl), 20.0)


def test_excess_loss_is_a_fixed_offset():
    d = np.array([50.0, 50.0])
    lsf = large_scale_loss_db(d, np.array([True, False]), RADIO)
    pl = float(free_space_loss_db(50.0, RADIO.carrier_hz))
    assert lsf[0] == pytest.approx(pl + 0.1) and lsf[1] == pytest.approx(pl + 21.0)


def test_no_fading_los_rate_at_100m_is_24_3_mbps():
    assert abs(_los_rate_mbps(100.0) - 24.3) < 0.1


def test_design_orientation_rates():
    assert _los_rate_mbps(20.0) == pytest.approx(68.0, abs=0.5)
    assert _los_rate_mbps(141.0) == pytest.approx(17.0, abs=0.5)
    assert _los_rate_mbps(100.0, los=False) == pytest.approx(0.5, abs=0.05)


def test_rate_closed_form_and_fading_scales_snr():
    loss_db = 80.0
    snr = 10 ** ((RADIO.p_uav_dbm - loss_db - RADIO.noise_dbm) / 10)
    assert float(rate_bps(RADIO.p_uav_dbm, loss_db, 1.0, RADIO)) == pytest.approx(
        RADIO.bandwidth_hz * math.log2(1 + snr)
    )
    assert float(rate_bps(RADIO.p_uav_dbm, loss_db, 2.0, RADIO)) == pytest.approx(
        RADIO.bandwidth_hz * math.log2(1 + 2 * snr)
    )
    assert float(rate_bps(RADIO.p_uav_dbm, loss_db, 0.0, RADIO)) == 0.0


def test_bs_uav_rate_uses_bs_power_and_distance():
    uav = np.array(RADIO.bs_m) + np.array([300.0, 400.0, 0.0])  # 500 m from the BS
    loss = float(free_space_loss_db(500.0, RADIO.carrier_hz)) + RADIO.gamma_los_db
    expected = float(rate_bps(RADIO.p_bs_dbm, loss, 1.0, RADIO))
    assert float(bs_uav_rate_bps(uav, RADIO)) == pytest.approx(expected)
    assert expected > _los_rate_mbps(500.0) * 1e6  # 40 dBm beats 10 dBm


def test_vectorised_rates_equal_one_by_one():
    rng = np.random.default_rng(0)
    uav = np.array([400.0, 500.0, 90.0])
    users = np.column_stack([rng.uniform(0, 1000, (7, 2)), np.zeros(7)])
    los = rng.random(7) < 0.5
    power = rng.exponential(size=7)
    many = uav_gu_rates_bps(uav, users, los, RADIO, power)
    for k in range(7):
        one = uav_gu_rates_bps(uav, users[k : k + 1], los[k : k + 1], RADIO, power[k])
        assert many[k] == pytest.approx(float(one[0]))


def test_comm_cone_boundary():
    beta = RADIO.beta_com_rad
    z = 80.0
    radius = z * math.tan(beta)  # horizontal edge of the cone: 3-D distance z / cos(beta)
    uav = np.array([500.0, 500.0, z])
    users = np.array([[500.0 + radius - 0.01, 500.0, 0.0], [500.0 + radius + 0.01, 500.0, 0.0]])
    assert in_comm_cone(uav, users, beta).tolist() == [True, False]
    assert float(comm_range_m(z, beta)) == pytest.approx(z / math.cos(beta))


def test_effective_rate_and_slot_data():
    assert effective_rate_bps(3e6, 5e6) == 3e6 and effective_rate_bps(7e6, 5e6) == 5e6
    assert float(slot_data_bit(24e6, 0.5)) == 12e6
    with pytest.raises(ValueError, match="delta2_s"):
        slot_data_bit(1e6, 0.0)


def test_rician_mean_power_and_k_factor():
    power = rician_power(np.random.default_rng(1), 15.0, N_DRAWS)
    assert power.shape == (N_DRAWS,) and power.min() >= 0
    assert abs(power.mean() - 1.0) < 0.01
    assert abs(k_factor_moments_db(power) - 15.0) < 0.5


def test_rayleigh_mean_power_and_k_factor_zero():
    power = rayleigh_power(np.random.default_rng(2), N_DRAWS)
    assert abs(power.mean() - 1.0) < 0.01
    # exponential: E|h|^4 = 2 (E|h|^2)^2, i.e. no LoS component
    assert np.mean(power**2) / np.mean(power) ** 2 == pytest.approx(2.0, abs=0.05)


def test_fading_power_mixes_los_and_nlos_and_can_be_off():
    los = np.arange(N_DRAWS) % 2 == 0
    power = fading_power(np.random.default_rng(3), los, RADIO)
    assert abs(power[los].mean() - 1) < 0.01 and abs(power[~los].mean() - 1) < 0.01
    assert abs(k_factor_moments_db(power[los]) - RADIO.rician_k_db) < 0.5
    # Rayleigh spreads far more than Rician K = 15 dB
    assert power[~los].std() > 3 * power[los].std()
    off = Config().override({"radio.fading": False}).radio
    rng = np.random.default_rng(4)
    state = rng.bit_generator.state
    assert np.array_equal(fading_power(rng, los[:5], off), np.ones(5))
    assert rng.bit_generator.state == state  # no draw without fading


def test_fading_is_reproducible_from_the_rng():
    a = fading_power(np.random.default_rng(5), np.array([True, False, True]), RADIO)
    b = fading_power(np.random.default_rng(5), np.array([True, False, True]), RADIO)
    c = fading_power(np.random.default_rng(6), np.array([True, False, True]), RADIO)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
