"""Paper Fig. "state space": the two state channels S1 and S2 at one slot of a mission.

``budget.showcase`` (the paper's ``dt-td3``) flies held-out scenario 0 (10 GUs,
8 buildings) with :func:`skytwin.rollout.fly`; the paper's state at slot ``SLOT``
(or the last slot, if the mission ends before) is kept: the observation of the maps
methods, and for the ego methods the state the paper's policy would see at that point
(``LawnEnv.map_state``). S1 is the APF of
the unserved GUs plus the communication disk, S2 the buildings the shield knows plus
the sensing disk (docs/design.md section 3).

Writes ``fig_state.png`` (S1 and S2 side by side, the UAV, the GUs numbered by
schedule, the communication and sensing radii dashed) and ``fig_state.csv`` (one row
per cell: ix, iy, cell centre, S1, S2).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import Budget, out_dir, showcase_flyer, write_csv

NAME = "fig_state"
SLOT = 30
SCENARIO = 0


class _Capture:
    """Wraps a policy; keeps the observation and UAV position of slot ``slot``."""

    def __init__(self, policy: Any, slot: int) -> None:
        self.policy, self.slot = policy, slot
        self.obs: np.ndarray | None = None
        self.t = -1
        self.position_m: np.ndarray | None = None

    def reset(self, env: Any) -> None:
        self.policy.reset(env)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        sim = env.unwrapped.sim
        if self.t < self.slot:
            self.obs, self.t = env.unwrapped.map_state(), sim.t
            self.position_m = sim.position_m.copy()
        return self.policy.act(obs, env)


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly the showcase mission and keep the state of slot ``SLOT``; write the CSV."""
    from skytwin.evaluate import HELDOUT_SEED_BASE
    from skytwin.rollout import fly
    from skytwin.world.city import scene_from_seed

    budget = budget or Budget()
    env, policy, cfg = showcase_flyer(cfg or Config(), budget)
    seed = HELDOUT_SEED_BASE + SCENARIO
    scene = scene_from_seed(cfg, seed)
    capture = _Capture(policy, SLOT)
    fly(env, capture, scene, seed=seed)
    sim = env.unwrapped.sim
    results = {
        "method": budget.showcase,
        "slot": capture.t,
        "state": capture.obs,
        "uav_m": capture.position_m,
        "users_m": np.asarray(scene.users_m),
        "schedule": np.asarray(sim.schedule),
        "cfg": cfg,
    }
    write_csv(_cell_rows(results), out_dir(out) / f"{NAME}.csv")
    return results


def _cell_rows(results: dict) -> list[dict]:
    area = results["cfg"].area
    s1, s2 = results["state"]
    rows = []
    for ix, iy in np.ndindex(s1.shape):
        x_m, y_m = (ix + 0.5) * area.cell_x_m, (iy + 0.5) * area.cell_y_m
        rows.append(
            {"ix": ix, "iy": iy, "x_m": x_m, "y_m": y_m, "s1": s1[ix, iy], "s2": s2[ix, iy]}
        )
    return rows


def plot(results: dict, out: str | Path | None = None) -> Path:
    """S1 (APF + communication disk) and S2 (known buildings + sensing disk)."""
    from skytwin.experiments.figures.plotting import plt, save

    cfg = results["cfg"]
    z_m = float(results["uav_m"][2])
    radii = (z_m * math.tan(cfg.radio.beta_com_rad), z_m * math.tan(cfg.radio.beta_sen_rad))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    extent = (0, cfg.area.size_x_m, 0, cfg.area.size_y_m)
    panels = (
        ("(a) $S_1$: APF + communication range", "RdBu_r", -1),
        ("(b) $S_2$: known buildings + sensing range", "viridis", 0),
    )
    for ax, channel, (title, cmap, vmin), radius in zip(
        axes, results["state"], panels, radii, strict=True
    ):
        im = ax.imshow(channel.T, origin="lower", extent=extent, cmap=cmap, vmin=vmin, vmax=1)
        _overlay(ax, results, radius, "black" if vmin < 0 else "white")
        ax.set(title=title, xlabel="x [m]", ylabel="y [m]", xlim=extent[:2], ylim=extent[2:])
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle(
        f"State of {results['method']} at slot {results['slot']} (UAV at z = {z_m:.0f} m)",
        fontsize=11,
    )
    return save(fig, out_dir(out) / f"{NAME}.png")


def _overlay(ax, results: dict, radius_m: float, color: str) -> None:
    from matplotlib.patches import Circle

    x, y, _ = results["uav_m"]
    ax.add_patch(Circle((x, y), radius_m, fill=False, ls="--", color=color, lw=1))
    ax.plot(x, y, marker="x", color=color, ms=7)
    rank = {int(k): i + 1 for i, k in enumerate(results["schedule"])}
    for k, (ux, uy, _) in enumerate(results["users_m"]):
        ax.plot(ux, uy, marker="^", color="red", ms=4, ls="none")
        ax.annotate(
            str(rank[k]),
            (ux, uy),
            xytext=(0, 4),
            textcoords="offset points",
            ha="center",
            fontsize=7,
            color=color,
        )
