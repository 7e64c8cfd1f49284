"""``skytwin evaluate`` and ``skytwin mission``: fly a method, on many cities or one.

Commands of the ``skytwin`` command line (:mod:`skytwin.jobs.cli` registers them on its
app) with the helpers only they use (the method to fly in its shield, printing and
keeping an evaluation, the cities of ``--scenes``), apart from ``cli.py`` so that each
command group is one module.
"""

from __future__ import annotations

from pathlib import Path

import typer

from skytwin.jobs.options import (
    BUILDINGS,
    CONFIG,
    DATA_MBIT,
    OBSTACLE_RATIO,
    SCENES,
    SETS,
    SHIELD,
    SUITE,
    SUITE_GU_DRAWS,
    UAVS,
    USERS,
    _method_or_fail,
    _scene_file,
    config_from,
    fail,
    help_text,
    suite_scene,
    with_uavs,
)
from skytwin.methods import DEFAULT_MISSION_METHOD

_METHOD_HELP = "method (skytwin.methods): " + help_text()


def _with_shield(m, shield: str | None):
    from skytwin.methods import MethodError, with_shield

    try:
        return with_shield(m, shield)
    except MethodError as err:
        fail(str(err))


def _one_torch_thread() -> None:
    """Batch-1 inference of small networks: one thread is fastest and never oversubscribes."""
    from skytwin.threads import one_thread

    one_thread()


def _method_to_fly(name: str, policy: str | None, shield: str | None):
    """``evaluate`` and ``mission``: the method (exit 2 if bad) in its shield, one thread."""
    _one_torch_thread()
    return _with_shield(_method_or_fail(name, policy), shield)


def _mission_seed(seed: int) -> int:
    """A mission city index inside its split (another index would fly another split's city)."""
    from skytwin.seeds import SPLIT_SIZE

    if not 0 <= seed < SPLIT_SIZE:
        fail(f"--seed {seed}: a mission city index must be 0 <= seed < {SPLIT_SIZE}")
    return seed


def _check_out_dir(path: str):
    """Check output folder ``path`` now without making it (made once the input is good)."""
    from skytwin.outputs import OutputPathError, check_dir

    try:
        return check_dir(path)
    except OutputPathError as err:
        fail(str(err))


def evaluate(
    method: str = typer.Option(..., help=_METHOD_HELP),
    policy: str = typer.Option(None, help="policy file (default models/<method>.pt)"),
    seeds: str = typer.Option("0:100", help="held-out scenarios A:B (city seed 10**6 + i)"),
    users: int = USERS,
    buildings: int = BUILDINGS,
    obstacle_ratio: float = OBSTACLE_RATIO,
    data_mbit: float = DATA_MBIT,
    workers: int = typer.Option(None, min=1, help="processes (default: all cores)"),
    json_path: str = typer.Option(None, "--json", help="write the full result here"),
    per_scenario: bool = typer.Option(False, help="print one line per scenario"),
    lower_bound: bool = typer.Option(None, help="add the mission-time lower bound (planners: on)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    shield: str = SHIELD,
    runs: str = typer.Option(
        None, help="all or seeds 0,1,2: fly every shipped run models/<method>/seed-<s>.pt"
    ),
    scenes: list[str] = SCENES,
    gu_seeds: str = typer.Option(None, help="with --scenes: GU draws A:B over each city"),
    uavs: int = UAVS,
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Fly deterministic missions on held-out cities; per-scenario and aggregate metrics.

    Progress goes to stderr (a bar on a terminal, else a line every 10 % or 10 s). Ctrl-C
    prints how many missions were flown, keeps them in <--json stem>.partial.json beside
    --json (marked "partial": true; a finished result at --json is never overwritten) and
    exits 130.
    """
    import json

    from skytwin.jobs.progress import MissionProgress
    from skytwin.outputs import OutputPathError, write_text

    m = _method_to_fly(method, policy, shield)
    base = with_uavs(config_from(config, sets, suite), uavs)
    shipped_scene = suite_scene(suite)
    if not scenes and shipped_scene:  # a suite on a real city: GU draws over it
        scenes, gu_seeds = [shipped_scene], gu_seeds or SUITE_GU_DRAWS
    if gu_seeds and not scenes:
        fail("--gu-seeds needs --scenes (GU draws over the cities of scenario files)")
    files = _scene_paths(scenes) if scenes else None
    scenario = (users, buildings, obstacle_ratio, data_mbit)
    progress = MissionProgress(f"evaluate {m.name}")
    run = (policy, workers, lower_bound, backend, address, progress)
    try:
        if runs is not None:
            result = _evaluation_runs(m, base, scenario, seeds, runs, json_path, run)
        else:
            result = _evaluation(m, base, scenario, seeds, files, gu_seeds, json_path, run)
    except KeyboardInterrupt as stop:
        progress.close()
        _interrupted(m.name, stop, json_path)
    finally:
        progress.close()
    if runs is not None:
        _print_eval(result | {"method": f"{m.name} ({len(result['runs'])} runs, mean)"})
        if json_path:
            _write_json(json_path, result)
        return
    if per_scenario:
        for row in result["scenarios"]:
            typer.echo(json.dumps({k: _rounded(v) for k, v in row.items()}))
    _print_eval(result)
    if json_path:
        try:
            write_text(json_path, json.dumps(result, indent=2) + "\n")
        except OutputPathError as err:
            fail(str(err))


def share_text(x: float) -> str:
    """``x`` as a percentage that never rounds a share short of all to 100 %.

    Nor a share above none to 0 %: 0.995 reads 99.5%, not 100%.
    """
    text = f"{x:.0%}"
    if (text == "100%" and x < 1) or (text == "0%" and x > 0):
        return f"{x:.1%}"
    return text


def _print_eval(result: dict) -> None:
    agg = result["aggregate"]
    time_s = agg.get("mission_time_s_mean")  # over runs: absent when a run completed none
    time_text = f"{time_s:.1f} s" if time_s is not None else "-"
    typer.echo(
        f"{result['method']}: {agg['missions']} missions, completion "
        f"{share_text(agg['completion_rate'])}, crash-free {share_text(agg['crash_free_rate'])}, "
        f"mission time {time_text}, "
        f"served {agg['served_mean']:.2f}, averted {agg['averted_mean']:.2f}, "
        f"crashes {agg['crashes_total']}, path {agg['path_length_m_mean']:.0f} m"
        + (
            f", lower bound {agg['lower_bound_s_mean']:.1f} s"
            if "lower_bound_s_mean" in agg
            else ""
        )
        + (
            f", UAV-UAV crashes {agg['uav_crashes_mean'] * agg['missions']:.0f}, building "
            f"cells known {agg['building_cells_known_share_mean']:.0%}"
            if "uav_crashes_mean" in agg
            else ""
        )
    )


def _interrupted(name: str, stop: KeyboardInterrupt, json_path: str | None) -> None:
    """``evaluate`` stopped by Ctrl-C: keep the missions flown, say so in one line, exit 130."""
    from skytwin.evaluate import EvaluationInterrupted

    partial = stop.partial if isinstance(stop, EvaluationInterrupted) else {}
    text = f"evaluate {name}: {stop}" if partial else f"evaluate {name}: interrupted"
    if partial.get("missions_done") and json_path:
        kept = Path(json_path).with_name(f"{Path(json_path).stem}.partial.json")
        _write_json(str(kept), partial)
        text += f"; the {partial['missions_done']} flown are kept in {kept} (partial)"
    typer.secho(text, fg=typer.colors.YELLOW, err=True)
    raise typer.Exit(code=130)


def _write_json(path: str, result: dict) -> None:
    import json

    from skytwin.outputs import OutputPathError, write_text

    try:
        write_text(path, json.dumps(result, indent=2) + "\n")
    except OutputPathError as err:
        fail(str(err))


def _evaluation_runs(m, base, scenario, seeds, runs, json_path, run) -> dict:
    """``evaluate --runs``: every shipped run of ``m`` on the same cities, or exit 2."""
    from skytwin.config import ConfigError
    from skytwin.evaluate import parse_seeds, scenario_config
    from skytwin.learning.seed_runs import evaluate_runs, parse_runs, run_policies
    from skytwin.methods import MODELS_DIR, MethodError
    from skytwin.outputs import prepare_file

    policy, workers, lower_bound, backend, address, progress = run
    if not m.learned or policy:
        fail(f"--runs flies the shipped runs of a learned method, not {m.name!r} / --policy")
    try:
        if json_path is not None:
            prepare_file(json_path)
        chosen = parse_runs(runs, run_policies(m.name, MODELS_DIR))
        cfg = scenario_config(base, *scenario)
        opts = {"workers": workers, "lower_bound": lower_bound, "backend": backend}
        opts |= {"address": address, "progress": progress}
        return evaluate_runs(m, cfg, parse_seeds(seeds), chosen, **opts)
    except (MethodError, ConfigError, ValueError, RuntimeError) as err:
        fail(str(err))


def _rounded(value):
    """A float to 10 significant digits for printing (63.599999999999994 -> 63.6)."""
    return float(f"{value:.10g}") if isinstance(value, float) else value


def _evaluation(m, base, scenario, seeds, files, gu_seeds, json_path, run) -> dict:
    """The evaluation of ``evaluate`` (held-out cities or scenario files), or exit 2."""
    from skytwin.config import ConfigError
    from skytwin.evaluate import evaluate, evaluate_files, parse_seeds, scenario_config
    from skytwin.methods import MethodError
    from skytwin.outputs import prepare_file
    from skytwin.world.city import SceneGenerationError

    try:
        if json_path is not None:
            prepare_file(json_path)
        cfg = scenario_config(base, *scenario)
        if files:
            draws = parse_seeds(gu_seeds, "--gu-seeds") if gu_seeds else None
            return evaluate_files(m, files, cfg, draws, *run)
        return evaluate(m, cfg, parse_seeds(seeds), *run)
    except (MethodError, SceneGenerationError, ConfigError, ValueError, RuntimeError) as err:
        fail(str(err))


def _scene_paths(items: list[str]) -> list[str]:
    """Scenario files of --scenes: files, every *.json of a folder, shipped names."""
    from pathlib import Path

    from skytwin.scenes.file import SceneFileError, resolve

    out: list[str] = []
    for item in items:
        if Path(item).is_dir():
            found = sorted(str(p) for p in Path(item).glob("*.json"))
            if not found:
                fail(f"--scenes {item!r}: the folder holds no .json scenario file")
            out += found
            continue
        try:
            out.append(str(resolve(item)))
        except SceneFileError as err:
            fail(str(err))
    return out


def mission(
    method: str = typer.Option(DEFAULT_MISSION_METHOD, help=_METHOD_HELP),
    seed: int = typer.Option(
        0, help="mission city index: city seed 2 * 10**6 + seed (not evaluate's 10**6 + i)"
    ),
    out: str = typer.Option("results/mission", help="output folder"),
    animate: bool = typer.Option(False, help="also write mission.gif"),
    html: bool = typer.Option(
        False, help="also write mission.html, the viewer: the mission in 3-D, slot by slot"
    ),
    policy: str = typer.Option(None, help="policy file (default models/<method>.pt)"),
    shield: str = SHIELD,
    scene: str = typer.Option(None, help="fly this scenario file (or shipped scene) instead"),
    uavs: int = UAVS,
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Fly one DT-assisted mission in a fresh city; pictures and metrics.json in --out."""
    from skytwin.jobs.mission import run_mission
    from skytwin.methods import MethodError
    from skytwin.outputs import OutputPathError
    from skytwin.radio.raytrace import RayTracerMissingError
    from skytwin.world.city import SceneGenerationError

    m = _method_to_fly(method, policy, shield)
    _mission_seed(seed)
    cfg = with_uavs(config_from(config, sets, suite), uavs)
    scene_file = _scene_file(scene or suite_scene(suite), cfg)
    _check_out_dir(out)
    try:
        result = run_mission(
            m, seed, out, animate, policy, cfg=cfg, scene_file=scene_file, html=html
        )
    except (MethodError, SceneGenerationError, OutputPathError, ValueError) as err:
        fail(str(err))
    except RayTracerMissingError as err:  # radio.model = raytraced, a map to trace, no extra
        fail(str(err))
    typer.echo(result["summary"])
    typer.echo(f"wrote {', '.join(result['files'])} in {out}")
