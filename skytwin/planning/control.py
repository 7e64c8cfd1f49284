"""Slot-level flying helpers: the inverse action mapping and stepping along a polyline.

``skytwin.world.kinematics`` maps an action a in [-1, 1]^3 linearly to speed
v in [0, v_max], psi_ver in [0, pi] (from +z) and psi_hor in [0, 2 pi] (from +x), and
moves the UAV by v * delta_s * (sin psi_ver cos psi_hor, sin psi_ver sin psi_hor,
cos psi_ver). :func:`displacement_to_action` is its inverse for reachable moves.
"""

from __future__ import annotations

import math

import numpy as np


def displacement_to_action(delta_m: np.ndarray, v_max_mps: float, slot_s: float) -> np.ndarray:
    """The action that flies ``delta_m`` in one slot (speed capped at v_max).

    Args:
        delta_m: (3,) wanted displacement [m]; longer than v_max * slot_s is shortened
            along the same direction.
        v_max_mps: maximum speed [m/s].
        slot_s: slot length delta_s [s].

    Returns:
        (3,) float32 action in [-1, 1]; hover (speed 0) for a zero displacement.
    """
    d = np.asarray(delta_m, dtype=float).reshape(3)
    dist = float(np.linalg.norm(d))
    if not math.isfinite(dist):
        raise ValueError(f"delta_m = {delta_m!r} must be 3 finite numbers")
    if dist == 0.0:
        return np.array([-1.0, 0.0, 0.0], dtype=np.float32)
    speed = min(v_max_mps, dist / slot_s)
    psi_ver = math.acos(max(-1.0, min(1.0, d[2] / dist)))
    psi_hor = math.atan2(d[1], d[0]) % (2.0 * math.pi)
    u = np.array([speed / v_max_mps, psi_ver / math.pi, psi_hor / (2.0 * math.pi)])
    return np.clip(2.0 * u - 1.0, -1.0, 1.0).astype(np.float32)


def action_displacement_m(action: np.ndarray, v_max_mps: float, slot_s: float) -> np.ndarray:
    """(3,) displacement [m] that ``action`` really flies (the forward kinematics)."""
    u = (np.clip(np.asarray(action, dtype=float), -1.0, 1.0) + 1.0) / 2.0
    s = u[0] * v_max_mps * slot_s
    ver, hor = u[1] * math.pi, u[2] * 2.0 * math.pi
    return np.array(
        [s * math.sin(ver) * math.cos(hor), s * math.sin(ver) * math.sin(hor), s * math.cos(ver)]
    )


def point_along(
    start_m: np.ndarray, waypoints_m: list[np.ndarray], step_m: float
) -> tuple[np.ndarray, int]:
    """The point ``step_m`` along the polyline start -> waypoints (its end if shorter).

    Args:
        start_m: (3,) current position [m].
        waypoints_m: the remaining waypoints, each (3,) [m].
        step_m: distance to travel [m].

    Returns:
        ``(point, passed)``: the (3,) point reached [m] and how many waypoints it passed.
    """
    here = np.asarray(start_m, dtype=float)
    left = float(step_m)
    for i, wp in enumerate(waypoints_m):
        seg = np.asarray(wp, dtype=float) - here
        length = float(np.linalg.norm(seg))
        if length > left:
            return here + seg * (left / length), i
        left -= length
        here = np.asarray(wp, dtype=float)
    return here, len(waypoints_m)


class PolylineWalker:
    """Walks a polyline 48 m a slot; a waypoint is dropped once the UAV really got past it.

    A slot's move is one straight segment, so a step that passes a bend of the polyline
    cuts its corner: that chord is taken only when ``chord_ok(p, q)`` says it is safe in
    the planner's map, else the step ends on the bend. If the guard shortened the last
    step, the UAV is not where the walker sent it, and the waypoints are kept.

    Args:
        chord_ok: safety test of a straight move (3,) -> (3,); None accepts every chord.
    """

    def __init__(self, waypoints_m: list[np.ndarray] | None = None, chord_ok=None) -> None:
        self.chord_ok = chord_ok
        self.set(waypoints_m or [])

    def set(self, waypoints_m: list[np.ndarray]) -> None:
        """Replace the plan."""
        self.waypoints = [np.asarray(w, dtype=float) for w in waypoints_m]
        self._sent: tuple[np.ndarray, int] | None = None

    def next_point(self, position_m: np.ndarray, step_m: float) -> np.ndarray:
        """Where to be at the end of this slot [m]; the position itself at the plan's end."""
        pos = np.asarray(position_m, dtype=float)
        if self._sent is not None and np.linalg.norm(self._sent[0] - pos) < 1e-3:
            del self.waypoints[: self._sent[1]]
        while self.waypoints and np.linalg.norm(self.waypoints[0] - pos) < 1e-6:
            self.waypoints.pop(0)
        point, passed = point_along(pos, self.waypoints, step_m)
        bends = passed > 0 and len(self.waypoints) > 1  # the chord cuts a bend (or ends past it)
        if bends and self.chord_ok is not None and not self.chord_ok(pos, point):
            point, passed = self.waypoints[0].copy(), 1
        self._sent = (point, passed)
        return point

    @property
    def done(self) -> bool:
        """True when no waypoint is left."""
        return not self.waypoints
