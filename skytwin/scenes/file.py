"""Scenario files: one mission's city, GUs, BS and start as a versioned JSON document.

Schema ``skytwin-scene`` version 1 (docs/design.md section 8)::

    {
      "schema": "skytwin-scene", "version": 1,
      "area": {"size_x_m": 1000, "size_y_m": 1000, "height_m": 150,
               "grid_m": 100, "grid_n": 100},
      "bs_m": [0, 0, 25], "uav_start_m": [10, 10, 20],
      "footprint_cell_m": 10,
      "buildings": [{"box_m": [x0, y0, x1, y1], "height_m": 60.0},
                    {"polygon_m": [[x, y], ...], "holes_m": [[[x, y], ...]],
                     "height_m": 21.0, "id": "way/123"}],
      "users": [{"position_m": [x, y], "data_mbit": 10.0}],
      "source": {"kind": "generator", "seed": 1000000, "config": {...}}
                 | {"kind": "geojson" | "osm", "file": "...", "attribution": "...", ...}
    }

Coordinates are metres in the mission frame (x east, y north, the area's lower-left
corner at the origin). A ``box_m`` building is that exact box; a ``polygon_m`` one
becomes the boxes of :mod:`skytwin.scenes.footprints` on cells of
``footprint_cell_m`` (default: the area's grid cell). Every GU carries its data
volume; the model serves every GU the same volume, so they must agree.

Loading validates everything and names the offending item in a
:class:`SceneFileError`: an unknown schema or version, a building outside the area or
with a height <= 0, a GU outside the area or inside a building, a start or BS inside
a building (the start also within the UAV's clearance of one).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config, to_dict
from skytwin.world.scene import Scene

SCHEMA, VERSION = "skytwin-scene", 1
AREA_KEYS = ("size_x_m", "size_y_m", "height_m", "grid_m", "grid_n")


class SceneFileError(ValueError):
    """A scenario file is unreadable or describes an impossible scenario."""


@dataclass(frozen=True, eq=False)
class SceneFile:
    """One scenario as its file holds it (see the module docstring)."""

    area: dict[str, float]
    bs_m: tuple[float, float, float]
    uav_start_m: tuple[float, float, float]
    buildings: list[dict[str, Any]]
    users_m: np.ndarray
    """(K, 2) GU positions [m]."""
    data_mbit: float
    source: dict[str, Any] = field(default_factory=dict)
    footprint_cell_m: float | None = None
    path: str | None = None
    """The file it was read from (None if made in memory)."""

    @property
    def cell_m(self) -> float:
        """The footprint cell side [m]: the file's, else the area's grid cell (x)."""
        return self.footprint_cell_m or self.area["size_x_m"] / self.area["grid_m"]

    @property
    def seed(self) -> int:
        """The episode seed of a flight of this file: the generator seed, else 0."""
        return int(self.source.get("seed", 0) or 0)

    def config(self, base: Config | None = None, n_users: int | None = None) -> Config:
        """``base`` with this scenario's area, BS, start, K (or ``n_users``) and volume."""
        changes = {f"area.{k}": self.area[k] for k in AREA_KEYS}
        changes |= {
            "radio.bs_m": tuple(self.bs_m),
            "uav.start_m": tuple(self.uav_start_m),
            "mission.n_users": n_users or len(self.users_m),
            "mission.data_mbit": self.data_mbit,
        }
        return (base or Config()).override(changes)

    def boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """(B, 3) lower and upper corners of every building's boxes [m]."""
        from skytwin.scenes.footprints import footprint_boxes

        lo, hi = [np.zeros((0, 3))], [np.zeros((0, 3))]
        for b in self.buildings:
            if "box_m" in b:
                x0, y0, x1, y1 = b["box_m"]
                lo.append(np.array([[x0, y0, 0.0]]))
                hi.append(np.array([[x1, y1, b["height_m"]]]))
            else:
                blo, bhi = footprint_boxes(building_polygon(b), b["height_m"], self.cell_m)
                lo.append(blo)
                hi.append(bhi)
        return np.vstack(lo), np.vstack(hi)

    def scene(self) -> Scene:
        """The world's scene: the buildings' boxes and the GUs at z = 0."""
        lo, hi = self.boxes()
        users = np.column_stack([self.users_m, np.zeros(len(self.users_m))])
        return Scene(lo, hi, users, seed=self.seed)

    def with_users(self, users_m: np.ndarray, seed: int) -> SceneFile:
        """The same city with other GUs (drawn with GU seed ``seed``)."""
        import dataclasses

        source = self.source | {"gu_seed": int(seed)}
        users = np.asarray(users_m, dtype=float)[:, :2]
        return dataclasses.replace(self, users_m=users, source=source)

    def to_json(self) -> dict[str, Any]:
        """The file's JSON document."""
        doc: dict[str, Any] = {
            "schema": SCHEMA,
            "version": VERSION,
            "area": dict(self.area),
            "bs_m": list(self.bs_m),
            "uav_start_m": list(self.uav_start_m),
        }
        if self.footprint_cell_m:
            doc["footprint_cell_m"] = self.footprint_cell_m
        doc["buildings"] = self.buildings
        doc["users"] = [
            {"position_m": [float(x), float(y)], "data_mbit": self.data_mbit}
            for x, y in self.users_m
        ]
        doc["source"] = self.source
        return doc


def building_polygon(building: dict[str, Any]):
    """The shapely footprint of one building of a file."""
    from skytwin.scenes.footprints import polygon

    if "box_m" in building:
        x0, y0, x1, y1 = building["box_m"]
        return polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    return polygon(building["polygon_m"], building.get("holes_m", ()))


def from_scene(scene: Scene, cfg: Config, source: dict[str, Any]) -> SceneFile:
    """The file of a scene of the generator (boxes kept exactly)."""
    buildings = [
        {"box_m": [lo[0], lo[1], hi[0], hi[1]], "height_m": hi[2]}
        for lo, hi in zip(scene.box_min_m.tolist(), scene.box_max_m.tolist(), strict=True)
    ]
    return SceneFile(
        area={k: getattr(cfg.area, k) for k in AREA_KEYS},
        bs_m=tuple(cfg.radio.bs_m),
        uav_start_m=tuple(cfg.uav.start_m),
        buildings=buildings,
        users_m=scene.users_m[:, :2].copy(),
        data_mbit=cfg.mission.data_mbit,
        source=source,
    )


def export_generated(cfg: Config, seed: int) -> SceneFile:
    """The generator's scene of ``seed`` (``scene_from_seed``) as a file."""
    from skytwin.world.city import scene_from_seed

    source = {"kind": "generator", "seed": int(seed), "config": to_dict(cfg)}
    return from_scene(scene_from_seed(cfg, seed), cfg, source)


def save_scene_file(scene_file: SceneFile, path: str | Path) -> Path:
    """Write the file (UTF-8 JSON, indented)."""
    path = Path(path)
    path.write_text(json.dumps(scene_file.to_json(), indent=1) + "\n", encoding="utf-8")
    return path


def draw_users(scene_file: SceneFile, cfg: Config, n_users: int, seed: int) -> SceneFile:
    """The same city with ``n_users`` GUs drawn by the generator's rules from ``seed``."""
    from skytwin.world.city import SceneGenerationError, place_users

    lo, hi = scene_file.boxes()
    cfg = scene_file.config(cfg, n_users)
    try:
        users = place_users(cfg, lo[:, :2], hi[:, :2], np.random.default_rng(seed))
    except SceneGenerationError as err:
        raise SceneFileError(f"GU seed {seed}: {err}") from None
    return scene_file.with_users(users, seed)


def shipped_scenes() -> dict[str, Path]:
    """The scenario files that come with skytwin: name -> path (``scenes/*.json``)."""
    from skytwin.paths import shipped

    return {p.stem: p for p in sorted(shipped("scenes", "SKYTWIN_SCENES").glob("*.json"))}


def resolve(name: str | Path) -> Path:
    """A scenario file's path: ``name`` itself if it exists, else a shipped scene's.

    Raises:
        SceneFileError: neither exists (the shipped names are listed).
    """
    path = Path(name)
    if path.is_file():
        return path
    ours = shipped_scenes()
    if str(name) in ours:
        return ours[str(name)]
    known = ", ".join(ours) or "none"
    raise SceneFileError(f"scenario file {str(name)!r}: no such file or shipped scene ({known})")


# -- reading and validating ------------------------------------------------------------
def load_scene_file(path: str | Path, cfg: Config | None = None) -> SceneFile:
    """Read and validate a scenario file or shipped scene (``cfg``: the UAV clearance).

    Raises:
        SceneFileError: naming the file and what is wrong with it.
    """
    path = resolve(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise SceneFileError(f"scenario file {str(path)!r}: not readable JSON ({err})") from None
    try:
        scene_file = parse(doc, str(path))
        validate(scene_file, cfg or Config())
    except SceneFileError as err:
        raise SceneFileError(f"scenario file {str(path)!r}: {err}") from None
    return scene_file


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneFileError(f"{what} = {value!r} must be a finite number")
    return float(value)


def _point(value: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SceneFileError(f"{what} = {value!r} must be a list of {n} numbers")
    return tuple(_number(v, what) for v in value)


def _table(value: Any, what: str) -> dict:
    if not isinstance(value, dict):
        raise SceneFileError(f"{what} = {_short(value)} must be an object")
    return value


def _items(value: Any, what: str) -> list:
    if not isinstance(value, list):
        raise SceneFileError(f"{what} = {_short(value)} must be a list")
    return value


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def parse(doc: Any, where: str = "<memory>") -> SceneFile:
    """A :class:`SceneFile` from its JSON document (types and schema checked)."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise SceneFileError(f"schema {got!r} is not {SCHEMA!r}")
    if doc.get("version") != VERSION:
        raise SceneFileError(f"unknown schema version {doc.get('version')!r}; known: {VERSION}")
    area = _table(doc.get("area", {}), "area")
    missing = [k for k in AREA_KEYS if k not in area]
    if missing:
        raise SceneFileError(f"area lacks {', '.join(missing)}")
    area = {k: _number(area[k], f"area.{k}") for k in AREA_KEYS}
    for k in ("grid_m", "grid_n"):
        if not float(area[k]).is_integer():
            raise SceneFileError(f"area.{k} = {area[k]} must be a whole number of cells")
        area[k] = int(area[k])
    users = [_table(u, f"users[{i}]") for i, u in enumerate(_items(doc.get("users", []), "users"))]
    if not users:
        raise SceneFileError("no users: a scenario needs at least one GU")
    volumes = {_number(u.get("data_mbit"), f"users[{i}].data_mbit") for i, u in enumerate(users)}
    if len(volumes) != 1:
        raise SceneFileError(
            f"users carry different data volumes {sorted(volumes)} Mbit; the model serves "
            "every GU the same volume (mission.data_mbit)"
        )
    positions = [
        _point(u.get("position_m"), 2, f"users[{i}].position_m") for i, u in enumerate(users)
    ]
    buildings = [
        _building(b, i) for i, b in enumerate(_items(doc.get("buildings", []), "buildings"))
    ]
    cell = doc.get("footprint_cell_m")
    return SceneFile(
        area=area,
        bs_m=_point(doc.get("bs_m"), 3, "bs_m"),
        uav_start_m=_point(doc.get("uav_start_m"), 3, "uav_start_m"),
        buildings=buildings,
        users_m=np.array(positions, dtype=float).reshape(-1, 2),
        data_mbit=volumes.pop(),
        source=dict(_table(doc.get("source") or {}, "source")),
        footprint_cell_m=None if cell is None else _number(cell, "footprint_cell_m"),
        path=where,
    )


def _building(b: Any, i: int) -> dict[str, Any]:
    what = f"building {i}" + (_bid(b) if isinstance(b, dict) else "")
    if not isinstance(b, dict) or ("box_m" in b) == ("polygon_m" in b):
        raise SceneFileError(f"{what} needs exactly one of box_m and polygon_m")
    height = _number(b.get("height_m"), f"{what} height_m")
    if height <= 0:
        raise SceneFileError(f"{what} has height_m = {height}; heights must be > 0")
    out = dict(b) | {"height_m": height}
    if "box_m" in b:
        x0, y0, x1, y1 = _point(b["box_m"], 4, f"{what} box_m")
        if not (x1 > x0 and y1 > y0):
            raise SceneFileError(f"{what} box_m = {b['box_m']} needs x1 > x0 and y1 > y0")
        return out | {"box_m": [x0, y0, x1, y1]}
    rings = [b["polygon_m"], *_items(b.get("holes_m", []), f"{what} holes_m")]
    for ring in rings:
        if not isinstance(ring, list) or len(ring) < 3:
            raise SceneFileError(f"{what}: a ring needs at least 3 points, got {ring!r}")
        for p in ring:
            _point(p, 2, f"{what} vertex")
    poly = building_polygon(out)
    if not poly.is_valid or poly.area <= 0:
        raise SceneFileError(f"{what}: the polygon is not a valid simple polygon of area > 0")
    return out


def validate(sf: SceneFile, cfg: Config) -> None:
    """Check that the scenario can be flown (see the module docstring)."""
    sx, sy, sz = sf.area["size_x_m"], sf.area["size_y_m"], sf.area["height_m"]
    for k in AREA_KEYS:
        if sf.area[k] <= 0:
            raise SceneFileError(f"area.{k} = {sf.area[k]} must be > 0")
    for i, b in enumerate(sf.buildings):
        x0, y0, x1, y1 = building_polygon(b).bounds
        if x0 < 0 or y0 < 0 or x1 > sx or y1 > sy:
            raise SceneFileError(
                f"building {i}{_bid(b)} spans x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m: outside "
                f"the area 0..{sx:g} x 0..{sy:g} m"
            )
    lo, hi = sf.boxes()
    for i, (x, y) in enumerate(sf.users_m):
        if not (0 <= x <= sx and 0 <= y <= sy):
            raise SceneFileError(f"GU {i} at ({x:g}, {y:g}) m is outside the area")
        inside = _inside(np.array([x, y, 0.0]), lo, hi, 0.0)
        if inside is not None:
            raise SceneFileError(f"GU {i} at ({x:g}, {y:g}) m is inside building box {inside}")
    for name, p in (("uav_start_m", sf.uav_start_m), ("bs_m", sf.bs_m)):
        if not (0 <= p[0] <= sx and 0 <= p[1] <= sy and 0 <= p[2] <= sz):
            raise SceneFileError(f"{name} = {list(p)} is outside the area")
    clearance = cfg.uav.clearance_m
    hit = _inside(np.array(sf.uav_start_m), lo, hi, clearance)
    if hit is not None:
        raise SceneFileError(
            f"uav_start_m = {list(sf.uav_start_m)} is inside building box {hit} or within the "
            f"UAV clearance ({clearance:g} m) of it"
        )
    hit = _inside(np.array(sf.bs_m), lo, hi, 0.0)
    if hit is not None:
        raise SceneFileError(f"bs_m = {list(sf.bs_m)} is inside building box {hit}")


def _bid(b: dict) -> str:
    return f" ({b['id']})" if "id" in b else ""


def _inside(p: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin_m: float) -> int | None:
    """Index of the first box strictly within ``margin_m`` of point ``p`` (None if none)."""
    if not len(lo):
        return None
    if margin_m > 0:
        hit = np.all((p >= lo - margin_m) & (p <= hi + margin_m), axis=1)
    else:
        hit = (
            np.all((p > lo) & (p < hi), axis=1)
            if p[2] > 0
            else np.all((p[:2] > lo[:, :2]) & (p[:2] < hi[:, :2]), axis=1)
        )
    idx = np.flatnonzero(hit)
    return int(idx[0]) if len(idx) else None
