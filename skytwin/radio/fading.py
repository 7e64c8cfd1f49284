"""Small-scale fading power |h|^2 with unit mean, drawn from a passed-in rng.

LoS links fade Rician with K-factor K (15 dB by default), NLoS links Rayleigh:
    h = sqrt(K / (K + 1)) + sqrt(1 / (K + 1)) * g,  g ~ CN(0, 1)   (Rician)
    h = g                                                          (Rayleigh)
so E|h|^2 = 1 in both cases. One standard-normal draw of shape (2, K) serves K links,
LoS or not, which keeps the rng stream independent of the LoS pattern.
"""

from __future__ import annotations

import numpy as np

from skytwin.config import RadioConfig


def rician_power(rng: np.random.Generator, k_factor_db: float, size: int | tuple) -> np.ndarray:
    """Rician fading powers |h|^2 with unit mean.

    Args:
        rng: the source of randomness.
        k_factor_db: Rician K-factor [dB] (ratio of LoS to scattered power).
        size: output shape.

    Returns:
        Non-negative powers of shape ``size``.
    """
    g = rng.standard_normal((2, *np.atleast_1d(size)))
    return _rician_from_normals(g, 10.0 ** (k_factor_db / 10.0)).reshape(size)


def rayleigh_power(rng: np.random.Generator, size: int | tuple) -> np.ndarray:
    """Rayleigh fading powers |h|^2 with unit mean (exponential with mean 1)."""
    g = rng.standard_normal((2, *np.atleast_1d(size)))
    return (0.5 * (g[0] ** 2 + g[1] ** 2)).reshape(size)


def fading_power(rng: np.random.Generator, los: np.ndarray, radio: RadioConfig) -> np.ndarray:
    """Fading power of K links: Rician where LoS, Rayleigh where NLoS, 1 without fading.

    Args:
        rng: the source of randomness (not drawn from when ``radio.fading`` is False).
        los: (K,) bool LoS flags.
        radio: ``fading`` switch and ``rician_k_db``.

    Returns:
        (K,) powers with unit mean.
    """
    los = np.asarray(los, dtype=bool).reshape(-1)
    if not radio.fading:
        return np.ones(los.shape)
    g = rng.standard_normal((2, los.size))
    rician = _rician_from_normals(g, 10.0 ** (radio.rician_k_db / 10.0))
    return np.where(los, rician, 0.5 * (g[0] ** 2 + g[1] ** 2))


def _rician_from_normals(g: np.ndarray, k_lin: float) -> np.ndarray:
    """|sqrt(K/(K+1)) + sqrt(1/(K+1)) (g0 + j g1)/sqrt(2)|^2 from (2, ...) normals."""
    los_amp = np.sqrt(k_lin / (k_lin + 1.0))
    scatter = np.sqrt(0.5 / (k_lin + 1.0))
    return (los_amp + scatter * g[0]) ** 2 + (scatter * g[1]) ** 2


def k_factor_moments_db(power: np.ndarray) -> float:
    """Moment estimate of the Rician K-factor [dB] from power samples |h|^2.

    With m2 = E|h|^2 and m4 = E|h|^4, K = sqrt(2 - r) / (1 - sqrt(2 - r)), r = m4 / m2^2
    (r = 2 for Rayleigh, K = 0; r -> 1 as K -> infinity).
    """
    p = np.asarray(power, dtype=float)
    ratio = np.mean(p**2) / np.mean(p) ** 2
    root = np.sqrt(max(2.0 - ratio, 0.0))
    if root >= 1.0:
        return float("inf")
    return float(10.0 * np.log10(root / (1.0 - root))) if root > 0 else float("-inf")
