"""UAV kinematics (the paper's equation 1) and the action mapping.

An action a in [-1, 1]^3 maps linearly to speed v in [0, v_max], vertical angle
psi_ver in [0, pi] (from the +z axis) and horizontal angle psi_hor in [0, 2 pi]
(from the +x axis). Out-of-range actions are clipped; NaN or inf is an error.
"""

from __future__ import annotations

import numpy as np


def action_to_command(action: np.ndarray, v_max_mps: float) -> tuple[float, float, float]:
    """Map an action in [-1, 1]^3 to (speed_mps, psi_ver_rad, psi_hor_rad).

    Raises:
        ValueError: if the action is not 3 finite numbers.
    """
    a = np.asarray(action, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"action must be 3 finite numbers in [-1, 1], got {action!r}")
    u = (np.clip(a, -1.0, 1.0) + 1.0) / 2.0
    return float(u[0] * v_max_mps), float(u[1] * np.pi), float(u[2] * 2.0 * np.pi)


def displacement_m(speed_mps: float, psi_ver_rad: float, psi_hor_rad: float, slot_s: float):
    """(3,) displacement [m] over one slot of ``slot_s`` seconds (paper eq. 1)."""
    s = speed_mps * slot_s
    return np.array(
        [
            s * np.sin(psi_ver_rad) * np.cos(psi_hor_rad),
            s * np.sin(psi_ver_rad) * np.sin(psi_hor_rad),
            s * np.cos(psi_ver_rad),
        ]
    )


def propose_move(
    position_m: np.ndarray, action: np.ndarray, v_max_mps: float, slot_s: float
) -> tuple[np.ndarray, float]:
    """Proposed next position p' (3,) [m] and the commanded speed [m/s] for an action."""
    speed, psi_ver, psi_hor = action_to_command(action, v_max_mps)
    return np.asarray(position_m, dtype=float) + displacement_m(
        speed, psi_ver, psi_hor, slot_s
    ), speed
