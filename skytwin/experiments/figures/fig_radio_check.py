"""The radio check's figure: the ray tracer's path gain against the model's, and where.

(a) Every traced link's ray-traced gain against the model's (``skytwin.radio.raytrace``),
LoS and NLoS links (by the geometric test) apart, the diagonal drawn; (b) a top view of
the city with each UAV position coloured by the mean difference (ray tracer - model)
over its UAV-GU links, the buildings as rectangles. Written by ``skytwin radio check``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_check(links: dict, report: dict, path: Path, boxes=None) -> Path:
    """Draw the two panels into ``path`` (``boxes``: the buildings' (lo, hi) corners)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5))
    reached = np.isfinite(links["rt_gain_db"])
    for mask, label, marker in (
        (links["los"] & reached, "LoS (geometry)", "o"),
        (~links["los"] & reached, "NLoS (geometry)", "x"),
    ):
        ax.scatter(links["gain_db"][mask], links["rt_gain_db"][mask], s=10, marker=marker,
                   label=f"{label}: {int(mask.sum())}")  # fmt: skip
    lo = float(np.nanmin(np.concatenate([links["gain_db"], links["rt_gain_db"][reached]])))
    hi = float(np.nanmax(np.concatenate([links["gain_db"], links["rt_gain_db"][reached]])))
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
    ax.set(xlabel=f"model path gain [dB] ({report['radio_model']})",
           ylabel="ray-traced path gain [dB]",
           title=f"LoS agreement {report['los_agreement']:.1%}")  # fmt: skip
    ax.legend(fontsize=8)
    gu = (links["kind"] == "gu") & reached
    diff = links["rt_gain_db"] - links["gain_db"]
    uavs = np.unique(links["uav"][gu])
    mean = [float(np.mean(diff[gu & (links["uav"] == u)])) for u in uavs]
    xy = {u: (links["x_m"][links["uav"] == u][0], links["y_m"][links["uav"] == u][0]) for u in uavs}
    pts = bx.scatter([xy[u][0] for u in uavs], [xy[u][1] for u in uavs], c=mean, cmap="coolwarm",
                     s=40, edgecolors="k")  # fmt: skip
    for lo, hi in zip(*(boxes if boxes is not None else ([], [])), strict=True):
        bx.add_patch(plt.Rectangle(lo[:2], hi[0] - lo[0], hi[1] - lo[1], color="0.75", zorder=0))
    fig.colorbar(pts, ax=bx, label="mean gain difference, ray tracer - model [dB]")
    bx.set(xlabel="x [m]", ylabel="y [m]", aspect="equal",
           title="UAV positions, by their UAV-GU links' difference")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
