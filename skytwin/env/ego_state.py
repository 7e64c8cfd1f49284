"""An egocentric vector state: our documented change for the CPU budget (not the paper's).

The paper's state is two 100 x 100 maps (S1: APF + communication disk, S2: known
buildings + sensing disk) read by a convolutional actor and critic. In our 90-minute
trainings on this project's shared 2-core CPU one TD3 update of the ``compact`` conv
preset took about 1 s of wall time (4 500 updates in 91 minutes; see docs/results.md), so
a 2-hour training gets only a few thousand updates. The ``*-ego`` methods keep the
paper's world, shield, schedule and reward and hand the agent the same information as
a short vector, read by the ``mlp`` preset:

==========  ====  ===========================================================
entries     size  meaning
==========  ====  ===========================================================
target      3     (dx, dy) to the target GU / area size, horizontal distance / diagonal
next        2     (dx, dy) to the GU after it in the schedule / area size (0 if none)
uav         3     x / size_x, y / size_y, z / z_max, each mapped to [-1, 1]
progress    2     share of GUs served (to [-1, 1]); 1 if a target exists else -1
memory      5     last slot blocked (averted or crashed: +1, else -1), consecutive
                  blocked slots min(n, 10) / 5 - 1, the last (egocentric) action
local map   225   15 x 15 cells around the UAV (+-75 m at 10 m cells) of the heights the
                  shield knows (mode-dependent, ``sim.state_height_m()``): (h - z) / 50 m
                  clipped to [-1, 1]; cells outside the area are +1 (a wall)
==========  ====  ===========================================================

The ``*-ego`` methods also fly in an egocentric action frame (:class:`EgoWrapper`): the
third action component is the horizontal heading *relative to the bearing of the target
GU*, psi_hor = bearing + pi * a_3 (a_3 = 0 heads straight for the target), instead of
the absolute psi_hor = pi * (a_3 + 1). Speed and vertical angle are unchanged. Without
it, the tanh actor's absolute heading saturated at -1 (due +x) early in training and
stayed there (observed in the first 11 500 steps of a dt-td3-ego run). The memory
entries exist because a blocked move leaves the UAV, and so the rest of the state,
where it was: a deterministic memoryless policy then repeats the vetoed action for
the rest of the episode (observed: 400+ averted slots per mission); with them the state
changes while blocked and the policy can learn to try something else.

The ``ego-link`` state (the ``*-ego-link`` methods, ours) appends three link entries
after the local map, for missions whose GUs need many slots each:

==========  ====  ===========================================================
link        3     the target GU's data still needed / what a GU needs (to [-1, 1]);
                  the rate of last slot's service / ``RATE_SCALE_BPS`` (-1 if nobody was
                  served); +1 if last slot served the target, else -1
==========  ====  ===========================================================

The ``ego-near`` state (ours) appends two near-field entries after those: the target's
(dx, dy) / ``NEAR_SCALE_M`` clipped to [-1, 1]. The ``target`` entries are scaled by the
area (1 000 m), so the last 60 m to a GU, where a descent starts, span 0.06 of their
range; the near-field entries give that zone the whole range.

The ``ego-seen`` state (ours) is the ``ego-near`` state with the cells of the local map
that the shield's view has not seen (the twin's unknown cells; in ``snapshot`` mode every
cell off the latest footprint) read as +1, a wall above the UAV, as the strict view reads
them. With the known heights alone an unseen cell reads like a free one, so a learner
cannot tell where it flies blind; that is where the glide crashed (climbing out from
20-60 m, where the sensed disk is 12-35 m wide), and what the safe glide, its teacher,
checks.

The rate is what the UAV's own link reports (it is the service it gave), not the true
city. It reads only what the paper's state shows (the GUs, the schedule, the UAV position and
the shield's height map, which in ``snapshot`` mode is the latest sensing only); never
the true city. Every entry lies in [-1, 1].
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from skytwin.env.frame import absolute_action, target_bearing_rad

__all__ = ["EgoWrapper", "absolute_action", "ego_dim", "ego_vector", "target_bearing_rad"]

HALF_WINDOW_CELLS = 7
HEIGHT_SCALE_M = 50.0
N_MEMORY = 5
N_SCALARS = 10 + N_MEMORY
STUCK_CAP = 10
FRESH_MEMORY = np.array([-1.0, -1.0, 0.0, 0.0, 0.0], dtype=np.float32)
N_LINK = 3
N_NEAR = 2
NEAR_SCALE_M = 100.0
"""Full scale of the near-field entries [m]: a GU 100 m away or more reads +-1."""
RATE_SCALE_BPS = 70e6
"""About the LoS rate 20 m from a GU (docs/design.md section 1): the link entry's full scale."""


def ego_dim(link: bool = False, near: bool = False) -> int:
    """Length of the ego vector: 15 scalars, the (2W+1)^2 local map (3 link, 2 near entries)."""
    return N_SCALARS + (2 * HALF_WINDOW_CELLS + 1) ** 2 + N_LINK * link + N_NEAR * near


def near_entries(sim: Any) -> np.ndarray:
    """(2,) near-field part: the target's (dx, dy) / ``NEAR_SCALE_M``, clipped (0 if none)."""
    target = int(sim.target_user())
    if target < 0:
        return np.zeros(N_NEAR, dtype=np.float32)
    d = np.asarray(sim.scene.users_m[target][:2], float) - np.asarray(sim.position_m[:2], float)
    return np.clip(d / NEAR_SCALE_M, -1.0, 1.0).astype(np.float32)


def link_entries(sim: Any, outcome: Any | None) -> np.ndarray:
    """(3,) link part: the target's data still needed, last slot's rate, served the target.

    Args:
        sim: the simulator.
        outcome: the last slot's ``SlotOutcome`` (None at the start).
    """
    need = sim.cfg.mission.data_mbit * 1e6
    target = int(sim.target_user())
    left = 0.0 if target < 0 else max(need - float(sim.delivered_bit[target]), 0.0) / need
    served = -1 if outcome is None else int(outcome.served_user)
    rate = -1.0 if served < 0 else 2.0 * min(outcome.rate_uk_bps / RATE_SCALE_BPS, 1.0) - 1.0
    hit = 1.0 if served >= 0 and outcome is not None and served == outcome.target_user else -1.0
    return np.array([2.0 * left - 1.0, rate, hit], dtype=np.float32)


def memory_entries(blocked: bool, stuck_slots: int, action: np.ndarray) -> np.ndarray:
    """(5,) memory part: blocked flag, consecutive blocked slots, last action."""
    head = [1.0 if blocked else -1.0, min(stuck_slots, STUCK_CAP) / (STUCK_CAP / 2) - 1.0]
    return np.concatenate([head, np.clip(action, -1.0, 1.0)]).astype(np.float32)


def _next_targets(schedule: np.ndarray, served: np.ndarray) -> list[int]:
    """The first two unserved GUs in schedule order (fewer when fewer remain)."""
    return [int(k) for k in schedule if not served[k]][:2]


def _rel_xy(user_m: np.ndarray, pos_m: np.ndarray, size_m: np.ndarray) -> np.ndarray:
    return np.clip((user_m[:2] - pos_m[:2]) / size_m, -1.0, 1.0)


def local_window(
    height_m: np.ndarray, pos_m: np.ndarray, cell_m: np.ndarray, seen: np.ndarray | None = None
) -> np.ndarray:
    """(2W+1, 2W+1) window of ``(h - z) / 50`` around the UAV's cell, +1 outside the area.

    Args:
        height_m: (m, n) heights the shield knows [m].
        pos_m: (3,) UAV position [m].
        cell_m: (2,) cell sizes [m].
        seen: (m, n) cells the shield's view has seen; the others read +1 (None: all).
    """
    w = HALF_WINDOW_CELLS
    m, n = height_m.shape
    ix, iy = (np.floor(pos_m[:2] / cell_m)).astype(int)
    ix, iy = min(max(ix, 0), m - 1), min(max(iy, 0), n - 1)
    rel = np.clip((height_m - pos_m[2]) / HEIGHT_SCALE_M, -1.0, 1.0)
    if seen is not None:
        rel = np.where(seen, rel, 1.0)
    padded = np.pad(rel, w, constant_values=1.0)
    return padded[ix : ix + 2 * w + 1, iy : iy + 2 * w + 1]


def ego_vector(sim: Any, memory: np.ndarray = FRESH_MEMORY, seen: bool = False) -> np.ndarray:
    """The (ego_dim(),) float32 state of a ``skytwin.simulator.Simulator``.

    Args:
        sim: the simulator.
        memory: (5,) :func:`memory_entries` of the last slot (fresh at the start).
        seen: unseen cells of the local map read +1 (the ``ego-seen`` state).
    """
    cfg = sim.cfg
    size = np.array([cfg.area.size_x_m, cfg.area.size_y_m])
    pos = np.asarray(sim.position_m, dtype=float)
    users = np.asarray(sim.scene.users_m)
    served = np.asarray(sim.served, dtype=bool)
    ks = _next_targets(np.asarray(sim.schedule), served)
    out = np.zeros(ego_dim(), dtype=np.float32)
    if ks:
        out[0:2] = _rel_xy(users[ks[0]], pos, size)
        out[2] = np.hypot(*(users[ks[0]][:2] - pos[:2])) / np.hypot(*size)
    if len(ks) > 1:
        out[3:5] = _rel_xy(users[ks[1]], pos, size)
    out[5:7] = 2.0 * pos[:2] / size - 1.0
    out[7] = 2.0 * pos[2] / cfg.uav.z_max_m - 1.0
    out[8] = 2.0 * served.mean() - 1.0
    out[9] = 1.0 if ks else -1.0
    out[10:N_SCALARS] = memory
    cell = np.array([cfg.area.cell_x_m, cfg.area.cell_y_m])
    mask = sim.state_seen() if seen else None
    out[N_SCALARS:] = local_window(np.asarray(sim.state_height_m()), pos, cell, mask).ravel()
    return np.clip(out, -1.0, 1.0)


class EgoWrapper(gym.Wrapper):
    """The ego state and the egocentric heading around a ``skytwin/Lawn-v0`` env.

    Args:
        env: the env.
        link: append the link entries (:func:`link_entries`, the ``ego-link`` state).
        near: then the near-field entries (:func:`near_entries`, the ``ego-near`` state).
        seen: unseen cells of the local map read +1 (the ``ego-seen`` state).
    """

    def __init__(
        self, env: gym.Env, link: bool = False, near: bool = False, seen: bool = False
    ) -> None:
        super().__init__(env)
        self.link, self.near, self.seen = link, near, seen
        self.observation_space = spaces.Box(-1.0, 1.0, (ego_dim(link, near),), np.float32)
        self._stuck = 0

    def _state(self, memory: np.ndarray, outcome: Any | None) -> np.ndarray:
        sim = self.env.unwrapped.sim
        parts = [ego_vector(sim, memory, self.seen)]
        if self.link:
            parts.append(link_entries(sim, outcome))
        if self.near:
            parts.append(near_entries(sim))
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        """Reset the env and the memory; the ego vector of the start."""
        _, info = self.env.reset(**kwargs)
        self._stuck = 0
        return self._state(FRESH_MEMORY, None), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Fly the egocentric ``action``; the next ego vector and the env's step."""
        sim = self.env.unwrapped.sim
        env_action = absolute_action(action, target_bearing_rad(sim))
        _, reward, terminated, truncated, info = self.env.step(env_action)
        blocked = bool(info.get("averted") or info.get("crash"))
        self._stuck = self._stuck + 1 if blocked else 0
        memory = memory_entries(blocked, self._stuck, np.asarray(action, dtype=float))
        outcome = self.env.unwrapped.last_outcome
        return self._state(memory, outcome), reward, terminated, truncated, info
