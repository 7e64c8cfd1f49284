"""Paper Fig. "path length over iterations": random scheduling, classic SA, the proposed SA.

As in the paper: 10 GUs (``cfg.mission.n_users``), no obstacles, the paper's SA
settings (``cfg.scheduler``). Instance ``i`` is the GU layout of
``scene_from_seed(cfg with 0 buildings, i)`` (uniform on the ground, 10 m from the
edges); every method gets the same instances. For each method and iteration the
figure shows the best path length so far, averaged over the instances (>= 50 in the
full budget, ``budget.scenarios``) with its 95% Student-t confidence band, and the
mean Held-Karp optimum as a dashed line. A second panel shows the gap to each
instance's own optimum [%], which removes the instance-to-instance spread.

Writes ``fig_sa_convergence.csv`` (per iteration: mean and CI half-width of the path
length and of the gap for each method, and the mean optimum) and
``fig_sa_convergence.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skytwin.config import Config
from skytwin.experiments.common import Budget, out_dir, write_csv
from skytwin.scheduling import solve
from skytwin.world.city import scene_from_seed

NAME = "fig_sa_convergence"
METHODS = ("random", "classic-sa", "adaptive-sa")
LABELS = {
    "random": "random scheduling",
    "classic-sa": "classic SA (random start, swap)",
    "adaptive-sa": "proposed SA (greedy start, adaptive operators)",
}
COLORS = {"random": "tab:gray", "classic-sa": "tab:blue", "adaptive-sa": "tab:red"}


def _ci95(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over axis 0 and the Student-t 95% half-width (nan for one instance)."""
    from scipy import stats

    n = x.shape[0]
    if n < 2:
        return x.mean(axis=0), np.full(x.shape[1:], np.nan)
    sem = x.std(axis=0, ddof=1) / np.sqrt(n)
    return x.mean(axis=0), stats.t.ppf(0.975, n - 1) * sem


def histories(cfg: Config, n: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Per method the (n, I) best-so-far histories [m], and the (n,) optima [m]."""
    flat = cfg.override({"city.n_buildings": 0, "city.obstacle_ratio": None})
    start = np.asarray(cfg.uav.start_m, dtype=float)
    hist = {m: [] for m in METHODS}
    optima = []
    for i in range(n):
        users = scene_from_seed(flat, i).users_m
        for j, m in enumerate(METHODS):
            res = solve(m, users, start, np.random.default_rng([i, j]), cfg.scheduler)
            hist[m].append(res.history_m)
        optima.append(solve("exact", users, start, np.random.default_rng(0)).cost_m)
    return {m: np.asarray(h) for m, h in hist.items()}, np.asarray(optima)


def run(
    cfg: Config | None = None,
    out: str | Path | None = None,
    budget: Budget | None = None,
    instances: int | None = None,
) -> dict:
    """Solve the instances with every method; write the CSV and return the curves.

    Args:
        cfg: the configuration (K, SA settings); the paper's by default.
        out: output folder (default ``results/figures``).
        budget: ``budget.scenarios`` instances (50 by default) unless ``instances``.
        instances: number of instances, overriding the budget.
    """
    cfg = cfg or Config()
    n = instances or (budget.scenarios if budget else 50)
    hist, optima = histories(cfg, n)
    curves = {}
    for m, h in hist.items():
        mean, ci = _ci95(h)
        gap, gap_ci = _ci95(100.0 * (h / optima[:, None] - 1.0))
        curves[m] = {"mean_m": mean, "ci95_m": ci, "gap_pct": gap, "gap_ci95_pct": gap_ci}
    results = {"users": cfg.mission.n_users, "instances": n, "curves": curves}
    results["optimum_mean_m"] = float(optima.mean())
    results["final"] = {m: _final(h[:, -1], optima) for m, h in hist.items()}
    write_csv(_rows(results), out_dir(out) / f"{NAME}.csv")
    return results


def _final(cost_m: np.ndarray, optima: np.ndarray) -> dict[str, float]:
    """Summary of the last iteration: mean length, mean gap, share of optimal solves."""
    gap = 100.0 * (cost_m / optima - 1.0)
    solved = float(np.mean(gap < 1e-6))
    return {"mean_m": float(cost_m.mean()), "mean_gap_pct": float(gap.mean()), "optimal": solved}


def _rows(results: dict) -> list[dict]:
    """One CSV row per iteration (1-based)."""
    curves = results["curves"]
    n_iter = len(next(iter(curves.values()))["mean_m"])
    rows = []
    for i in range(n_iter):
        row = {"iteration": i + 1, "optimum_mean_m": round(results["optimum_mean_m"], 3)}
        for m, c in curves.items():
            row.update({f"{m}_{k}": round(float(v[i]), 3) for k, v in c.items()})
        rows.append(row)
    return rows


def plot(results: dict, out: str | Path | None = None) -> Path:
    """Two panels: mean path length with 95% band and the optimum; mean gap to optimum."""
    from skytwin.experiments.figures.plotting import plt, save

    fig, (ax, gx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for m, c in results["curves"].items():
        x = np.arange(1, len(c["mean_m"]) + 1)
        for axis, y, band, floor in (
            (ax, c["mean_m"], c["ci95_m"], -np.inf),
            (gx, c["gap_pct"], c["gap_ci95_pct"], 0.0),  # no tour beats its optimum
        ):
            axis.plot(x, y, color=COLORS[m], label=LABELS[m], lw=1.6)
            low = np.maximum(y - band, floor)
            axis.fill_between(x, low, y + band, color=COLORS[m], alpha=0.2, lw=0)
    ax.axhline(results["optimum_mean_m"], color="k", ls="--", lw=1.2, label="optimum (Held-Karp)")
    gx.axhline(0.0, color="k", ls="--", lw=1.2, label="optimum")
    gx.set_yscale("symlog", linthresh=1.0)
    gx.set_ylim(bottom=0.0)
    ax.set(xlabel="iteration", ylabel="path length [m]")
    gx.set(xlabel="iteration", ylabel="gap to the optimum [%]")
    ax.legend(fontsize=8)
    ax.set_title(f"{results['users']} GUs, no obstacles, mean of {results['instances']}")
    gx.set_title("gap to each instance's optimum (95% CI)")
    return save(fig, out_dir(out) / f"{NAME}.png")


def main() -> None:
    """Make the figure in ``results/figures`` with the paper's settings and 50 instances."""
    results = run(Config(), None, instances=50)
    path = plot(results, None)
    for m, f in results["final"].items():
        print(
            f"{m:12s} final mean {f['mean_m']:8.1f} m  gap {f['mean_gap_pct']:6.2f} %  "
            f"optimal in {100 * f['optimal']:.0f} %"
        )
    print(f"optimum mean {results['optimum_mean_m']:.1f} m; wrote {path} and its CSV")


if __name__ == "__main__":
    main()
