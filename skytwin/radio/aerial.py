"""The 3GPP aerial-vehicle channels: path loss and LoS probability (TR 36.777, Annex B).

What: for the three scenarios of 3GPP TR 36.777 (Rel-15, "Enhanced LTE support for
aerial vehicles") the median path loss of a LoS and an NLoS link to an aerial UE at
height h_UT (Table B-2) and the probability that the link is LoS (Table B-1), numpy
only and vectorised. Why: a reviewer asks how a result moves under the standard aerial
channels; skytwin's own model (``paper``, :mod:`skytwin.radio.channel`) is free space
plus a fixed excess.

Path loss [dB], d in metres (3-D distance), f_c in GHz (Table B-2):

- UMa-AV LoS, 22.5 < h <= 300: 28.0 + 22 log10(d) + 20 log10(f_c);
- UMa-AV NLoS, 10 < h <= 100: -17.5 + (46 - 7 log10 h) log10(d) + 20 log10(40 pi f_c / 3);
- UMi-AV LoS, 22.5 < h <= 300: max(FSPL, 30.9 + (22.25 - 0.5 log10 h) log10(d) + 20 log10(f_c));
- UMi-AV NLoS, 22.5 < h <= 300: max(PL_LoS, 32.4 + (43.2 - 7.6 log10 h) log10(d) + 20 log10(f_c));
- RMa-AV LoS, 10 < h <= 300: max(23.9 - 1.8 log10 h, 20) log10(d) + 20 log10(40 pi f_c / 3);
- RMa-AV NLoS, 10 < h <= 300: max(PL_LoS, -12 + (35 - 5.3 log10 h) log10(d)
  + 20 log10(40 pi f_c / 3)).

FSPL = 20 log10(40 pi d f_c / 3), the free-space loss. LoS probability with d the 2-D
(horizontal) distance (Table B-1): above the terrestrial heights,
P = 1 for d <= d1, else d1 / d + exp(-d / p1) (1 - d1 / d), with

- UMa-AV, 22.5 < h <= 100: p1 = 4300 log10 h - 3800, d1 = max(460 log10 h - 700, 18);
  P = 1 for 100 < h <= 300;
- UMi-AV, 22.5 < h <= 300: p1 = 233.98 log10 h - 0.95, d1 = max(294.05 log10 h - 432.94, 18);
- RMa-AV, 10 < h <= 40: p1 = max(15021 log10 h - 16053, 1000),
  d1 = max(1350.8 log10 h - 1602, 18); P = 1 for 40 < h <= 300;

and at the terrestrial heights the report takes TR 38.901's Table 7.4.2-1: UMa
(h <= 22.5) 18 / d + exp(-d / 63) (1 - 18 / d) times 1 + C'(h) 5/4 (d / 100)^3
exp(-d / 150), C'(h) = 0 below 13 m and ((h - 13) / 10)^1.5 above; UMi (h <= 22.5)
18 / d + exp(-d / 36) (1 - 18 / d); both 1 for d <= 18 m; RMa (h <= 10)
exp(-(d - 10) / 1000), 1 for d <= 10 m.

What is left out, and our choices where the report is silent for a relay UAV:

- **Heights below a path-loss formula's range** take TR 38.901's terrestrial formulas in
  the report; those are not implemented here: such a height is evaluated at the lowest
  height of the range (``PATH_LOSS_HEIGHTS_M``), above it at the highest. The UAV's box
  (10 to 140 m by default) lies inside the RMa ranges; UMa and UMi below 22.5 m and UMa
  NLoS above 100 m are clamped.
- **Shadow fading** (log-normal, Table B-3) is not drawn: the path loss is the median; the
  small-scale fading stays the project's (Rician for LoS, Rayleigh for NLoS).
- **Both links** are read with the UAV as the aerial UE: the BS-UAV link as the report
  means it (the BS at ``radio.bs_m``; 25 m is UMa's BS height), and the UAV-GU link by
  reciprocity with the GU in the BS's place at ground level, which the report does not
  cover (its BSs stand at 10 to 35 m).
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.config import FORMULA_MODELS

MODELS = FORMULA_MODELS[1:]
"""The 3GPP aerial models (``radio.model`` values besides ``paper``)."""

PATH_LOSS_HEIGHTS_M = {
    "3gpp-uma-av": {"los": (22.5, 300.0), "nlos": (10.0, 100.0)},
    "3gpp-umi-av": {"los": (22.5, 300.0), "nlos": (22.5, 300.0)},
    "3gpp-rma-av": {"los": (10.0, 300.0), "nlos": (10.0, 300.0)},
}
"""Heights h_UT [m] where each path-loss formula holds (Table B-2); others are clamped."""

LOS_HEIGHTS_M = (1.5, 300.0)
"""Heights where the LoS probabilities hold (Table B-1 with 38.901's below); clamped."""


def _check(model: str) -> None:
    if model not in MODELS:
        raise ValueError(f"model {model!r} is not a 3GPP aerial model; allowed: {MODELS}")


def free_space_db(d3_m: np.ndarray, carrier_ghz: float) -> np.ndarray:
    """FSPL = 20 log10(40 pi d f_c / 3) [dB] (d in m, f_c in GHz)."""
    return 20.0 * np.log10(40.0 * math.pi * np.asarray(d3_m, float) * carrier_ghz / 3.0)


def path_loss_db(
    model: str,
    d3_m: float | np.ndarray,
    height_m: float | np.ndarray,
    los: bool | np.ndarray,
    carrier_hz: float,
) -> np.ndarray:
    """Median path loss [dB] of Table B-2 (module docstring); arrays broadcast.

    Args:
        model: one of :data:`MODELS`.
        d3_m: 3-D link distance(s) [m] (>= 1 m: the caller clamps).
        height_m: the aerial UE's height(s) h_UT [m], clamped into the formula's range.
        los: True for the LoS formula, False for NLoS.
        carrier_hz: carrier frequency [Hz].
    """
    _check(model)
    d = np.asarray(d3_m, dtype=float)
    fc = carrier_hz / 1e9
    ranges = PATH_LOSS_HEIGHTS_M[model]
    h_los = np.clip(np.asarray(height_m, float), *ranges["los"])
    h_nlos = np.clip(np.asarray(height_m, float), *ranges["nlos"])
    pl_los = _los_db(model, d, h_los, fc)
    pl_nlos = _nlos_fit_db(model, d, h_nlos, fc)
    if model != "3gpp-uma-av":  # UMi and RMa: NLoS never below LoS (Table B-2)
        pl_nlos = np.maximum(_los_db(model, d, h_nlos, fc), pl_nlos)
    return np.where(los, pl_los, pl_nlos)


def _los_db(model: str, d: np.ndarray, h: np.ndarray, fc: float) -> np.ndarray:
    """Table B-2's LoS path loss [dB] at distance ``d`` [m], height ``h`` [m], ``fc`` [GHz]."""
    lg = np.log10(d)
    if model == "3gpp-uma-av":
        return np.broadcast_to(28.0 + 22.0 * lg + 20.0 * math.log10(fc), np.broadcast(lg, h).shape)
    if model == "3gpp-umi-av":
        fit = 30.9 + (22.25 - 0.5 * np.log10(h)) * lg + 20.0 * math.log10(fc)
        return np.maximum(free_space_db(d, fc), fit)
    return np.maximum(23.9 - 1.8 * np.log10(h), 20.0) * lg + 20.0 * math.log10(
        40.0 * math.pi * fc / 3.0
    )


def _nlos_fit_db(model: str, d: np.ndarray, h: np.ndarray, fc: float) -> np.ndarray:
    """Table B-2's NLoS fit [dB] (before UMi's and RMa's max with the LoS loss)."""
    lg = np.log10(d)
    one_metre = 20.0 * math.log10(40.0 * math.pi * fc / 3.0)
    if model == "3gpp-uma-av":
        return -17.5 + (46.0 - 7.0 * np.log10(h)) * lg + one_metre
    if model == "3gpp-umi-av":
        return 32.4 + (43.2 - 7.6 * np.log10(h)) * lg + 20.0 * math.log10(fc)
    return -12.0 + (35.0 - 5.3 * np.log10(h)) * lg + one_metre


def _high(d2: np.ndarray, p1: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """d1 / d + exp(-d / p1) (1 - d1 / d), and 1 for d <= d1."""
    safe = np.maximum(d2, 1e-9)
    return np.where(d2 <= d1, 1.0, d1 / safe + np.exp(-safe / p1) * (1.0 - d1 / safe))


def _terrestrial(model: str, d2: np.ndarray, h: np.ndarray) -> np.ndarray:
    """TR 38.901 Table 7.4.2-1 (outdoor), the report's rule at the terrestrial heights."""
    safe = np.maximum(d2, 1e-9)
    if model == "3gpp-rma-av":
        return np.where(d2 <= 10.0, 1.0, np.exp(-(safe - 10.0) / 1000.0))
    decay = 63.0 if model == "3gpp-uma-av" else 36.0
    p = 18.0 / safe + np.exp(-safe / decay) * (1.0 - 18.0 / safe)
    if model == "3gpp-uma-av":
        c = np.where(h <= 13.0, 0.0, (np.maximum(h - 13.0, 0.0) / 10.0) ** 1.5)
        p = p * (1.0 + c * 1.25 * (safe / 100.0) ** 3 * np.exp(-safe / 150.0))
    return np.where(d2 <= 18.0, 1.0, p)


def los_probability(
    model: str, d2_m: float | np.ndarray, height_m: float | np.ndarray
) -> np.ndarray:
    """P(LoS) of Table B-1 (module docstring), in [0, 1]; arrays broadcast.

    Args:
        model: one of :data:`MODELS`.
        d2_m: 2-D (horizontal) distance(s) [m].
        height_m: the aerial UE's height(s) [m], clamped into ``LOS_HEIGHTS_M``.
    """
    _check(model)
    d2 = np.asarray(d2_m, dtype=float)
    h = np.clip(np.asarray(height_m, dtype=float), *LOS_HEIGHTS_M)
    # a branch's p1 can be <= 0 at heights it does not cover (UMa below 22.5 m): masked
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        terrestrial, top, high = _aerial_branch(model, d2, h)
        p = np.where(terrestrial, _terrestrial(model, d2, h), np.where(top, 1.0, high))
    return np.clip(p, 0.0, 1.0)


def _aerial_branch(model: str, d2: np.ndarray, h: np.ndarray) -> tuple:
    """(terrestrial heights, always-LoS heights, the aerial formula) of ``model``."""
    lg = np.log10(h)
    if model == "3gpp-uma-av":
        high = _high(d2, 4300.0 * lg - 3800.0, np.maximum(460.0 * lg - 700.0, 18.0))
        return h <= 22.5, h > 100.0, high
    if model == "3gpp-umi-av":
        high = _high(d2, 233.98 * lg - 0.95, np.maximum(294.05 * lg - 432.94, 18.0))
        return h <= 22.5, np.zeros_like(h, dtype=bool), high
    p1 = np.maximum(15021.0 * lg - 16053.0, 1000.0)
    high = _high(d2, p1, np.maximum(1350.8 * lg - 1602.0, 18.0))
    return h <= 10.0, h > 40.0, high
