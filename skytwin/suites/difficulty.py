"""How hard a suite is, measured: what ``skytwin suites`` lists.

Geometry (fast, computed on the suite's first held-out cities, :func:`geometry`):

- ``above_ceiling_share``: buildings taller than the flyable ceiling
  (``uav.z_max_m - uav.clearance_m``): they cannot be overflown;
- ``legs_blocked_share``: legs of the schedule (the start, then the GUs in the
  scheduler's order) whose straight line at the ceiling meets such a building.

Built-up statistics (fast, :func:`built_up`): the ITU-R P.1410 parameters the cities
reach, for a suite with an ITU-R preset to be read beside it: alpha, the share of the
area under buildings; beta, buildings per km^2; gamma, the Rayleigh scale of the
building heights (its maximum-likelihood estimate, sqrt(mean h^2 / 2)).

Mission times (slow: missions flown, :func:`measure`): the fixed rule
(``scripted-map-narrow``: full speed, climb, fly at the target, the issue's yardstick)
and ``planner-oracle``, mean over the completed missions of the first held-out cities,
with their completion rates, kept in ``results/suites/<suite>.json``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.env.lawn import plan_schedule
from skytwin.evaluate import heldout_seed
from skytwin.world.city import scene_from_seed
from skytwin.world.geometry import segments_hit_boxes

FIXED_RULE = "scripted-map-narrow"
ORACLE = "planner-oracle"


def suite_scenes(cfg: Config, cities: int, scene_name: str | None = None):
    """(config, scene, seed) of the first ``cities`` held-out cities.

    For a suite on a shipped scene (``scene_name``): GU draws 0.. over it.
    """
    if scene_name is None:
        for i in range(cities):
            seed = heldout_seed(cfg, i)
            yield cfg, scene_from_seed(cfg, seed), seed
        return
    from skytwin.scenes.file import draw_users, load_scene_file

    base = load_scene_file(scene_name, cfg)
    for g in range(cities):
        drawn = draw_users(base, cfg, len(base.users_m), g)
        yield drawn.config(cfg), drawn.scene(), g


def city_geometry(cfg: Config, scene: Any, seed: int) -> tuple[int, int, int, int]:
    """(buildings above the ceiling, buildings, legs that meet one, legs) of one city."""
    ceiling = cfg.uav.z_max_m - cfg.uav.clearance_m
    tall = scene.box_max_m[:, 2] > ceiling
    order = plan_schedule(cfg, scene.users_m, np.random.default_rng(seed))
    points = np.vstack([cfg.uav.start_m, scene.users_m[order]])
    points[:, 2] = ceiling
    hit = segments_hit_boxes(
        points[:-1], points[1:], scene.box_min_m[tall], scene.box_max_m[tall], cfg.uav.clearance_m
    )
    return int(tall.sum()), scene.n_buildings, int(hit.any(axis=1).sum()), len(points) - 1


def geometry(cfg: Config, cities: int = 20, scene_name: str | None = None) -> dict[str, float]:
    """The geometric difficulty over the first ``cities`` held-out cities (or GU draws)."""
    rows = np.array([city_geometry(*c) for c in suite_scenes(cfg, cities, scene_name)])
    tall, total, blocked, legs = rows.sum(axis=0)
    return {
        "above_ceiling_share": float(tall / max(total, 1)),
        "legs_blocked_share": float(blocked / max(legs, 1)),
        "cities": cities,
    }


def built_up(cfg: Config, cities: int = 20, scene_name: str | None = None) -> dict[str, float]:
    """ITU-R P.1410's alpha, beta and gamma over the suite's first held-out cities.

    Returns:
        ``{"alpha", "beta_per_km2", "gamma_m", "cities"}``: the area share under
        footprints, the buildings per km^2 and sqrt(mean h^2 / 2) over every building.
    """
    area_m2, shares, counts, squares = cfg.area.size_x_m * cfg.area.size_y_m, [], [], []
    for _, scene, _ in suite_scenes(cfg, cities, scene_name):
        sides = scene.box_max_m - scene.box_min_m
        shares.append(float(np.prod(sides[:, :2], axis=1).sum()) / area_m2)
        counts.append(scene.n_buildings)
        squares.extend((sides[:, 2] ** 2).tolist())
    return {
        "alpha": float(np.mean(shares)),
        "beta_per_km2": float(np.mean(counts)) / (area_m2 / 1e6),
        "gamma_m": float(np.sqrt(np.mean(squares) / 2.0)) if squares else 0.0,
        "cities": cities,
    }


def measure(cfg: Config, cities: int, scene_name: str | None = None) -> dict[str, Any]:
    """Fly the fixed rule and the oracle on the suite's first held-out cities (or draws)."""
    from skytwin.evaluate import evaluate, evaluate_files
    from skytwin.scenes.file import resolve

    out: dict[str, Any] = {"cities": cities}
    for name in (FIXED_RULE, ORACLE):
        if scene_name:
            files = [str(resolve(scene_name))]
            result = evaluate_files(name, files, cfg, range(cities), None, None, False)
            agg = result["aggregate"]
        else:
            agg = evaluate(name, cfg, range(cities), lower_bound=False)["aggregate"]
        out[name] = {
            k: agg[k] for k in ("completion_rate", "crash_free_rate", "mission_time_s_mean")
        }
    return out


def measured_path(results: Path, suite: str) -> Path:
    """Where a suite's measured mission times are kept."""
    return results / "suites" / f"{suite}.json"


def load_measured(results: Path, suite: str) -> dict[str, Any] | None:
    """The suite's measured mission times, None when never measured."""
    path = measured_path(results, suite)
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None
