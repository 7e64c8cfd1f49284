"""The substituting shield over the batch: each active mission's first safe candidate.

What: :func:`substitute_actions` is ``skytwin.env.substitute.SafeSubstitution``'s choice
(the action as given when safe, else the first safe of its candidate turns, hover if
none) for every mission of a :class:`skytwin.env.batch_world.BatchWorld` in one compiled
pass. Why apart: the world steps the slot; this picks the action before it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from skytwin.env.batch_geometry import end_point, hits_known, leaves_area
from skytwin.env.substitute import TURNS

_TURNS = np.array(TURNS, dtype=np.float64)


def substitute_actions(
    world: Any, actions: np.ndarray, active: np.ndarray, margin_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """``SafeSubstitution``'s choice for every active mission: (safe actions, reason codes).

    Args:
        world: the missions.
        actions: (N, 3) absolute env actions (float64 values).
        active: (N,) bool.
        margin_m: the clearance added to the shield's (``substitute.MARGIN_M``).

    Returns:
        ``(safe, reason)``: (N, 3) float32 actions the env flies and (N,) int codes,
        0 safe as given, 1 replaced for the boundary, 2 for a known obstacle.
    """
    safe = np.clip(actions.astype(np.float32), -1.0, 1.0)
    reason = np.zeros(len(actions), dtype=np.int64)
    g = world.grid
    _substitute_kernel(
        active, np.ascontiguousarray(actions, dtype=np.float64), safe, reason, world.pos_m,
        world.known_height_m, world.known, world.snapshot, world.mode, g.edges_x_m,
        g.edges_y_m, world._params, world.cfg.uav.clearance_m + margin_m, _TURNS,
    )  # fmt: skip
    return safe, reason


@njit(cache=True)
def _unsafe(
    px, py, pz, a0, a1, a2, known_h, known, snapshot, mode, ex, ey, prm, c
):  # pragma: no cover - compiled
    """``SafeSubstitution.unsafe_reason`` as a code: 0 safe, 1 boundary, 2 obstacle."""
    qx, qy, qz, _, _ = end_point(px, py, pz, a0, a1, a2, prm)
    if leaves_area(qx, qy, qz, prm):
        return 1
    if hits_known(px, py, pz, qx, qy, qz, known_h, known, snapshot, mode, ex, ey, prm, c):
        return 2
    return 0


@njit(cache=True)
def _f32(x):  # pragma: no cover - compiled
    """The value rounded to float32 (the candidates are float32 arrays)."""
    return np.float64(np.float32(x))


@njit(cache=True)
def _substitute_kernel(
    active, actions, safe, reason, pos, known_h, known, snapshot, mode, ex, ey, prm, c, turns
):  # pragma: no cover - compiled
    """The first safe candidate of ``substitute.candidate_actions`` (hover if none)."""
    for i in range(active.shape[0]):
        if not active[i]:
            continue
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        why = _unsafe(
            px, py, pz, np.float64(safe[i, 0]), np.float64(safe[i, 1]), np.float64(safe[i, 2]),
            known_h[i], known[i], snapshot[i], mode, ex, ey, prm, c,
        )  # fmt: skip
        reason[i] = why
        if why == 0:
            continue
        a0 = min(max(actions[i, 0], -1.0), 1.0)
        a1 = min(max(actions[i, 1], -1.0), 1.0)
        a2 = min(max(actions[i, 2], -1.0), 1.0)
        n_turns = turns.shape[0]
        found = False
        for cand in range(1 + 2 * n_turns + 2):
            if cand == 0:
                b0, b1, b2 = a0, a1, a2
            elif cand <= 2 * n_turns:
                level = a1 if cand <= n_turns else 0.0
                b0, b1 = a0, level
                b2 = (a2 + turns[(cand - 1) % n_turns] / 8.0 + 1.0) % 2.0 - 1.0
            elif cand == 2 * n_turns + 1:
                b0, b1, b2 = a0, -1.0, a2
            else:
                b0, b1, b2 = -1.0, 0.0, a2
            b0, b1, b2 = _f32(b0), _f32(b1), _f32(b2)
            why = _unsafe(
                px, py, pz, b0, b1, b2, known_h[i], known[i], snapshot[i], mode, ex, ey, prm, c
            )  # fmt: skip
            ok = why == 0
            if ok or cand == 2 * n_turns + 2:
                safe[i, 0], safe[i, 1], safe[i, 2] = b0, b1, b2
                found = True
            if found:
                break
