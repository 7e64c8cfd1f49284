"""A ray-traced channel: the city's own path gain, from Sionna RT radio maps (issue 40).

What: with ``radio.model = "raytraced"`` the simulator reads each link's large-scale gain
from a radio map instead of a formula. A map belongs to one source (the BS, or a GU at
``GU_HEIGHT_M``) in one city: the path gain from the source to every cell of horizontal
planes at the altitudes ``z_min, z_min + map_layer_m, ...`` up to the band's ceiling,
each cell ``map_cell_m`` wide, computed once by Sionna RT's radio-map solver (line of
sight, specular reflections and diffraction up to ``map_depth`` interactions,
``map_samples`` rays per source and layer; the scene is :mod:`skytwin.radio.raytrace`'s
export: buildings of ITU concrete on ITU medium-dry ground; isotropic antennas). By
reciprocity a GU's map is also the UAV's uplink to it. A UAV's gain is that of its cell,
linear in power between the two layers around its altitude. A cell no ray reached has
its free-space gain where the source sees its centre (a far cell at a grazing angle
catches few rays: a sampling gap, not a shadow; the BS, whose links run far, gets
``map_bs_samples`` rays a layer) and no link otherwise (gain 0: rate 0).

Why per source and content-addressed: the GUs of a scenario file are drawn anew per GU
seed, and the BS is shared by every draw. Each map is cached under a key that hashes
everything that decides it (the buildings' boxes, the area, the source, the carrier and
the map's parameters) in ``$SKYTWIN_RADIOMAPS`` (default
``$XDG_CACHE_HOME/skytwin/radiomaps``, else ``~/.cache/skytwin/radiomaps``), one
``<key>.npz`` each with its parameters, written atomically. A mission whose maps are
cached needs no ray tracer; a missing map is traced (all of a mission's missing sources
together, a layer at a time), which needs the extra ``rt``.

What the maps leave out: a map is a Monte Carlo estimate on cells (the gain is the
cell's mean, not the point's; a cell's edge is ``map_cell_m``), there is no diffuse
scattering or vegetation, and small-scale fading is still drawn by
:mod:`skytwin.radio.fading` with the geometric LoS of the link. Choices where nothing
says: a UAV below the lowest layer reads that layer, above the highest the highest.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.radio.raytrace import GU_HEIGHT_M
from skytwin.world.scene import Scene

FORMAT = 1
"""The cache file's format; a file of another one is traced again."""


def cache_dir() -> Path:
    """Where the maps are cached (see the module docstring)."""
    if os.environ.get("SKYTWIN_RADIOMAPS"):
        return Path(os.environ["SKYTWIN_RADIOMAPS"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "skytwin" / "radiomaps"


def layer_heights_m(cfg: Config) -> np.ndarray:
    """(L,) the map's altitudes [m]: the band's floor up by ``map_layer_m``, its ceiling last."""
    lo, hi, step = cfg.uav.z_min_m, cfg.uav.z_max_m, cfg.radio.map_layer_m
    heights = np.arange(lo, hi, step)
    return np.append(heights, hi) if hi - heights[-1] > 1e-9 else heights


def sources_m(scene: Scene, cfg: Config) -> np.ndarray:
    """(1 + K, 3) a mission's sources: the BS, then each GU at ``GU_HEIGHT_M``."""
    users = np.column_stack([scene.users_m[:, :2], np.full(scene.n_users, GU_HEIGHT_M)])
    return np.vstack([np.asarray(cfg.radio.bs_m, float), users])


def map_params(cfg: Config, bs: bool = False) -> dict[str, Any]:
    """Everything but the city and the source that decides a map (``bs``: the BS's)."""
    r = cfg.radio
    return {
        "format": FORMAT, "carrier_hz": r.carrier_hz, "cell_m": r.map_cell_m,
        "heights_m": layer_heights_m(cfg).tolist(),
        "samples": r.map_bs_samples if bs else r.map_samples,
        "depth": r.map_depth, "size_m": [cfg.area.size_x_m, cfg.area.size_y_m],
    }  # fmt: skip


def city_hash(scene: Scene) -> str:
    """A hash of the buildings' boxes (what the ray tracer sees of the city)."""
    h = hashlib.sha256()
    for a in (scene.box_min_m, scene.box_max_m):
        h.update(np.ascontiguousarray(np.round(np.asarray(a, float), 4)).tobytes())
    return h.hexdigest()


def map_key(city: str, source_m: np.ndarray, params: dict[str, Any]) -> str:
    """The cache key of one source's map in one city."""
    doc = {"city": city, "source_m": np.round(np.asarray(source_m, float), 4).tolist()}
    text = json.dumps(doc | params, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass(frozen=True, eq=False)
class RadioMap:
    """One source's path gain on the layers (see the module docstring).

    Attributes:
        gain: (L, ny, nx) linear path gain (|h|^2 without fading; 0: no ray reached).
        heights_m: (L,) the layers' altitudes [m], increasing.
        cell_m: the cells' edge [m]; cell (i, j) spans x in [j, j + 1) cell_m, y in
            [i, i + 1) cell_m from the area's corner.
    """

    gain: np.ndarray
    heights_m: np.ndarray
    cell_m: float

    def gain_at(self, pos_m: tuple | np.ndarray) -> float:
        """The linear path gain at a UAV position: its cell, linear in power in altitude."""
        _, ny, nx = self.gain.shape
        i = min(max(int(pos_m[1] // self.cell_m), 0), ny - 1)
        j = min(max(int(pos_m[0] // self.cell_m), 0), nx - 1)
        column = self.gain[:, i, j]
        return float(np.interp(pos_m[2], self.heights_m, column))


class RayTracedChannel:
    """A mission's maps: the BS's and each GU's. Shared, never copied (a fork reads the same)."""

    def __init__(self, bs: RadioMap, users: list[RadioMap]) -> None:
        self.bs, self.users = bs, users

    def loss_db(self, pos_m: tuple, k: int) -> np.ndarray:
        """(2,) large-scale losses [dB] at ``pos_m``: the BS-UAV link, the UAV-GU ``k`` link.

        Inf where no ray reached.
        """
        gains = np.array([self.bs.gain_at(pos_m), self.users[k].gain_at(pos_m)])
        with np.errstate(divide="ignore"):
            return -10.0 * np.log10(gains)

    def __deepcopy__(self, memo: dict) -> RayTracedChannel:
        return self


def save_map(path: Path, radio_map: RadioMap, meta: dict[str, Any]) -> Path:
    """Write one map atomically (a temporary file in the same folder, then renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(
                f, gain=radio_map.gain.astype(np.float32), heights_m=radio_map.heights_m,
                cell_m=radio_map.cell_m, meta=json.dumps(meta),
            )  # fmt: skip
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def load_map(path: Path) -> RadioMap | None:
    """A cached map, or None where the file is absent, unreadable or of another format.

    Loaded once a process (the maps are read-only): a mission's simulators, its forks
    and the next missions on the same city share them.
    """
    return _load(str(path), path.stat().st_mtime_ns if path.is_file() else 0)


@functools.lru_cache(maxsize=512)
def _load(path: str, _mtime_ns: int) -> RadioMap | None:
    try:
        with np.load(path) as f:
            if json.loads(str(f["meta"])).get("format") != FORMAT:
                return None
            gain, heights = f["gain"], f["heights_m"]
            cell_m = float(f["cell_m"])
    except (OSError, ValueError, KeyError):
        return None
    gain.setflags(write=False)
    heights.setflags(write=False)
    return RadioMap(gain, heights, cell_m)


def trace_maps(
    scene: Scene, cfg: Config, sources: np.ndarray, samples: int, folder: Path
) -> np.ndarray:
    """(S, L, ny, nx) linear path gains of ``sources`` by Sionna RT (the extra ``rt``).

    ``samples`` rays per source and layer; the clear cells no ray reached are filled
    (:func:`fill_clear_cells`).

    Raises:
        RayTracerMissingError: Sionna RT (or its LLVM) is not installed.
    """
    from skytwin.radio.raytrace import load_traced_scene, write_mitsuba_scene

    size = (cfg.area.size_x_m, cfg.area.size_y_m)
    xml = write_mitsuba_scene(scene, size, folder)
    scene_rt, rt, mi = load_traced_scene(xml, cfg.radio.carrier_hz)
    for i, p in enumerate(np.asarray(sources, float).tolist()):
        scene_rt.add(rt.Transmitter(f"tx{i}", position=mi.Point3f(*p)))
    cell = cfg.radio.map_cell_m
    nx, ny = int(np.ceil(size[0] / cell)), int(np.ceil(size[1] / cell))
    layers = []
    for z in layer_heights_m(cfg):
        rm = rt.RadioMapSolver()(
            scene_rt, center=mi.Point3f(nx * cell / 2, ny * cell / 2, float(z)),
            orientation=mi.Point3f(0.0, 0.0, 0.0), size=mi.Point2f(nx * cell, ny * cell),
            cell_size=mi.Point2f(cell, cell), samples_per_tx=int(samples),
            max_depth=cfg.radio.map_depth, refraction=False, diffraction=True,
        )  # fmt: skip
        gain = np.array(rm.path_gain, dtype=np.float32)  # (S, ny, nx)
        _check_cells(np.array(rm.cell_centers), cell, float(z))
        layers.append(gain)
    gains = np.stack(layers, axis=1)
    heights = layer_heights_m(cfg)
    return np.stack([
        fill_clear_cells(g, s, heights, cell, scene, cfg.radio.carrier_hz)
        for g, s in zip(gains, np.asarray(sources, float), strict=True)
    ])  # fmt: skip


def fill_clear_cells(
    gain: np.ndarray,
    source_m: np.ndarray,
    heights_m: np.ndarray,
    cell_m: float,
    scene: Scene,
    carrier_hz: float,
) -> np.ndarray:
    """``gain`` with the clear cells no ray reached at their free-space gain.

    A clear cell is one whose centre the source sees past every building. A radio map
    counts the rays that cross a cell, so a far cell seen at a grazing angle may catch
    none although its link is clear: a Monte Carlo gap, not a shadow. A cell in a
    building's shadow that no ray reached keeps 0 (no link).
    """
    from skytwin.radio.channel import free_space_loss_db
    from skytwin.world.geometry import line_of_sight

    empty = np.argwhere(gain == 0)  # (E, 3): layer, i, j
    if not len(empty):
        return gain
    centres = np.column_stack([
        (empty[:, 2] + 0.5) * cell_m, (empty[:, 1] + 0.5) * cell_m, heights_m[empty[:, 0]]
    ])  # fmt: skip
    chunks = np.array_split(np.arange(len(empty)), max(1, len(empty) // 4096))
    clear = np.concatenate([
        line_of_sight(source_m, centres[c], scene.box_min_m, scene.box_max_m) for c in chunks
    ])  # fmt: skip
    dist = np.linalg.norm(centres[clear] - source_m, axis=1)
    out = gain.copy()
    lit = empty[clear]
    out[lit[:, 0], lit[:, 1], lit[:, 2]] = 10.0 ** (-free_space_loss_db(dist, carrier_hz) / 10)
    return out


def _check_cells(centers: np.ndarray, cell: float, z: float) -> None:
    """The solver's cell (i, j) is centred at ((j + 0.5) cell, (i + 0.5) cell, z)."""
    ny, nx, _ = centers.shape
    want_x = (np.arange(nx) + 0.5) * cell
    want_y = (np.arange(ny) + 0.5) * cell
    ok = np.allclose(centers[0, :, 0], want_x, atol=1e-3 * cell) and np.allclose(
        centers[:, 0, 1], want_y, atol=1e-3 * cell
    )
    if not ok or not np.allclose(centers[..., 2], z, atol=1e-3):
        raise RuntimeError("Sionna RT's radio map cells are not laid out as expected (x, y)")


def channel_for(scene: Scene, cfg: Config, progress: bool = False) -> RayTracedChannel:
    """The mission's maps, from the cache, tracing (and caching) the missing ones first.

    Raises:
        RayTracerMissingError: a map is missing and Sionna RT is not installed.
    """
    city, sources = city_hash(scene), sources_m(scene, cfg)
    params = [map_params(cfg, bs=i == 0) for i in range(len(sources))]
    keys = [map_key(city, s, p) for s, p in zip(sources, params, strict=True)]
    paths = [cache_dir() / f"{key}.npz" for key in keys]
    maps = [load_map(p) for p in paths]
    for group in ([0], list(range(1, len(sources)))):  # the BS, then the GUs
        missing = [i for i in group if maps[i] is None]
        if not missing:
            continue
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            samples = params[missing[0]]["samples"]
            gains = trace_maps(scene, cfg, sources[missing], samples, Path(tmp))
        seconds = time.perf_counter() - start
        for i, gain in zip(missing, gains, strict=True):
            maps[i] = RadioMap(gain, layer_heights_m(cfg), cfg.radio.map_cell_m)
            meta = params[i] | {"city": city, "source_m": sources[i].tolist()}
            save_map(paths[i], maps[i], meta | {"seconds": seconds / len(missing)})
        if progress:
            print(f"traced {len(missing)} radio maps in {seconds:.0f} s", flush=True)
    return RayTracedChannel(maps[0], maps[1:])
