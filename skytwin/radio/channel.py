"""Link budget of the relay (paper section II-C): path loss, rates, cone, data per slot.

Every function is vectorised: distances, LoS flags and fading powers may be scalars or
arrays of any (broadcastable) shape, e.g. (K,) for K UAV-GU links at once.

Model (docs/design.md section 1):
    PL [dB] = 20 log10(d) + 20 log10(f_c) + 20 log10(4 pi / c), c = 299 792 458 m/s;
    LSF [dB] = PL + gamma_LoS (LoS) or PL + gamma_NLoS (NLoS), a fixed excess loss;
    R [bit/s] = B log2(1 + p |h|^2 / N_0), |h|^2 = 10^(-LSF/10) * fading power;
    R_eff = min(R_bu, R_uk); data per slot M = R_eff * delta_2.
The BS-UAV link is always LoS (paper's assumption). A link exists only inside the
communication cone: 3-D distance <= z / cos(beta_com). With ``radio.model`` a 3GPP
aerial model (``skytwin.radio.aerial``) its median path loss at the UAV's height replaces
the free space and the gammas; with ``radio.los = "probability"`` the simulator draws
each link's LoS from that model's LoS probability. With ``radio.model = "raytraced"``
the simulator reads each link's gain from the city's ray-traced radio maps
(``skytwin.radio.radiomap``).

Choice where the paper is silent: distances below 1 m are clamped to 1 m before the
logarithm, so a GU directly under a UAV at 0 m never yields an infinite rate.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import RadioConfig

SPEED_OF_LIGHT_MPS = 299_792_458.0
"""Speed of light c [m/s]."""

MIN_DISTANCE_M = 1.0
"""Distances are clamped to at least this before the path loss [m]."""


def dbm_to_w(power_dbm: float | np.ndarray) -> float | np.ndarray:
    """Convert a power in dBm to watts."""
    return 10.0 ** ((np.asarray(power_dbm, dtype=float) - 30.0) / 10.0)


def free_space_loss_db(distance_m: float | np.ndarray, carrier_hz: float) -> np.ndarray:
    """Free-space path loss PL [dB] (paper eq. 3 and 7).

    Args:
        distance_m: link distance(s) [m], any shape; clamped to >= 1 m.
        carrier_hz: carrier frequency f_c [Hz].

    Returns:
        Path loss [dB], same shape as ``distance_m``.
    """
    d = np.maximum(np.asarray(distance_m, dtype=float), MIN_DISTANCE_M)
    return 20.0 * np.log10(d) + 20.0 * math.log10(carrier_hz * 4.0 * math.pi / SPEED_OF_LIGHT_MPS)


def large_scale_loss_db(
    distance_m: float | np.ndarray,
    los: bool | np.ndarray,
    radio: RadioConfig,
    height_m: float | np.ndarray | None = None,
) -> np.ndarray:
    """Large-scale fading LSF [dB] of ``radio.model``.

    ``paper``: free-space loss plus gamma_LoS or gamma_NLoS. A 3GPP aerial model: its
    median path loss at the UAV's height (:func:`skytwin.radio.aerial.path_loss_db`).
    ``raytraced`` has no formula: the simulator reads the city's radio maps
    (:mod:`skytwin.radio.radiomap`); what plans ahead (the planners' service points)
    assumes the paper's formula in its place.

    Args:
        distance_m: 3-D link distance(s) [m]; clamped to >= 1 m.
        los: True for LoS, False for NLoS; broadcast against ``distance_m``.
        radio: the link budget.
        height_m: the UAV's height(s) [m]; needed by the 3GPP models only.

    Returns:
        LSF [dB], the broadcast shape of ``distance_m``, ``los`` (and ``height_m``).
    """
    if radio.model not in ("paper", "raytraced"):
        if height_m is None:
            raise ValueError(f"radio.model = {radio.model!r} needs the UAV's height_m")
        from skytwin.radio.aerial import path_loss_db

        d = np.maximum(np.asarray(distance_m, dtype=float), MIN_DISTANCE_M)
        return path_loss_db(radio.model, d, height_m, los, radio.carrier_hz)
    excess_db = np.where(los, radio.gamma_los_db, radio.gamma_nlos_db)
    return free_space_loss_db(distance_m, radio.carrier_hz) + excess_db


def rate_bps(
    tx_power_dbm: float | np.ndarray,
    loss_db: float | np.ndarray,
    fading_power: float | np.ndarray,
    radio: RadioConfig,
) -> np.ndarray:
    """Shannon rate R = B log2(1 + p |h|^2 / N0) [bit/s].

    Args:
        tx_power_dbm: transmit power(s) p [dBm], broadcastable.
        loss_db: large-scale loss LSF [dB], any shape.
        fading_power: small-scale fading power |SSF|^2 (1 for no fading), broadcastable.
        radio: bandwidth and noise power.

    Returns:
        Rate(s) [bit/s], the broadcast shape.
    """
    snr_db = tx_power_dbm - np.asarray(loss_db, dtype=float) - radio.noise_dbm
    snr = 10.0 ** (snr_db / 10.0) * np.asarray(fading_power, dtype=float)
    return radio.bandwidth_hz * np.log2(1.0 + snr)


def bs_uav_rate_bps(
    uav_m: np.ndarray, radio: RadioConfig, fading_power: float | np.ndarray = 1.0
) -> np.ndarray:
    """Rate R_bu of the BS-UAV link (always LoS, BS power p_b) [bit/s].

    Args:
        uav_m: (3,) or (..., 3) UAV position(s) [m].
        radio: the link budget (``bs_m`` is the BS antenna).
        fading_power: Rician fading power of the link, broadcastable to (...).
    """
    uav = np.asarray(uav_m, dtype=float)
    offset = uav - np.asarray(radio.bs_m, dtype=float)
    loss = large_scale_loss_db(np.linalg.norm(offset, axis=-1), True, radio, uav[..., 2])
    return rate_bps(radio.p_bs_dbm, loss, fading_power, radio)


def uav_gu_rates_bps(
    uav_m: np.ndarray,
    users_m: np.ndarray,
    los: np.ndarray,
    radio: RadioConfig,
    fading_power: float | np.ndarray = 1.0,
) -> np.ndarray:
    """Rates R_uk of K UAV-GU links (UAV power p_u) [bit/s].

    Args:
        uav_m: (3,) UAV position [m].
        users_m: (K, 3) GU positions [m].
        los: (K,) bool, True where the UAV-GU segment meets no building.
        radio: the link budget.
        fading_power: (K,) or scalar fading power (Rician where LoS, Rayleigh where NLoS).

    Returns:
        (K,) rates [bit/s]. The cone is not applied here: see ``in_comm_cone``.
    """
    uav = np.asarray(uav_m, dtype=float)
    dist = np.linalg.norm(np.asarray(users_m, dtype=float) - uav, axis=-1)
    loss = large_scale_loss_db(dist, los, radio, uav[..., 2])
    return rate_bps(radio.p_uav_dbm, loss, fading_power, radio)


def comm_range_m(altitude_m: float | np.ndarray, beta_com_rad: float) -> np.ndarray:
    """Communication range d_com = z / cos(beta_com) [m] (paper section II-B)."""
    return np.asarray(altitude_m, dtype=float) / math.cos(beta_com_rad)


def in_comm_cone(uav_m: np.ndarray, users_m: np.ndarray, beta_com_rad: float) -> np.ndarray:
    """Which GUs lie inside the communication cone: 3-D distance <= z / cos(beta_com).

    Args:
        uav_m: (3,) UAV position [m].
        users_m: (K, 3) GU positions [m] (z = 0).
        beta_com_rad: half-angle of the communication cone [rad].

    Returns:
        (K,) bool.
    """
    uav = np.asarray(uav_m, dtype=float)
    dist = np.linalg.norm(np.asarray(users_m, dtype=float) - uav, axis=-1)
    return dist <= comm_range_m(uav[2], beta_com_rad)


def effective_rate_bps(r_bu_bps: float | np.ndarray, r_uk_bps: float | np.ndarray) -> np.ndarray:
    """Effective relay rate R_eff = min(R_bu, R_uk) [bit/s] (paper eq. 10)."""
    return np.minimum(r_bu_bps, r_uk_bps)


def slot_data_bit(rate_bps_: float | np.ndarray, delta2_s: float) -> np.ndarray:
    """Data delivered in one UAV-GU sub-slot, M = R_eff * delta_2 [bit] (paper eq. 11)."""
    if not delta2_s > 0:
        raise ValueError(f"delta2_s = {delta2_s!r} must be > 0 seconds")
    return np.asarray(rate_bps_, dtype=float) * delta2_s
