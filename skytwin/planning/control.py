"""Slot-level flying helpers: stepping along a polyline.

The kinematics in both directions (an action's displacement, the action of a wanted
displacement) are :mod:`skytwin.world.kinematics`'s.
"""

from __future__ import annotations

import numpy as np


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
