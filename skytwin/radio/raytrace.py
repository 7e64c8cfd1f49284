"""The radio model checked against a ray tracer (Sionna RT) on the same city.

What: a scenario's box buildings are exported as a Mitsuba scene (one PLY mesh of every
building with ITU concrete, the ground as a PLY plane of ITU medium-dry ground), the
BS-UAV and UAV-GU links at sampled UAV positions are traced by Sionna RT's path solver
(line of sight, specular reflections and edge diffraction to ``max_depth``; no
refraction: Sionna's default sends paths through buildings), and every link's ray-traced
path gain (the sum of the paths' powers) and LoS (a path without interactions) are set
against the project's model (``skytwin.radio.channel``: the geometric LoS test and the
large-scale loss of ``radio.model``). Why: the project's claims ("the twin steers towards
LoS links") rest on its channel; a ray tracer on the real geometry is the first
reference a wireless researcher asks for (issue 40).

Needs the optional extra ``rt`` (``pip install 'skytwin[rt]'``: Sionna RT, Mitsuba 3,
Dr.Jit) and, on a CPU, Debian's ``libllvm19`` (Dr.Jit's LLVM backend refuses LLVM 14
and LLVM 15 aborts). Isotropic, vertically polarised single antennas at both ends; the
paper's carrier. Pitfalls met and handled here: ids of meshes and materials must stay
distinct after Sionna strips their ``mesh-``/``mat-`` prefixes; ``mi.Point3f`` takes
Python floats, not numpy ones; shapes are not merged.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from skytwin.config import Config
from skytwin.radio.channel import free_space_loss_db, large_scale_loss_db
from skytwin.world.geometry import line_of_sight
from skytwin.world.scene import Scene

MISSING = (
    "the ray tracer is an optional extra: pip install 'skytwin[rt]' (Sionna RT), and on a "
    "CPU Debian's libllvm19 (apt-get install libllvm19)"
)
GU_HEIGHT_M = 1.5
"""The GU antenna's height above the ground for the ray tracer (the model's GU is at 0)."""
QUADS = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
"""The six faces of a box whose corners are indexed x + 2 y + 4 z."""


class RayTracerMissingError(RuntimeError):
    """Sionna RT (or its LLVM) is not installed; the message says how to install it."""


def boxes_ply(path: Path, lo: np.ndarray, hi: np.ndarray) -> Path:
    """Write boxes (B, 3) corners as one ASCII PLY triangle mesh; the path."""
    verts, faces = [], []
    for a, b in zip(np.asarray(lo, float), np.asarray(hi, float), strict=True):
        base = len(verts)
        verts += [(x, y, z) for z in (a[2], b[2]) for y in (a[1], b[1]) for x in (a[0], b[0])]
        for i, j, k, m in QUADS:
            faces += [(base + i, base + j, base + k), (base + i, base + k, base + m)]
    head = (
        f"ply\nformat ascii 1.0\nelement vertex {len(verts)}\nproperty float x\n"
        f"property float y\nproperty float z\nelement face {len(faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    body = "".join(f"{x:.4f} {y:.4f} {z:.4f}\n" for x, y, z in verts)
    body += "".join(f"3 {i} {j} {k}\n" for i, j, k in faces)
    path.write_text(head + body, encoding="utf-8")
    return path


def write_mitsuba_scene(scene: Scene, size_m: tuple[float, float], folder: Path) -> Path:
    """The city as a Mitsuba scene in ``folder`` (``city.xml`` and its PLY meshes)."""
    folder.mkdir(parents=True, exist_ok=True)
    shapes = []
    if scene.n_buildings:
        boxes_ply(folder / "blocks.ply", scene.box_min_m, scene.box_max_m)
        shapes.append(("mesh-blocks", "blocks.ply", "mat-concrete"))
    x, y = size_m
    boxes_ply(folder / "terrain.ply", [(-10.0, -10.0, -0.1)], [(x + 10.0, y + 10.0, 0.0)])
    shapes.append(("mesh-terrain", "terrain.ply", "mat-soil"))
    xml = [
        '<scene version="2.1.0">',
        '<bsdf type="itu-radio-material" id="mat-concrete"><string name="type" '
        'value="concrete"/><float name="thickness" value="0.2"/></bsdf>',
        '<bsdf type="itu-radio-material" id="mat-soil"><string name="type" '
        'value="medium_dry_ground"/><float name="thickness" value="1.0"/></bsdf>',
    ]
    xml += [
        f'<shape type="ply" id="{sid}"><string name="filename" value="{ply}"/><boolean '
        f'name="face_normals" value="true"/><ref id="{mat}" name="bsdf"/></shape>'
        for sid, ply, mat in shapes
    ]
    path = folder / "city.xml"
    path.write_text("\n".join([*xml, "</scene>"]) + "\n", encoding="utf-8")
    return path


def _sionna() -> Any:
    try:
        import sionna.rt as rt
    except (ImportError, OSError, RuntimeError) as err:
        raise RayTracerMissingError(f"{MISSING} ({type(err).__name__}: {err})") from None
    return rt


def load_traced_scene(xml: Path, carrier_hz: float) -> tuple[Any, Any, Any]:
    """The Sionna RT scene of ``xml`` at ``carrier_hz``, ``sionna.rt`` and ``mitsuba``.

    Isotropic, vertically polarised single antennas at both ends.

    Raises:
        RayTracerMissingError: Sionna RT (or its LLVM) is not installed.
    """
    rt = _sionna()
    import mitsuba as mi

    scene = rt.load_scene(str(xml), merge_shapes=False)
    scene.frequency = float(carrier_hz)
    scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    scene.rx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    return scene, rt, mi


def trace(
    xml: Path,
    tx_m: np.ndarray,
    rx_m: np.ndarray,
    carrier_hz: float,
    max_depth: int = 2,
    samples: int = 100_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Path gain [dB] and LoS of every (rx, tx) pair: two (R, T) arrays.

    The gain is 10 log10 of the summed powers of the paths found (-inf: none found);
    LoS is a valid path with no interaction.
    """
    scene, rt, mi = load_traced_scene(xml, carrier_hz)
    for i, p in enumerate(np.asarray(tx_m, float).tolist()):
        scene.add(rt.Transmitter(f"tx{i}", position=mi.Point3f(*p)))
    for i, p in enumerate(np.asarray(rx_m, float).tolist()):
        scene.add(rt.Receiver(f"rx{i}", position=mi.Point3f(*p)))
    paths = rt.PathSolver()(
        scene, max_depth=max_depth, samples_per_src=samples, los=True,
        specular_reflection=True, diffuse_reflection=False, refraction=False, diffraction=True,
    )  # fmt: skip
    a_re, a_im = paths.a
    a = np.array(a_re)[:, 0, :, 0, :] + 1j * np.array(a_im)[:, 0, :, 0, :]  # (R, T, paths)
    valid = np.array(paths.valid).astype(bool)  # (R, T, paths)
    power = np.where(valid, np.abs(a) ** 2, 0.0).sum(axis=-1)
    inter = np.array(paths.interactions)  # (depth, R, T, paths)
    los = (valid & np.all(inter == 0, axis=0)).any(axis=-1)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(power), los


def sample_uav_positions(scene: Scene, cfg: Config, count: int, rng: np.random.Generator):
    """(count, 3) UAV positions, uniform over the area and the flight band.

    Each lies outside every building grown by the UAV's clearance.
    """
    out: list[list[float]] = []
    area, uav = cfg.area, cfg.uav
    while len(out) < count:
        p = rng.uniform([0.0, 0.0, uav.z_min_m], [area.size_x_m, area.size_y_m, uav.z_max_m])
        lo, hi = scene.box_min_m - uav.clearance_m, scene.box_max_m + uav.clearance_m
        if not np.any(np.all((p >= lo) & (p <= hi), axis=1)):
            out.append(p.tolist())
    return np.array(out)


def _links(scene: Scene, cfg: Config, uavs: np.ndarray) -> dict[str, np.ndarray]:
    """The model's side of every link: (kind, UAV index, distance, height, LoS, gain)."""
    radio, users = cfg.radio, scene.users_m
    kind, idx, dist, los, pos = [], [], [], [], []
    for u, p in enumerate(uavs):
        seen = line_of_sight(p, users, scene.box_min_m, scene.box_max_m)
        kind += ["bs"] + ["gu"] * len(users)
        idx += [u] * (len(users) + 1)
        los += [True, *map(bool, seen)]
        dist += [math.dist(p, radio.bs_m), *(math.dist(p, user) for user in users)]
        pos += [p] * (len(users) + 1)
    d, g_los, xyz = np.array(dist), np.array(los), np.array(pos).reshape(-1, 3)
    gain = -np.asarray(large_scale_loss_db(d, g_los, radio, xyz[:, 2]), float)
    return {"kind": np.array(kind), "uav": np.array(idx), "x_m": xyz[:, 0], "y_m": xyz[:, 1],
            "height_m": xyz[:, 2], "distance_m": d, "los": g_los, "gain_db": gain}  # fmt: skip


def _spread(x: np.ndarray) -> dict[str, float | int | None]:
    x = x[np.isfinite(x)]
    if not len(x):
        return {"links": 0, "mean_db": None, "p5_db": None, "p95_db": None}
    p5, p95 = np.percentile(x, [5, 95])
    return {"links": int(len(x)), "mean_db": float(x.mean()), "p5_db": float(p5),
            "p95_db": float(p95)}  # fmt: skip


def check(scene: Scene, cfg: Config, uavs: np.ndarray, folder: Path, **trace_kw) -> dict:
    """Trace every BS-UAV and UAV-GU link at ``uavs`` and compare with the model.

    Returns the report: link counts, the LoS agreement (the ray tracer's LoS against the
    geometric test, over the UAV-GU links; the BS-UAV links, always LoS in the paper, on
    their own), the gain difference ray tracer - model for LoS and NLoS links (mean, 5 and
    95 %), the NLoS excess over free space the ray tracer implies (against gamma_NLoS),
    the links no path reached, and the seconds taken; plus ``links`` (per-link arrays).
    """
    start = time.perf_counter()
    xml = write_mitsuba_scene(scene, (cfg.area.size_x_m, cfg.area.size_y_m), folder)
    users = np.column_stack([scene.users_m[:, :2], np.full(len(scene.users_m), GU_HEIGHT_M)])
    fc = cfg.radio.carrier_hz
    gu_gain, gu_los = trace(xml, uavs, users, fc, **trace_kw)  # (K, U)
    bs_gain, bs_los = trace(xml, np.array([cfg.radio.bs_m]), uavs, fc, **trace_kw)  # (U, 1)
    links = _links(scene, cfg, uavs)
    rt_gain = np.concatenate([
        np.concatenate([[bs_gain[u, 0]], gu_gain[:, u]]) for u in range(len(uavs))
    ])  # fmt: skip
    rt_los = np.concatenate([
        np.concatenate([[bs_los[u, 0]], gu_los[:, u]]) for u in range(len(uavs))
    ])  # fmt: skip
    links |= {"rt_gain_db": rt_gain, "rt_los": rt_los}
    return report(links, cfg) | {"seconds": time.perf_counter() - start, "links": links}


def report(links: dict[str, np.ndarray], cfg: Config) -> dict[str, Any]:
    """The comparison of :func:`check` from its per-link arrays."""
    gu = links["kind"] == "gu"
    diff = links["rt_gain_db"] - links["gain_db"]
    reached = np.isfinite(links["rt_gain_db"])
    nlos = gu & ~links["los"] & reached
    fspl = np.asarray(free_space_loss_db(links["distance_m"], cfg.radio.carrier_hz), float)
    excess = -links["rt_gain_db"][nlos] - fspl[nlos]
    return {
        "radio_model": cfg.radio.model,
        "uav_positions": int(links["uav"].max() + 1) if len(links["uav"]) else 0,
        "gu_links": int(gu.sum()),
        "bs_links": int((~gu).sum()),
        "los_agreement": float(np.mean(links["rt_los"][gu] == links["los"][gu])),
        "bs_los_share": float(np.mean(links["rt_los"][~gu])) if (~gu).any() else None,
        "los_gain_diff": _spread(diff[gu & links["los"] & reached]),
        "nlos_gain_diff": _spread(diff[nlos]),
        "bs_gain_diff": _spread(diff[~gu & reached]),
        "nlos_excess_db": _spread(excess),
        "gamma_nlos_db": cfg.radio.gamma_nlos_db,
        "unreached_links": int((~reached).sum()),
    }
