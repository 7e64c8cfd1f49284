"""UAV kinematics (the paper's equation 1) and the action mapping.

An action a in [-1, 1]^3 maps linearly to speed v in [0, v_max], vertical angle
psi_ver in [0, pi] (from the +z axis) and horizontal angle psi_hor in [0, 2 pi]
(from the +x axis). Out-of-range actions are clipped; NaN or inf is an error.

With ``uav.boundary = "clamp"`` (our option; the paper's ``veto`` cancels the move) a
proposed end point outside the flight box [0, size_x] x [0, size_y] x [z_min, z_max]
is brought inside by :func:`clamp_into_box`, spending the commanded distance along the
band rather than losing it: the vertical part stops at the band's edge and the rest
of the slot's distance s = v * delta_s is flown horizontally along the commanded
heading psi_hor (so full speed straight up at the ceiling becomes level flight at full
speed along psi_hor, where a plain projection of the end point would hover); then x
and y are clipped into the area (sliding along a wall, the part across it lost). The
clamped move is at most as long as the commanded one, and every point of it lies in
the box (the box is convex and both ends are inside).
"""

from __future__ import annotations

import math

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


def clamp_into_box(
    p: tuple, q: tuple, psi_hor_rad: float, box: tuple[float, float, float, float]
) -> tuple[tuple[float, float, float], bool]:
    """The end point of move p -> q kept inside the flight box (module docstring).

    Args:
        p: (x, y, z) start inside the box [m].
        q: (x, y, z) proposed end [m].
        psi_hor_rad: the commanded horizontal heading [rad].
        box: (size_x_m, size_y_m, z_min_m, z_max_m).

    Returns:
        (end point, clamped): ``q`` itself and False when it lies in the box.
    """
    sx, sy, z_lo, z_hi = box
    x, y, z = q
    if 0.0 <= x <= sx and 0.0 <= y <= sy and z_lo <= z <= z_hi:
        return q, False
    if not z_lo <= z <= z_hi:
        dz = min(max(z, z_lo), z_hi) - p[2]
        s_m = math.dist(p, q)
        horizontal = math.sqrt(max(s_m * s_m - dz * dz, 0.0))
        x = p[0] + horizontal * math.cos(psi_hor_rad)
        y = p[1] + horizontal * math.sin(psi_hor_rad)
        z = p[2] + dz
    return (min(max(x, 0.0), sx), min(max(y, 0.0), sy), z), True


def heading_rad(action: np.ndarray) -> float:
    """The horizontal angle psi_hor [rad] an action commands (third component)."""
    a2 = float(np.asarray(action, dtype=float).reshape(-1)[2])
    return (min(max(a2, -1.0), 1.0) + 1.0) * math.pi
