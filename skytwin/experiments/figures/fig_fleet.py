"""Beyond the paper: mission time against fleet size, with a shared and private twins.

N = 1..4 UAVs (``fleet.n_uavs``), K = 10 and 20 GUs, the same held-out cities for every
point (``budget.scenarios`` of them; 50 in the full budget), for ``planner-twin`` and
the best shipped learned method (``DEFAULT_MISSION_METHOD``), each with one twin shared
by the fleet and with a private twin per UAV (``fleet.shared_twin``; with N = 1 the two
are the same flight, flown through the fleet, which with one UAV is the single-UAV
flight). Each point: completion rate, the mean mission time (the last
UAV's) over the completed missions with its 95 % Student-t interval, crashes (building
and UAV-UAV), and the share of the building cells known at the end: to the fleet (its
maps' union) and to each UAV (the mean over the UAVs; the same with a shared twin).
The PNG draws the mission time and the share each UAV knows. The CSV also has, per
point with N > 1, the paired mission-time difference private - shared over the cities
both complete (``skytwin.experiments.tables.report.paired``).

Budget: ``budget.points`` fleet sizes spread over 1..4 (both ends kept), and with fewer
than 3 points K = 10 only, so that ``skytwin reproduce --points`` holds its plan.

Writes ``fig_fleet.png`` and ``fig_fleet.csv``.
"""

from __future__ import annotations

import time
from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, mean_ci, out_dir, write_csv

NAME = "fig_fleet"
FLEET_SIZES = (1, 2, 3, 4)
USERS = (10, 20)


def methods() -> tuple[str, ...]:
    """The two methods the figure flies."""
    from skytwin.methods import DEFAULT_MISSION_METHOD

    return ("planner-twin", DEFAULT_MISSION_METHOD)


def _summary(method, k, n, shared, rows, seconds) -> dict:
    t, half, done = mean_ci(r["mission_time_s"] for r in rows if r["completed"])
    share, share_half, _ = mean_ci(r.get("building_cells_known_share") for r in rows)
    each, each_half, _ = mean_ci(r.get("building_cells_known_share_per_uav") for r in rows)
    return {
        "method": method,
        "users": k,
        "n_uavs": n,
        "twin": "shared" if shared else "private",
        "missions": len(rows),
        "completed": done,
        "completion_rate": done / len(rows),
        "mission_time_s_mean": t,
        "mission_time_s_ci95": half,
        "crashes": sum(r["crashes"] for r in rows),
        "uav_crashes": sum(r.get("uav_crashes", 0) for r in rows),
        "known_share_mean": share,
        "known_share_ci95": share_half,
        "known_share_per_uav_mean": each,
        "known_share_per_uav_ci95": each_half,
        "seconds": round(seconds, 1),
    }


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly every point; write the CSV (one row per method, K, N and twin)."""
    from skytwin.evaluate import fly_points
    from skytwin.experiments.common import grid_points
    from skytwin.experiments.tables.report import paired

    cfg, budget = cfg or Config(), budget or Budget()
    sizes = grid_points(FLEET_SIZES, budget.points)
    users = USERS if budget.points is None or budget.points >= len(USERS) + 1 else USERS[:1]
    keys = [
        (method, k, n, shared)
        for method in methods()
        for k in users
        for n in sizes
        for shared in ((True, False) if n > 1 else (True,))
    ]
    points = [
        (m, cfg.override({"mission.n_users": k, "fleet.n_uavs": n, "fleet.shared_twin": s}))
        for m, k, n, s in keys
    ]
    start = time.perf_counter()
    args = (budget.policies, budget.workers, budget.backend, budget.address)
    flown_all = fly_points(points, range(budget.scenarios), *args, fleet=True)
    seconds = (time.perf_counter() - start) / len(points)
    by_key = dict(zip(keys, flown_all, strict=True))
    rows_out = []
    for method, k, n, shared in keys:
        rows_out.append(_summary(method, k, n, shared, by_key[method, k, n, shared], seconds))
        if n > 1 and not shared:
            p = paired(by_key[method, k, n, False], by_key[method, k, n, True])
            rows_out[-1] |= {
                "private_minus_shared_s": p["diff_s_mean"],
                "private_minus_shared_ci95": p["diff_s_ci95"],
                "both_completed": p["both"],
                "only_private_completed": p["a_only"],
                "only_shared_completed": p["b_only"],
            }
    write_csv(rows_out, out_dir(out) / f"{NAME}.csv")
    return rows_out


def plot(results: list[dict], out: str | Path | None = None) -> Path:
    """Mission time (top) and known building share (bottom) against N, per K."""
    from skytwin.experiments.figures.plotting import plt, save, style

    ks = sorted({int(r["users"]) for r in results}) or list(USERS)
    fig, axes = plt.subplots(2, len(ks), figsize=(11, 7.5), sharex=True, squeeze=False)
    for col, k in enumerate(ks):
        for method in dict.fromkeys(r["method"] for r in results):
            for twin, ls in (("shared", "-"), ("private", "--")):
                rows = [
                    r
                    for r in results
                    if r["method"] == method
                    and r["users"] == k
                    and (r["twin"] == twin or r["n_uavs"] == 1)
                ]
                rows.sort(key=lambda r: r["n_uavs"])
                n = [r["n_uavs"] for r in rows]
                kw = {"marker": "o"} | style(method) | {"ls": ls, "label": f"{method}, {twin} twin"}
                axes[0, col].errorbar(
                    n,
                    [r["mission_time_s_mean"] for r in rows],
                    yerr=[r["mission_time_s_ci95"] for r in rows],
                    capsize=3,
                    **kw,
                )
                axes[1, col].plot(n, [r["known_share_per_uav_mean"] for r in rows], **kw)
        axes[0, col].set(title=f"K = {k} GUs", ylabel="mission time [s] (completed)")
        axes[1, col].set(xlabel="UAVs N", ylabel="building cells each UAV knows at the end")
        axes[1, col].set_xticks(sorted({int(r["n_uavs"]) for r in results}) or FLEET_SIZES)
    axes[0, 0].legend(fontsize=7)
    missions = results[0]["missions"] if results else 0
    fig.suptitle(f"Fleet size: one shared twin against private twins ({missions} cities a point)")
    return save(fig, out_dir(out) / f"{NAME}.png")
