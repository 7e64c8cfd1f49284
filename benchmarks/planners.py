"""Planners on held-out scenarios: mission time, completion, crashes vs oracle and bound.

Usage: ``python benchmarks/planners.py [--n 100] [--mode twin] [--procs 2]``

Scenarios: ``scene_from_seed(cfg, 10**6 + i)`` for i < n with the default config (K = 10,
8 buildings, 10 Mbit). Each planner flies every scenario in the given shield mode
(fading seeded by i). Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from multiprocessing import Pool

import numpy as np

PLANNERS = ("planner-oracle", "planner-twin")


def _one(args: tuple[int, str]) -> dict:
    """Fly scenario i with every planner; the per-planner metrics and the bound."""
    i, mode = args
    import gymnasium

    import skytwin.env  # noqa: F401
    from skytwin.config import Config
    from skytwin.planning import make_planner, mission_time_lower_bound_s
    from skytwin.world.city import scene_from_seed

    cfg = Config()
    scene = scene_from_seed(cfg, 10**6 + i)
    out = {"seed": 10**6 + i, "lower_bound_s": mission_time_lower_bound_s(scene, cfg)}
    env = gymnasium.make("skytwin/Lawn-v0", shield=mode, config=cfg)
    for name in PLANNERS:
        policy = make_planner(name, cfg)
        obs, _ = env.reset(seed=i, options={"scene": scene})
        t0 = time.perf_counter()
        policy.reset(env.unwrapped)
        plan_s = time.perf_counter() - t0
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy.act(obs, env.unwrapped))
            done = terminated or truncated
        sim = env.unwrapped.sim
        completed = bool(np.all(sim.served)) and sim.crashes_total == 0
        out[name] = {
            "completed": completed,
            "mission_time_s": sim.t * cfg.slot.slot_s if completed else None,
            "crashes": int(sim.crashes_total),
            "averted": int(sim.averted_total),
            "reset_s": plan_s,
            "episode_s": time.perf_counter() - t0,
        }
    return out


def _mean(values) -> float:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else math.nan


def summarise(rows: list[dict]) -> dict:
    """Aggregate per planner; ratios are means over the scenarios both completed."""
    agg = {"missions": len(rows), "lower_bound_s_mean": _mean(r["lower_bound_s"] for r in rows)}
    for name in PLANNERS:
        times = [r[name]["mission_time_s"] for r in rows]
        both = [r for r in rows if r[name]["completed"] and r[PLANNERS[0]]["completed"]]
        agg[name] = {
            "completion_rate": float(np.mean([r[name]["completed"] for r in rows])),
            "mission_time_s_mean": _mean(times),
            "crashes_total": int(sum(r[name]["crashes"] for r in rows)),
            "averted_mean": _mean(r[name]["averted"] for r in rows),
            "ratio_to_oracle": _mean(
                r[name]["mission_time_s"] / r[PLANNERS[0]]["mission_time_s"] for r in both
            ),
            "ratio_to_bound": _mean(
                r[name]["mission_time_s"] / r["lower_bound_s"] for r in rows if r[name]["completed"]
            ),
            "failed_seeds": [r["seed"] for r in rows if not r[name]["completed"]],
            "reset_s_mean": _mean(r[name]["reset_s"] for r in rows),
            "episode_s_mean": _mean(r[name]["episode_s"] for r in rows),
        }
    return agg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--mode", default="twin")
    parser.add_argument("--procs", type=int, default=2)
    args = parser.parse_args()
    t0 = time.perf_counter()
    with Pool(args.procs) as pool:
        rows = pool.map(_one, [(i, args.mode) for i in range(args.n)], chunksize=1)
    agg = summarise(rows)
    print(
        f"{args.n} scenarios, shield={args.mode}, "
        f"lower bound mean {agg['lower_bound_s_mean']:.1f} s"
    )
    print(
        f"{'method':16s} {'time_s':>8s} {'compl':>6s} {'crash':>6s} {'/oracle':>8s} {'/bound':>7s}"
    )
    for name in PLANNERS:
        a = agg[name]
        print(
            f"{name:16s} {a['mission_time_s_mean']:8.2f} {a['completion_rate']:6.2f} "
            f"{a['crashes_total']:6d} {a['ratio_to_oracle']:8.3f} {a['ratio_to_bound']:7.3f}"
        )
    agg["wall_s"] = time.perf_counter() - t0
    agg["mode"] = args.mode
    print(json.dumps(agg))


if __name__ == "__main__":
    main()
