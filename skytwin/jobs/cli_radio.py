"""``skytwin radio check`` and ``radio map``: the model against a ray tracer; traced maps.

Commands of the ``skytwin`` command line over :mod:`skytwin.radio.raytrace` (the optional
extra ``rt``). The options are checked before any work (bad input exits 2 with one line,
:func:`~skytwin.jobs.options.fail`), the output folder too; the report's JSON is the last
line printed.
"""

from __future__ import annotations

import typer

from skytwin.jobs.options import CONFIG, SETS, SUITE, _scene_file, config_from, fail

radio_app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    help="The radio model: checked against a ray tracer (the optional extra rt).",
)
DEFAULT_OUT = "results/reproduce/radio-check"


@radio_app.command("check")
def radio_check(
    scene: str = typer.Option(
        None, help="scenario file or shipped scene (default: generated held-out city --seed)"
    ),
    seed: int = typer.Option(0, min=0, help="held-out city index when no --scene is given"),
    positions: int = typer.Option(20, min=1, help="sampled UAV positions (each: BS + K links)"),
    depth: int = typer.Option(2, min=0, max=6, help="ray tracer's interactions per path"),
    samples: int = typer.Option(100_000, min=1_000, help="ray tracer's samples per source"),
    out: str = typer.Option(None, help=f"output folder (default {DEFAULT_OUT})"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Trace the BS-UAV and UAV-GU links at sampled UAV positions; compare with the model."""
    import json

    import numpy as np

    from skytwin.outputs import OutputPathError, prepare_dir

    cfg = config_from(config, sets, suite)
    scene_file = _scene_file(scene, cfg)
    try:
        folder = prepare_dir(out or DEFAULT_OUT, "--out")
    except OutputPathError as err:
        fail(str(err))
    from skytwin.radio.raytrace import RayTracerMissingError, check, sample_uav_positions

    if scene_file is not None:
        cfg, city, name = scene_file.config(cfg), scene_file.scene(), str(scene)
    else:
        from skytwin.evaluate import heldout_seed
        from skytwin.world.city import scene_from_seed

        city, name = scene_from_seed(cfg, heldout_seed(cfg, seed)), f"held-out city {seed}"
    uavs = sample_uav_positions(city, cfg, positions, np.random.default_rng(seed))
    try:
        result = check(city, cfg, uavs, folder / "scene", max_depth=depth, samples=samples)
    except RayTracerMissingError as err:
        fail(str(err))
    links = result.pop("links")
    result = {"scene": name, **result}
    _write(folder, result, links, (city.box_min_m, city.box_max_m))
    typer.echo(_summary(result))
    typer.echo(json.dumps(result))


def _write(folder, result: dict, links: dict, boxes) -> None:
    """radio_check.json, radio_check_links.csv and radio_check.png in ``folder``."""
    import json

    from skytwin.experiments.common import write_csv
    from skytwin.experiments.figures.fig_radio_check import plot_check

    (folder / "radio_check.json").write_text(json.dumps(result, indent=2) + "\n", "utf-8")
    keys = list(links)
    rows = [{k: links[k][i].item() for k in keys} for i in range(len(links["kind"]))]
    write_csv(rows, folder / "radio_check_links.csv")
    plot_check(links, result, folder / "radio_check.png", boxes)


def _summary(r: dict) -> str:
    def part(name: str) -> str:
        s = r[name]
        if not s["links"]:
            return f"{name}: none"
        return f"{name}: {s['mean_db']:+.1f} dB (5-95 % {s['p5_db']:+.1f} .. {s['p95_db']:+.1f})"

    return (
        f"{r['scene']}: {r['uav_positions']} UAV positions, {r['gu_links']} UAV-GU and "
        f"{r['bs_links']} BS-UAV links in {r['seconds']:.1f} s; LoS agreement "
        f"{r['los_agreement']:.1%}; ray tracer - model: {part('los_gain_diff')}, "
        f"{part('nlos_gain_diff')}, {part('bs_gain_diff')}; NLoS excess over free space "
        f"{part('nlos_excess_db')} against gamma_NLoS {r['gamma_nlos_db']} dB; "
        f"{r['unreached_links']} links no path reached"
    )


@radio_app.command("map")
def radio_map(
    scene: str = typer.Option(..., help="scenario file or shipped scene (its BS and GU draws)"),
    gu_seeds: str = typer.Option("0:10", help="GU draws A:B over the city (as evaluate's)"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Trace and cache the radio maps radio.model = raytraced flies on (the extra rt)."""
    import json
    import time

    from skytwin.evaluate import parse_seeds
    from skytwin.radio.radiomap import cache_dir, channel_for
    from skytwin.radio.raytrace import RayTracerMissingError
    from skytwin.scenes.file import SceneFileError, draw_users

    cfg = config_from(config, [*(sets or []), "radio.model=raytraced"], suite)
    scene_file = _scene_file(scene, cfg)
    try:
        draws = parse_seeds(gu_seeds, "--gu-seeds")
    except ValueError as err:
        fail(str(err))
    before = set(cache_dir().glob("*.npz")) if cache_dir().is_dir() else set()
    start = time.perf_counter()
    for seed in draws:
        try:
            drawn = draw_users(scene_file, cfg, len(scene_file.users_m), seed)
            channel_for(drawn.scene(), drawn.config(cfg), progress=True)
        except (SceneFileError, RayTracerMissingError) as err:
            fail(str(err))
    traced = len(set(cache_dir().glob("*.npz")) - before)
    seconds = round(time.perf_counter() - start, 1)
    result = {"scene": scene, "gu_seeds": gu_seeds, "maps_traced": traced,
              "seconds": seconds, "cache": str(cache_dir())}  # fmt: skip
    typer.echo(json.dumps(result))
