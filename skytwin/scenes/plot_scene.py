"""``skytwin scene show``: a scenario file's top view (heights, GUs, BS, start) and summary."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from skytwin.scenes.file import SceneFile, building_polygon  # noqa: E402


def summary(sf: SceneFile) -> str:
    """A few lines: where it came from, the area, buildings, heights, GUs, BS, start."""
    lo, hi = sf.boxes()
    heights = np.array([b["height_m"] for b in sf.buildings]) if sf.buildings else np.zeros(1)
    src = sf.source
    kind = src.get("kind", "?")
    origin = f"seed {src['seed']}" if "seed" in src else src.get("file", "")
    lines = [
        f"{sf.path or 'scene'}: {kind} {origin}".rstrip(),
        f"area {sf.area['size_x_m']:g} x {sf.area['size_y_m']:g} x {sf.area['height_m']:g} m, "
        f"grid {sf.area['grid_m']} x {sf.area['grid_n']}",
        f"buildings {len(sf.buildings)} as {len(lo)} boxes (cell {sf.cell_m:g} m), heights "
        f"{heights.min():.1f} / {np.median(heights):.1f} / {heights.max():.1f} m (min/median/max)",
        f"GUs {len(sf.users_m)}, {sf.data_mbit:g} Mbit each; BS {list(sf.bs_m)}; "
        f"UAV start {list(sf.uav_start_m)}",
    ]
    if src.get("moved"):
        moves = ", ".join(f"{k} {v['from_m']} -> {v['to_m']}" for k, v in src["moved"].items())
        lines.append(f"moved off buildings: {moves}")
    if src.get("attribution"):
        lines.append(src["attribution"])
    return "\n".join(lines)


def plot_scene(sf: SceneFile, path: str | Path, title: str = "") -> Path:
    """Top view: footprints coloured by height, their boxes outlined, GUs, BS and start."""
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    vmax = max([b["height_m"] for b in sf.buildings] or [1.0])
    patches, values = [], []
    for b in sf.buildings:
        poly = building_polygon(b)
        patches.append(PolygonPatch(np.asarray(poly.exterior.coords), closed=True))
        values.append(b["height_m"])
    coll = PatchCollection(patches, cmap="viridis", alpha=0.85, edgecolor="none")
    coll.set_array(np.asarray(values))
    coll.set_clim(0.0, vmax)
    ax.add_collection(coll)
    lo, hi = sf.boxes()
    for a, b in zip(lo, hi, strict=True):
        ax.add_patch(Rectangle(a[:2], *(b[:2] - a[:2]), fill=False, lw=0.3, ec="k", alpha=0.5))
    fig.colorbar(coll, ax=ax, label="building height [m]")
    ax.scatter(*sf.users_m.T, marker="o", s=36, c="tab:red", ec="k", label="GUs", zorder=3)
    ax.scatter(*sf.bs_m[:2], marker="^", s=90, c="tab:orange", ec="k", label="BS", zorder=3)
    ax.scatter(*sf.uav_start_m[:2], marker="*", s=140, c="tab:cyan", ec="k", label="start")
    ax.set(xlim=(0, sf.area["size_x_m"]), ylim=(0, sf.area["size_y_m"]), aspect="equal")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title or Path(sf.path or "scene").name)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    if sf.source.get("attribution"):
        fig.text(0.01, 0.01, sf.source["attribution"], fontsize=6, alpha=0.8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
