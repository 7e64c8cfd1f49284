"""``skytwin scene ...`` and ``skytwin view``: scenario files and the mission viewer.

The ``scene`` sub-app (export a generated city, draw a scenario file, import GeoJSON or
OSM footprints) and ``view`` (the offline page of a flown mission), registered on the
``skytwin`` app by :mod:`skytwin.jobs.cli`, apart from ``cli.py`` so that each command
group is one module.
"""

from __future__ import annotations

from pathlib import Path

import typer

from skytwin.jobs.options import (
    BUILDINGS,
    CONFIG,
    DATA_MBIT,
    OBSTACLE_RATIO,
    SETS,
    USERS,
    _scene_file,
    config_from,
    fail,
)


def view(
    run_dir: str = typer.Argument(..., help="a mission or fleet folder (skytwin mission --out)"),
    out: str = typer.Option(None, help="page to write (default RUN_DIR/mission.html)"),
) -> None:
    """Write the mission viewer of a flown mission: one offline HTML page (skytwin.viewer)."""
    from skytwin.outputs import OutputPathError, prepare_file
    from skytwin.replay import ReplayError, load_replay
    from skytwin.viewer import PAGE_FILE, write_page

    replay_path = _replay_path(run_dir)
    page = Path(out) if out else Path(run_dir) / PAGE_FILE
    _check_page(page)
    try:
        replay = load_replay(replay_path)
        write_page(replay, prepare_file(page, "--out"))
    except (ReplayError, OutputPathError) as err:
        fail(str(err))
    typer.echo(f"wrote {page} ({replay.n_slots} slots, {replay.n_uavs} UAV(s))")


def _replay_path(run_dir: str) -> Path:
    """The ``replay.npz`` of mission folder ``run_dir``, or exit 2 naming what was expected."""
    from skytwin.replay import REPLAY_FILE

    folder = Path(run_dir)
    expected = f"a mission folder holding {REPLAY_FILE} (written by skytwin mission --out)"
    if not folder.is_dir():
        what = "is a file" if folder.exists() else "no such folder"
        fail(f"RUN_DIR {run_dir!r}: {what}; expected {expected}")
    if not (folder / REPLAY_FILE).is_file():
        fail(f"RUN_DIR {run_dir!r} is not a mission folder: no {REPLAY_FILE}; expected {expected}")
    return folder / REPLAY_FILE


def _check_page(page: Path) -> None:
    """The page's path can be written (not a folder, its folder creatable), or exit 2."""
    from skytwin.outputs import OutputPathError, check_dir

    if page.is_dir():
        fail(f"--out {str(page)!r} is a folder; give a file name")
    try:
        check_dir(page.parent, "--out folder")
    except OutputPathError as err:
        fail(str(err))


scene_app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Scenario files: export a generated city, draw one, import real footprints.",
)


def _out_file(path: str, new: bool = True):
    """File ``path`` of --out, checked now (``new``: it must not exist), or exit 2."""
    from skytwin.outputs import OutputPathError, prepare_file

    try:
        return prepare_file(path, "--out", new)
    except OutputPathError as err:
        fail(str(err))


@scene_app.command("export")
def scene_export(
    seed: int = typer.Option(..., help="generator seed (held-out city i: 10**6 + i)"),
    out: str = typer.Option(..., help="scenario file to write (.json)"),
    users: int = USERS,
    buildings: int = BUILDINGS,
    obstacle_ratio: float = OBSTACLE_RATIO,
    data_mbit: float = DATA_MBIT,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Write the generator's city and GUs of --seed as a scenario file."""
    from skytwin.evaluate import scenario_config
    from skytwin.scenes.file import export_generated, save_scene_file
    from skytwin.world.city import SceneGenerationError

    base = config_from(config, sets)
    path = _out_file(out)
    try:
        cfg = scenario_config(base, users, buildings, obstacle_ratio, data_mbit)
        scene_file = export_generated(cfg, seed)
    except (SceneGenerationError, ValueError) as err:
        fail(str(err))
    save_scene_file(scene_file, path)
    typer.echo(
        f"wrote {path}: {len(scene_file.buildings)} buildings, {len(scene_file.users_m)} GUs"
    )


@scene_app.command("show")
def scene_show(
    file: str = typer.Argument(..., help="scenario file or shipped scene name"),
    out: str = typer.Option(None, help="picture to write (default: <name>.png here)"),
) -> None:
    """Draw a scenario file (top view, heights, GUs, BS, start) and print its summary."""
    from pathlib import Path

    from skytwin.scenes.plot_scene import plot_scene, summary

    scene_file = _scene_file(file)
    path = _out_file(out or f"{Path(scene_file.path).stem}.png", new=False)
    typer.echo(summary(scene_file))
    typer.echo(f"wrote {plot_scene(scene_file, path)}")


_ORIGIN_HELP = "window's lower-left corner X Y [m, local frame] (default: centred)"


def _import(kind: str, file: str, out: str, opts: dict, cfg) -> None:
    """Import footprints of ``kind`` (geojson or osm) into scenario file ``out``."""
    from pathlib import Path

    from skytwin.scenes.file import SceneFileError, save_scene_file
    from skytwin.scenes.geojson import ImportOptions, import_features, read_geojson
    from skytwin.scenes.plot_scene import summary

    path = _out_file(out)
    try:
        if kind == "osm":
            from skytwin.scenes.osm import ATTRIBUTION, read_osm_buildings

            features = read_osm_buildings(file)
            opts["attribution"] = opts.get("attribution") or ATTRIBUTION
        else:
            features = read_geojson(file)
        options = ImportOptions(**{k: v for k, v in opts.items() if v is not None})
        source = {"kind": kind, "file": Path(file).name}
        scene_file = import_features(features, cfg, options, source)
    except (SceneFileError, ValueError) as err:
        fail(str(err))
    save_scene_file(scene_file, path)
    typer.echo(summary(scene_file))
    typer.echo(f"wrote {path}")


def _import_options(origin, size, crs, reference, users, gu_seed, attribution, cell_m) -> dict:
    if users is not None and users < 1:
        fail(f"--users must be at least 1, got {users}")
    if cell_m is not None and cell_m <= 0:
        fail(f"--cell-m must be > 0, got {cell_m}")
    return {
        "origin": tuple(origin) if origin else None,
        "size": tuple(size),
        "crs": crs,
        "reference": tuple(reference) if reference else None,
        "n_users": users,
        "gu_seed": gu_seed,
        "attribution": attribution,
        "footprint_cell_m": cell_m,
    }


@scene_app.command("import-geojson")
def scene_import_geojson(
    file: str = typer.Argument(..., help="GeoJSON file of building footprints (and points)"),
    out: str = typer.Option(..., help="scenario file to write (.json)"),
    origin: tuple[float, float] = typer.Option(None, help=_ORIGIN_HELP),
    size: tuple[float, float] = typer.Option((1000.0, 1000.0), help="window W H [m]"),
    crs: str = typer.Option("auto", help="auto, lonlat (projected with pyproj) or metric"),
    reference: tuple[float, float] = typer.Option(None, help="LON LAT of the local frame"),
    users: int = typer.Option(None, help="GUs to draw if the file has none (default 10)"),
    gu_seed: int = typer.Option(0, help="seed of the GU draw"),
    attribution: str = typer.Option(None, help="attribution the data's licence asks for"),
    cell_m: float = typer.Option(None, help="footprint cell [m] (default: the grid cell)"),
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Make a scenario file from GeoJSON building footprints."""
    cfg = config_from(config, sets)
    opts = _import_options(origin, size, crs, reference, users, gu_seed, attribution, cell_m)
    _import("geojson", file, out, opts, cfg)


@scene_app.command("import-osm")
def scene_import_osm(
    file: str = typer.Argument(..., help="OpenStreetMap extract (.osm.pbf or .osm)"),
    out: str = typer.Option(..., help="scenario file to write (.json)"),
    origin: tuple[float, float] = typer.Option(None, help=_ORIGIN_HELP),
    size: tuple[float, float] = typer.Option((1000.0, 1000.0), help="window W H [m]"),
    reference: tuple[float, float] = typer.Option(None, help="LON LAT of the local frame"),
    users: int = typer.Option(None, help="GUs to draw (default 10)"),
    gu_seed: int = typer.Option(0, help="seed of the GU draw"),
    cell_m: float = typer.Option(None, help="footprint cell [m] (default: the grid cell)"),
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Make a scenario file from the buildings of an OSM extract (needs skytwin[osm])."""
    cfg = config_from(config, sets)
    opts = _import_options(origin, size, "lonlat", reference, users, gu_seed, None, cell_m)
    _import("osm", file, out, opts, cfg)
