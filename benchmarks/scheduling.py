"""Benchmark of the schedulers: gap to the optimum and time per solve.

For each K, ``--instances`` random instances of the paper's scenario (GUs uniform on the
ground in [10, 990]^2 m, UAV start cfg.uav.start_m). The reference ("optimum") is
Held-Karp ``exact`` for K <= 15; above that it is the best of the LKH solver
(``elkai``, used only here, on an open-path conversion), a long adaptive-sa+ls run
(10x the iterations, cooled to the same final temperature) and every solver's result.
Prints a table and, as the LAST line, one JSON object.

    python benchmarks/scheduling.py                 # 50 instances per K
    python benchmarks/scheduling.py --instances 10  # quicker
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from skytwin.config import Config, SchedulerConfig
from skytwin.scheduling import path_cost_m, solve

SIZES = (5, 10, 15, 20, 30, 50)
SOLVERS = (
    "greedy",
    "random",
    "classic-sa",
    "adaptive-sa",
    "greedy+ls",
    "classic-sa+ls",
    "adaptive-sa+ls",
)
EXACT_MAX_K = 15
TARGETS = {  # (method, K): mean gap limit [%], time limit per solve [ms] or None
    ("adaptive-sa", 10): (1.0, None),
    ("adaptive-sa+ls", 20): (0.5, 100.0),
    ("adaptive-sa+ls", 50): (3.0, 100.0),
}


def make_instance(k: int, rng: np.random.Generator, cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    edge = cfg.city.gu_edge_clearance_m
    xy = rng.uniform(edge, [cfg.area.size_x_m - edge, cfg.area.size_y_m - edge], size=(k, 2))
    return np.column_stack([xy, np.zeros(k)]), np.asarray(cfg.uav.start_m, dtype=float)


def lkh_cost_m(users_m: np.ndarray, start_m: np.ndarray) -> float:
    """Open path by LKH: tour over start, users and a dummy E with d(E, start) = 0 and
    d(E, user) = M (huge): the best tour holds E between start and the path's last user,
    so tour = M + open path."""
    import elkai

    pts = np.vstack([start_m, users_m])
    d = np.rint(np.linalg.norm(pts[:, None] - pts[None], axis=2) * 10).astype(np.int64)  # dm
    big = int(d.max()) * len(pts) + 1  # longer than any open path; LKH scales costs by 100
    n = len(pts)
    full = np.full((n + 1, n + 1), big, dtype=np.int64)
    full[:n, :n] = d
    full[n, 0] = full[0, n] = full[n, n] = 0
    tour = elkai.DistanceMatrix(full.tolist()).solve_tsp(runs=10)[:-1]
    tour = np.roll(tour, -tour.index(0)).tolist()
    if tour[1] == n:  # walk away from the dummy
        tour = [0, *tour[1:][::-1]]
    order = np.asarray([t - 1 for t in tour[1:] if t != n])
    return path_cost_m(users_m, start_m, order)


def long_run_cost_m(users_m: np.ndarray, start_m: np.ndarray, seed: int) -> float:
    base = SchedulerConfig()
    iters = 10 * base.iterations
    cfg = replace(base, iterations=iters, cooling=base.cooling ** (base.iterations / iters))
    return solve("adaptive-sa+ls", users_m, start_m, np.random.default_rng(seed), cfg).cost_m


def run_size(k: int, n: int, cfg: Config) -> dict[str, dict[str, float]]:
    costs = {m: [] for m in SOLVERS}
    secs = {m: [] for m in SOLVERS}
    refs = []
    for i in range(n):
        users, start = make_instance(k, np.random.default_rng([k, i]), cfg)
        for m in SOLVERS:
            t0 = time.perf_counter()
            res = solve(m, users, start, np.random.default_rng([k, i, 1]), cfg.scheduler)
            secs[m].append(time.perf_counter() - t0)
            costs[m].append(res.cost_m)
        refs.append(reference_cost_m(k, users, start, i, [c[-1] for c in costs.values()]))
    return summarise(costs, secs, np.asarray(refs))


def reference_cost_m(k, users, start, i, found) -> float:
    if k <= EXACT_MAX_K:
        return solve("exact", users, start, np.random.default_rng(0)).cost_m
    return min(lkh_cost_m(users, start), long_run_cost_m(users, start, i), *found)


def summarise(costs, secs, refs) -> dict[str, dict[str, float]]:
    out = {}
    for m in SOLVERS:
        gap = 100.0 * (np.asarray(costs[m]) / refs - 1.0)
        out[m] = {
            "mean_gap_pct": float(gap.mean()),
            "max_gap_pct": float(gap.max()),
            "mean_ms": 1e3 * float(np.mean(secs[m])),
        }
    return out


def check_targets(results: dict[int, dict]) -> dict[str, dict]:
    checks = {}
    for (m, k), (gap_lim, ms_lim) in TARGETS.items():
        if k not in results:
            continue
        row = results[k][m]
        ok = row["mean_gap_pct"] <= gap_lim and (ms_lim is None or row["mean_ms"] < ms_lim)
        checks[f"{m}@K={k}"] = {"gap_limit_pct": gap_lim, "ms_limit": ms_lim, "met": ok, **row}
    return checks


def print_table(results: dict[int, dict]) -> None:
    print(f"{'K':>3} {'method':<16} {'mean gap %':>10} {'max gap %':>10} {'ms/solve':>9}")
    for k, rows in results.items():
        for m, row in rows.items():
            g, x, t = row["mean_gap_pct"], row["max_gap_pct"], row["mean_ms"]
            print(f"{k:>3} {m:<16} {g:>10.3f} {x:>10.3f} {t:>9.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=50, help="instances per K")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="values of K")
    args = parser.parse_args()
    cfg = Config()
    t0 = time.perf_counter()
    results = {k: run_size(k, args.instances, cfg) for k in args.sizes}
    print_table(results)
    summary = {
        "instances_per_k": args.instances,
        "reference": f"exact (Held-Karp) for K <= {EXACT_MAX_K}, else best of elkai LKH, "
        "a 10x adaptive-sa+ls run and all solvers",
        "results": {str(k): v for k, v in results.items()},
        "targets": check_targets(results),
        "seconds": time.perf_counter() - t0,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
