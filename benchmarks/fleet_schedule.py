"""Benchmark: the fleet scheduler (min-max open tours) against the exact optimum and OR-Tools.

For N = 2..4 UAVs and K GUs (default 8, 10, 12), ``--instances`` random instances each
(GUs uniform on the 1000 x 1000 m ground, UAVs at the fleet's default starts): the
longest tour of ``skytwin.fleet.assign.assign_min_max`` over the optimum of
``exact_min_max`` (gap), and the same for Google OR-Tools' routing solver (min-max
through a global span cost on the distance dimension, open tours through a free end
depot, guided local search for ``--ortools-s`` seconds), with wall times. OR-Tools is
optional (``pip install ortools``); without it its columns are null.

    python benchmarks/fleet_schedule.py --instances 10

The last line printed is a JSON object: one row per (N, K) with ``gap_mean``,
``gap_max``, ``ms_mean`` (ours), ``exact_ms_mean`` and the ``ortools_*`` figures.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from skytwin.config import Config
from skytwin.fleet.assign import assign_min_max, exact_min_max
from skytwin.fleet.separation import start_positions_m


def ortools_min_max(users_m: np.ndarray, starts_m: np.ndarray, seconds: float) -> float | None:
    """OR-Tools' longest open tour [m] (None when OR-Tools is not installed)."""
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError:
        return None
    n, k = len(starts_m), len(users_m)
    pts = np.vstack([starts_m, users_m])  # nodes: starts 0..n-1, GUs n..n+k-1, end n+k
    scale = 100.0  # centimetres as integers
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    dist = np.zeros((n + k + 1, n + k + 1), dtype=np.int64)
    dist[: n + k, : n + k] = np.round(d * scale)
    dist[:, n + k] = 0  # any node to the free end: 0
    manager = pywrapcp.RoutingIndexManager(n + k + 1, n, list(range(n)), [n + k] * n)
    routing = pywrapcp.RoutingModel(manager)

    def cost(i, j):
        return int(dist[manager.IndexToNode(i), manager.IndexToNode(j)])

    cb = routing.RegisterTransitCallback(cost)
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    routing.AddDimension(cb, 0, int(dist.sum()), True, "distance")
    routing.GetDimensionOrDie("distance").SetGlobalSpanCostCoefficient(100)
    for j in range(n):  # a start is not a GU: other vehicles may not visit it
        for v in range(n):
            if v != j:
                routing.VehicleVar(manager.NodeToIndex(j)).RemoveValue(v)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.FromMilliseconds(int(seconds * 1000))
    sol = routing.SolveWithParameters(params)
    if sol is None:
        return None
    dim = routing.GetDimensionOrDie("distance")
    return max(sol.Value(dim.CumulVar(routing.End(v))) for v in range(n)) / scale


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=10)
    parser.add_argument("--users", type=int, nargs="+", default=[8, 10, 12])
    parser.add_argument("--uavs", type=int, nargs="+", default=[2, 3, 4])
    parser.add_argument("--ortools-s", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = []
    for n in args.uavs:
        starts = start_positions_m(Config().override({"fleet.n_uavs": n}))
        for k in args.users:
            rng = np.random.default_rng([args.seed, n, k])
            gaps, ours_ms, exact_ms, or_gaps, or_ms = [], [], [], [], []
            for i in range(args.instances):
                users = np.column_stack([rng.uniform(0, 1000, (k, 2)), np.zeros(k)])
                t0 = time.perf_counter()
                ours = assign_min_max(users, starts, np.random.default_rng(i)).longest_m
                t1 = time.perf_counter()
                best = exact_min_max(users, starts)
                t2 = time.perf_counter()
                theirs = ortools_min_max(users, starts, args.ortools_s)
                t3 = time.perf_counter()
                gaps.append(ours / best - 1)
                ours_ms.append(1e3 * (t1 - t0))
                exact_ms.append(1e3 * (t2 - t1))
                if theirs is not None:
                    or_gaps.append(theirs / best - 1)
                    or_ms.append(1e3 * (t3 - t2))
            row = {
                "n_uavs": n,
                "users": k,
                "instances": args.instances,
                "gap_mean": float(np.mean(gaps)),
                "gap_max": float(np.max(gaps)),
                "ms_mean": float(np.mean(ours_ms)),
                "exact_ms_mean": float(np.mean(exact_ms)),
                "ortools_gap_mean": float(np.mean(or_gaps)) if or_gaps else None,
                "ortools_gap_max": float(np.max(or_gaps)) if or_gaps else None,
                "ortools_ms_mean": float(np.mean(or_ms)) if or_ms else None,
            }
            print(row, flush=True)
            rows.append(row)
    print(json.dumps({"rows": rows}))


if __name__ == "__main__":
    main()
