"""Smoke test of the SA convergence figure on a tiny budget."""

import csv

from skytwin.config import Config
from skytwin.experiments.figures import fig_sa_convergence


def test_sa_convergence_writes_png_and_csv(tmp_path):
    cfg = Config().override({"scheduler.iterations": 40})
    results = fig_sa_convergence.run(cfg, tmp_path, instances=3)
    png = fig_sa_convergence.plot(results, tmp_path)
    assert png == tmp_path / "fig_sa_convergence.png" and png.stat().st_size > 0
    with open(tmp_path / "fig_sa_convergence.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 40 and rows[-1]["iteration"] == "40"
    for m in fig_sa_convergence.METHODS:
        # a best-so-far curve never rises and never beats the optimum
        mean = [float(r[f"{m}_mean_m"]) for r in rows]
        assert all(b <= a + 1e-6 for a, b in zip(mean, mean[1:], strict=False))
        assert results["final"][m]["mean_m"] >= results["optimum_mean_m"] - 1e-6
