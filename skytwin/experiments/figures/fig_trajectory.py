"""Paper Fig. "UAV trajectory": 2-D and 3-D views of a ``dt-td3`` mission.

10 GUs and 8 buildings (the default scenario), the UAV starting in the lower-left
corner. ``budget.showcase`` flies the held-out scenarios 0, 1, ... (at most ``TRIES``
and at most ``budget.scenarios``) with :func:`skytwin.rollout.fly` and the first
completed mission is drawn (the paper
shows one successful mission; the CSV says which scenario and how many were tried; if
none completes, the one with the most GUs served is drawn and the title says so).
The pictures are :mod:`skytwin.plot`'s: buildings with their heights, GUs numbered by
schedule (red once served), the path and the completion point (green circle).

Writes ``fig_trajectory.png`` (2-D and 3-D side by side), ``fig_trajectory_2d.png``,
``fig_trajectory_3d.png``, ``fig_trajectory.csv`` (the path, slot by slot) and
``fig_trajectory_scene.csv`` (the GUs with schedule rank and the buildings).
"""

from __future__ import annotations

from pathlib import Path

from skytwin.config import Config
from skytwin.experiments.common import Budget, out_dir, showcase_flyer, write_csv

NAME = "fig_trajectory"
TRIES = 10


def run(cfg: Config | None = None, out: str | Path | None = None, budget: Budget | None = None):
    """Fly scenarios until one completes; keep its record; write the CSVs."""
    from skytwin.evaluate import HELDOUT_SEED_BASE
    from skytwin.replay import mission_record
    from skytwin.rollout import fly
    from skytwin.world.city import scene_from_seed

    budget = budget or Budget()
    if budget.scene:
        return _run_file(cfg or Config(), out, budget)
    env, policy, cfg = showcase_flyer(cfg or Config(), budget)
    best = None
    for tried in range(1, min(TRIES, budget.scenarios) + 1):
        seed = HELDOUT_SEED_BASE + tried - 1
        metrics = fly(env, policy, scene_from_seed(cfg, seed), seed=seed)
        if best is None or metrics["gus_served"] > best["metrics"]["gus_served"]:
            best = {
                "scenario": tried - 1,
                "metrics": metrics,
                "record": mission_record(env, metrics),
            }
        if metrics["completed"]:
            break
    results = {**best, "tried": tried, "method": budget.showcase}
    out = out_dir(out)
    write_csv(_trail_rows(results), out / f"{NAME}.csv")
    write_csv(_scene_rows(results["record"]), out / f"{NAME}_scene.csv")
    return results


def _run_file(cfg: Config, out, budget: Budget) -> dict:
    """The showcase method's one flight over ``budget.scene`` (a scenario file)."""
    from skytwin.replay import mission_record
    from skytwin.rollout import fly
    from skytwin.scenes.file import load_scene_file

    scene_file = load_scene_file(budget.scene, cfg)
    env, policy, cfg = showcase_flyer(scene_file.config(cfg), budget)
    metrics = fly(env, policy, scene_file.scene(), seed=scene_file.seed)
    results = {
        "scenario": Path(scene_file.path).stem,
        "metrics": metrics,
        "record": mission_record(env, metrics),
        "tried": 1,
        "method": budget.showcase,
    }
    out = out_dir(out)
    write_csv(_trail_rows(results), out / f"{NAME}.csv")
    write_csv(_scene_rows(results["record"]), out / f"{NAME}_scene.csv")
    return results


def _trail_rows(results: dict) -> list[dict]:
    m = results["metrics"]
    head = {"method": results["method"], "scenario": results["scenario"], "tried": results["tried"]}
    head |= {k: m[k] for k in ("completed", "mission_time_s", "crashes", "averted_collisions")}
    trail = results["record"].trail_m
    return [{**head, "slot": t, "x_m": x, "y_m": y, "z_m": z} for t, (x, y, z) in enumerate(trail)]


def _scene_rows(rec) -> list[dict]:
    rank = {int(k): i + 1 for i, k in enumerate(rec.schedule)}
    rows = [
        {
            "kind": "gu",
            "index": k,
            "rank": rank[k],
            "served": bool(rec.served[k]),
            "x_m": u[0],
            "y_m": u[1],
            "z_m": u[2],
        }
        for k, u in enumerate(rec.users_m)
    ]
    for b, (lo, hi) in enumerate(zip(rec.box_min_m, rec.box_max_m, strict=True)):
        rows.append(
            {
                "kind": "building",
                "index": b,
                "x_m": lo[0],
                "y_m": lo[1],
                "z_m": lo[2],
                "x1_m": hi[0],
                "y1_m": hi[1],
                "z1_m": hi[2],
            }
        )
    return rows


def plot(results: dict, out: str | Path | None = None) -> Path:
    """The 2-D and 3-D pictures of :mod:`skytwin.plot`, and both side by side."""
    from PIL import Image

    from skytwin.plot import plot_trajectory_2d, plot_trajectory_3d

    out = out_dir(out)
    m = results["metrics"]
    outcome = (
        f"completed in {m['mission_time_s']:.1f} s"
        if m["completed"]
        else (
            f"NOT completed, {m['gus_served']}/{len(results['record'].served)} GUs served "
            f"(none of {results['tried']} scenario"
            f"{'s' if results['tried'] != 1 else ''} completed)"
        )
    )
    where = results["scenario"]
    where = f"held-out scenario {where}" if isinstance(where, int) else f"scene {where}"
    title = f"{results['method']}, {where}: {outcome}"
    views = [
        plot_trajectory_2d(results["record"], out / f"{NAME}_2d.png", title=title),
        plot_trajectory_3d(results["record"], out / f"{NAME}_3d.png", title=title),
    ]
    images = [Image.open(p).convert("RGB") for p in views]
    height = max(im.height for im in images)
    canvas = Image.new("RGB", (sum(im.width for im in images), height), "white")
    x = 0
    for im in images:
        canvas.paste(im, (x, (height - im.height) // 2))
        x += im.width
    path = out / f"{NAME}.png"
    canvas.save(path)
    return path
