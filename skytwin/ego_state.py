"""An egocentric vector state: our documented change for the CPU budget (not the paper's).

The paper's state is two 100 x 100 maps (S1: APF + communication disk, S2: known
buildings + sensing disk) read by a convolutional actor and critic. On this project's
2-core CPU one TD3 update of even the ``compact`` conv preset takes about 0.8 s at
batch 256 (measured; see the README), so a 2-hour training gets only a few thousand
updates. The ``*-ego`` methods keep the paper's world, shield, schedule and reward and
hand the agent the same information as a short vector, read by the ``mlp`` preset:

==========  ====  ===========================================================
entries     size  meaning
==========  ====  ===========================================================
target      3     (dx, dy) to the target GU / area size, horizontal distance / diagonal
next        2     (dx, dy) to the GU after it in the schedule / area size (0 if none)
uav         3     x / size_x, y / size_y, z / z_max, each mapped to [-1, 1]
progress    2     share of GUs served (to [-1, 1]); 1 if a target exists else -1
local map   225   15 x 15 cells around the UAV (+-75 m at 10 m cells) of the heights the
                  shield knows (mode-dependent, ``sim.state_height_m()``): (h - z) / 50 m
                  clipped to [-1, 1]; cells outside the area are +1 (a wall)
==========  ====  ===========================================================

It reads only what the paper's state shows (the GUs, the schedule, the UAV position and
the shield's height map, which in ``snapshot`` mode is the latest sensing only); never
the true city. Every entry lies in [-1, 1].
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

HALF_WINDOW_CELLS = 7
HEIGHT_SCALE_M = 50.0
N_SCALARS = 10


def ego_dim() -> int:
    """Length of the ego vector: 10 scalars and the (2W+1)^2 local map."""
    return N_SCALARS + (2 * HALF_WINDOW_CELLS + 1) ** 2


def _next_targets(schedule: np.ndarray, served: np.ndarray) -> list[int]:
    """The first two unserved GUs in schedule order (fewer when fewer remain)."""
    return [int(k) for k in schedule if not served[k]][:2]


def _rel_xy(user_m: np.ndarray, pos_m: np.ndarray, size_m: np.ndarray) -> np.ndarray:
    return np.clip((user_m[:2] - pos_m[:2]) / size_m, -1.0, 1.0)


def local_window(height_m: np.ndarray, pos_m: np.ndarray, cell_m: np.ndarray) -> np.ndarray:
    """(2W+1, 2W+1) window of ``(h - z) / 50`` around the UAV's cell, +1 outside the area.

    Args:
        height_m: (m, n) heights the shield knows [m].
        pos_m: (3,) UAV position [m].
        cell_m: (2,) cell sizes [m].
    """
    w = HALF_WINDOW_CELLS
    m, n = height_m.shape
    ix, iy = (np.floor(pos_m[:2] / cell_m)).astype(int)
    ix, iy = min(max(ix, 0), m - 1), min(max(iy, 0), n - 1)
    rel = np.clip((height_m - pos_m[2]) / HEIGHT_SCALE_M, -1.0, 1.0)
    padded = np.pad(rel, w, constant_values=1.0)
    return padded[ix : ix + 2 * w + 1, iy : iy + 2 * w + 1]


def ego_vector(sim: Any) -> np.ndarray:
    """The (ego_dim(),) float32 state of a ``skytwin.simulator.Simulator``."""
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
    cell = np.array([cfg.area.cell_x_m, cfg.area.cell_y_m])
    out[N_SCALARS:] = local_window(np.asarray(sim.state_height_m()), pos, cell).ravel()
    return np.clip(out, -1.0, 1.0)


class EgoObservation(gym.ObservationWrapper):
    """Replace the env's (2, m, n) maps by :func:`ego_vector` of its simulator."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Box(-1.0, 1.0, (ego_dim(),), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The ego vector of the current slot (the maps are ignored)."""
        return ego_vector(self.env.unwrapped.sim)
