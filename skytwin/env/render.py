"""Top-view rendering of a mission (the env's ``render_mode="rgb_array"``), drawn with PIL.

The picture (y up, x right): true buildings faint grey, twin-known building cells in
blue shades (darker = taller), the sensing (orange) and communication (green)
footprints, the UAV trail (blue) and the UAV (dark blue dot), GUs as triangles (red
while unserved, green once served) labelled with their place in the schedule (1 =
first), and a status line (slot, altitude, GUs served, averted moves, crashes).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from skytwin.twin.footprint import comm_footprint_radius_m, sensing_radius_m

TRUE_FILL = (226, 226, 226)
TRUE_EDGE = (190, 190, 190)
KNOWN_LIGHT = np.array([170, 200, 235], dtype=float)
KNOWN_DARK = np.array([25, 60, 130], dtype=float)
UNSERVED = (215, 40, 40)
SERVED = (30, 160, 60)
TRAIL = (40, 90, 220)
UAV = (10, 20, 90)
SENSE = (240, 150, 30)
COMM = (60, 170, 90)


class _View:
    """World [m] to pixel mapping; pixel rows grow downward, so y is flipped."""

    def __init__(self, size_x_m: float, size_y_m: float, width_px: int) -> None:
        self.scale = width_px / size_x_m
        self.width = int(width_px)
        self.height = max(1, int(round(size_y_m * self.scale)))

    def px(self, x_m: float, y_m: float) -> tuple[float, float]:
        return x_m * self.scale, self.height - y_m * self.scale


def _known_layer(known_height_m: np.ndarray, height_m: float, view: _View) -> Image.Image:
    """RGBA image of the known building cells, blue shades by height, transparent elsewhere."""
    h = np.asarray(known_height_m, dtype=float).T[::-1]  # rows = y from the top
    frac = np.clip(h / height_m, 0.0, 1.0)[..., None]
    rgb = KNOWN_LIGHT + (KNOWN_DARK - KNOWN_LIGHT) * frac
    alpha = np.where(h > 0.0, 235, 0)[..., None]
    rgba = np.concatenate([rgb, alpha], axis=2).astype(np.uint8)
    return Image.fromarray(rgba, "RGBA").resize((view.width, view.height), Image.NEAREST)


def _draw_true(draw: ImageDraw.ImageDraw, scene: Any, view: _View) -> None:
    for lo, hi in zip(scene.box_min_m, scene.box_max_m, strict=True):
        x0, y1 = view.px(lo[0], lo[1])
        x1, y0 = view.px(hi[0], hi[1])
        draw.rectangle([x0, y0, x1, y1], fill=TRUE_FILL, outline=TRUE_EDGE)


def _circle(draw: ImageDraw.ImageDraw, view: _View, xy_m, radius_m: float, **kw) -> None:
    cx, cy = view.px(xy_m[0], xy_m[1])
    r = radius_m * view.scale
    draw.ellipse([cx - r, cy - r, cx + r, cy + r], **kw)


def _draw_uav(draw: ImageDraw.ImageDraw, sim: Any, view: _View) -> None:
    pos = sim.position_m
    z = float(pos[2])
    radio = sim.cfg.radio
    r_sen = sensing_radius_m(z, radio.beta_sen_rad, radio.footprint)
    _circle(draw, view, pos, r_sen, outline=SENSE, width=1)
    r_com = comm_footprint_radius_m(z, radio.beta_com_rad, radio.footprint)
    _circle(draw, view, pos, r_com, outline=COMM, width=1)
    trail = [view.px(p[0], p[1]) for p in sim.trail_m]
    if len(trail) > 1:
        draw.line(trail, fill=TRAIL, width=2)
    _circle(draw, view, pos, 5.0 / view.scale, fill=UAV)


def _draw_users(draw: ImageDraw.ImageDraw, sim: Any, view: _View) -> None:
    rank = np.empty(len(sim.schedule), dtype=int)
    rank[np.asarray(sim.schedule)] = np.arange(1, len(sim.schedule) + 1)
    for k, user in enumerate(sim.scene.users_m):
        cx, cy = view.px(user[0], user[1])
        colour = SERVED if sim.served[k] else UNSERVED
        draw.polygon([(cx, cy - 6), (cx - 5, cy + 4), (cx + 5, cy + 4)], fill=colour)
        draw.text((cx + 6, cy - 12), str(rank[k]), fill=colour)


def _status(sim: Any) -> str:
    served = int(np.count_nonzero(sim.served))
    return (
        f"t={sim.t}  z={sim.position_m[2]:.0f} m  served {served}/{len(sim.served)}  "
        f"averted {sim.averted_total}  crashes {sim.crashes_total}  [{sim.shield_mode}]"
    )


def render_top_view(sim: Any, width_px: int = 512) -> np.ndarray:
    """Draw the mission state of a ``skytwin.simulator.Simulator`` from above.

    Args:
        sim: the simulator (reads cfg, scene, schedule, served, known_height_m,
            position_m, trail_m, t, averted_total, crashes_total, shield_mode).
        width_px: image width [px]; the height follows the area's aspect ratio.

    Returns:
        (H, W, 3) uint8 RGB image.
    """
    area = sim.cfg.area
    view = _View(area.size_x_m, area.size_y_m, width_px)
    image = Image.new("RGB", (view.width, view.height), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    _draw_true(draw, sim.scene, view)
    layer = _known_layer(sim.known_height_m, area.height_m, view)
    image = Image.alpha_composite(image.convert("RGBA"), layer).convert("RGB")
    draw = ImageDraw.Draw(image)
    _draw_uav(draw, sim, view)
    _draw_users(draw, sim, view)
    draw.text((4, 4), _status(sim), fill=(0, 0, 0))
    return np.asarray(image, dtype=np.uint8)
