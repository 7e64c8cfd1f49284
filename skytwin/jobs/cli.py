"""The ``skytwin`` command line. Each command is a thin wrapper over a library call.

Bad input (an unknown method, an impossible scenario, a missing policy file, an output
path that cannot be written, a bad config or override) exits with code 2 and a one-line
message naming the value and what is allowed, before any work. Every command that
builds a scenario takes ``--config FILE.toml`` and repeatable ``--set section.field=value``.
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
    config_from,
    fail,
    suite_scene,
    with_uavs,
)
from skytwin.methods import DEFAULT_MISSION_METHOD, help_text

HELP = "The skytwin command line: DT-assisted UAV trajectory design (run, train, evaluate, plot)."
app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help=HELP,
    rich_markup_mode=None,  # help texts hold literal brackets: skytwin[osm], units [m]
)


@app.command()
def version() -> None:
    """Print the skytwin version."""
    from skytwin import __version__

    typer.echo(__version__)


def _version_flag(value: bool) -> None:
    if value:
        version()
        raise typer.Exit()


@app.callback()
def _main(
    show_version: bool = typer.Option(
        False, "--version", callback=_version_flag, is_eager=True, help="print the version"
    ),
) -> None:
    """The skytwin command line: DT-assisted UAV trajectory design (run, train, evaluate)."""
    import warnings

    shown: set[str] = set()

    def one_line(message, category, filename, lineno, file=None, line=None) -> None:
        if str(message) not in shown:  # once per run, wherever it was raised
            shown.add(str(message))
            typer.secho(f"warning: {message}", fg=typer.colors.YELLOW, err=True)

    warnings.showwarning = one_line


@app.command()
def schedule(
    users: int = typer.Option(10, help="number of GUs K (>= 1)"),
    seed: int = typer.Option(0, help="scenario seed (GU positions of scene_from_seed)"),
    method: str = typer.Option(
        "adaptive-sa", help="greedy, random, classic-sa, adaptive-sa, exact, each with +ls"
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Order the GUs of one scenario (the paper's Algorithm 1 by default)."""
    import json
    import time

    import numpy as np

    from skytwin.config import Config
    from skytwin.scheduling import SOLVERS, solve
    from skytwin.world.city import scene_from_seed

    if method not in SOLVERS:
        fail(f"unknown --method {method!r}; allowed: {', '.join(SOLVERS)}")
    if users < 1:
        fail(f"--users must be at least 1, got {users}")
    try:
        cfg = Config().override({"mission.n_users": users})
        users_m = scene_from_seed(cfg, seed).users_m  # a schedule ignores the buildings
        t0 = time.perf_counter()
        res = solve(method, users_m, np.asarray(cfg.uav.start_m), np.random.default_rng(seed))
        seconds = time.perf_counter() - t0
    except ValueError as err:  # ConfigError, SceneGenerationError, exact with K > 16
        fail(str(err))
    order = res.order.tolist()
    if as_json:
        out = {"method": res.method, "users": users, "seed": seed, "order": order}
        typer.echo(json.dumps({**out, "cost_m": res.cost_m, "seconds": seconds}))
        return
    typer.echo(f"method: {res.method}  users: {users}  seed: {seed}")
    typer.echo("order: " + " ".join(map(str, order)))
    typer.echo(f"cost: {res.cost_m:.1f} m\ntime: {1e3 * seconds:.2f} ms")


_LEARNED_HELP = "learned method (skytwin.methods): " + help_text(("learned",))


def _out_dir(path: str | None, option: str = "--out"):
    """Create output folder ``path`` now (None: nothing to check), or exit 2."""
    from skytwin.outputs import OutputPathError, prepare_dir

    if path is None:
        return None
    try:
        return prepare_dir(path, option)
    except OutputPathError as err:
        fail(str(err))


def _check_out_dir(path: str):
    """Check output folder ``path`` now without making it (made once the input is good)."""
    from skytwin.outputs import OutputPathError, check_dir

    try:
        return check_dir(path)
    except OutputPathError as err:
        fail(str(err))


def _with_shield(m, shield: str | None):
    from skytwin.methods import MethodError, with_shield

    try:
        return with_shield(m, shield)
    except MethodError as err:
        fail(str(err))


_METHOD_HELP = "method (skytwin.methods): " + help_text()


def _one_torch_thread() -> None:
    """Batch-1 inference of small networks: one thread is fastest and never oversubscribes."""
    from skytwin.threads import one_thread

    one_thread()


def _method_or_fail(name: str, policy: str | None = None):
    """The registry entry ``name`` (exit 2 if unknown; ``policy`` only for learned ones)."""
    from skytwin.methods import MethodError, get_method

    try:
        m = get_method(name)
    except MethodError as err:
        fail(str(err))
    if policy is not None and not m.learned:
        fail(f"--policy {policy!r}: {name!r} is a {m.kind} method and flies no policy file")
    return m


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


@app.command()
def train(
    method: str = typer.Option("dt-td3", help=_LEARNED_HELP),
    preset: str = typer.Option(
        None,
        help="network preset: compact, compact-loc, compact-v1, mlp, paper (default: the method's)",
    ),
    steps: int = typer.Option(100_000, min=1, help="environment steps in total"),
    seed: int = typer.Option(0, help="training seed (agent, env rng, scenes)"),
    out: str = typer.Option(None, help="run folder (default runs/<method>)"),
    resume: bool = typer.Option(False, help="continue the run in --out from its checkpoint"),
    allow_changes: bool = typer.Option(
        False, help="with --resume: accept another --seed or config (recorded)"
    ),
    train_freq: int = typer.Option(1, min=1, help="env steps per gradient update"),
    envs: int = typer.Option(
        1, help="missions stepped together (batched env; > 1: batch 1024, utd 0.25)"
    ),
    utd: float = typer.Option(
        None,
        help="gradient updates per env step, summed over --envs (default 1 / --train-freq;"
        " 0.25 with --envs > 1)",
    ),
    buffer_size: int = typer.Option(None, min=1, help="replay capacity (default 300 000)"),
    learning_starts: int = typer.Option(None, min=0, help="random steps first (default 5000)"),
    batch_size: int = typer.Option(None, help="mini-batch (default 256; 1024 with --envs > 1)"),
    max_minutes: float = typer.Option(None, help="stop cleanly after this wall time (> 0)"),
    eval_every: int = typer.Option(20, min=1, help="episodes between evaluations"),
    checkpoint_every: int = typer.Option(10, min=1, help="episodes between checkpoints"),
    threads: int = typer.Option(1, min=1, help="torch threads"),
    compile_networks: bool = typer.Option(
        False, "--compile", help="torch.compile the networks (rounded differently; may not pay)"
    ),
    seeds: str = typer.Option(
        None, help="one run per seed A:B into OUT/seed-<s>, side by side (instead of --seed)"
    ),
    backend: str = typer.Option("local", help="with --seeds: local (process pool) or ray"),
    workers: int = typer.Option(None, min=1, help="with --seeds: runs at once (default: cores)"),
    address: str = typer.Option(None, help="with --seeds: Ray cluster address"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Train a learned method on freshly generated cities; writes policy.pt and policy.json."""
    from skytwin.config import ConfigError
    from skytwin.learning.method_run import (
        RunSpec,
        TrainingError,
        TrainingInterruptedError,
        outcome,
        train_method,
    )

    m = _method_or_fail(method)
    if not m.learned:
        fail(f"method {method!r} is a {m.kind} method; it needs no training")
    out = _run_folder(out, m.name)
    try:
        spec = RunSpec(
            steps=steps,
            seed=seed,
            preset=preset or m.preset,
            train_freq=train_freq,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            max_minutes=max_minutes,
            eval_every=eval_every,
            checkpoint_every=checkpoint_every,
            threads=threads,
            compile_networks=compile_networks,
            envs=envs,
            utd=utd,
        )
    except ValueError as err:  # a --max-minutes, --envs or --utd that cannot run
        fail(str(err))
    cfg = config_from(config, sets, suite)
    if seeds is not None:
        where = (backend, workers, address)
        _train_seeds(m, spec, seeds, out, cfg, resume, where)
        return
    try:
        record = train_method(m, spec, out, resume=resume, cfg=cfg, allow_changes=allow_changes)
    except TrainingInterruptedError as err:
        typer.secho(str(err), fg=typer.colors.YELLOW, err=True)
        raise typer.Exit(code=130) from None
    except (TrainingError, ConfigError, ValueError, OSError) as err:
        fail(str(err))
    typer.echo(outcome(record, out))


def _run_folder(out: str | None, method: str) -> str:
    """``train --out``: the run folder (default runs/<method>); an empty one is exit 2."""
    from skytwin.outputs import OutputPathError, named

    if out is None:
        return f"runs/{method}"
    try:
        named(out)
    except OutputPathError as err:
        fail(str(err))
    return out


def _train_seeds(m, spec, seeds: str, out: str, cfg, resume: bool, where: tuple) -> None:
    """``train --seeds``: one run per seed side by side, then the summary (or exit 2)."""
    import json

    from skytwin.config import ConfigError
    from skytwin.evaluate import parse_seeds
    from skytwin.learning.method_run import TrainingError, check_steps
    from skytwin.learning.seed_runs import train_seeds

    try:
        chosen = parse_seeds(seeds, "--seeds")
        if not resume:
            check_steps(m, spec, cfg, None, Path(out))
        summary = train_seeds(m, spec, chosen, out, cfg, resume, *where)
    except (TrainingError, ConfigError, ValueError, OSError, RuntimeError) as err:
        fail(str(err))
    typer.echo(json.dumps(summary))


def _print_eval(result: dict) -> None:
    agg = result["aggregate"]
    time_s = agg.get("mission_time_s_mean")  # over runs: absent when a run completed none
    time_text = f"{time_s:.1f} s" if time_s is not None else "-"
    typer.echo(
        f"{result['method']}: {agg['missions']} missions, completion {agg['completion_rate']:.0%}, "
        f"crash-free {agg['crash_free_rate']:.0%}, mission time {time_text}, "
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


@app.command()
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
        if json_path:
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
        if json_path:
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


@app.command()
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
    typer.echo(result["summary"])
    typer.echo(f"wrote {', '.join(result['files'])} in {out}")


@app.command()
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
app.add_typer(scene_app, name="scene")


def _scene_file(name: str | None, cfg=None):
    """The scenario file ``name`` (a path or a shipped scene), or exit 2; None: None."""
    from skytwin.scenes.file import SceneFileError, load_scene_file

    if name is None:
        return None
    try:
        return load_scene_file(name, cfg)
    except SceneFileError as err:
        fail(str(err))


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


@app.command()
def suites(
    cities: int = typer.Option(20, min=1, help="held-out cities (or GU draws) per suite"),
    measure: bool = typer.Option(
        False, help="fly the fixed rule and the oracle now and keep the times (minutes)"
    ),
    only: str = typer.Option(None, help="comma-separated suites (default: all)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """List the scenario suites with their measured difficulty."""
    import json

    from skytwin.outputs import write_text
    from skytwin.paths import results_dir, shipped
    from skytwin.suites import SuiteError, load_suite, suite_names
    from skytwin.suites.difficulty import geometry, load_measured, measured_path
    from skytwin.suites.difficulty import measure as fly

    names = [n.strip() for n in only.split(",")] if only else list(suite_names())
    try:
        chosen = [load_suite(n) for n in names]
    except SuiteError as err:
        fail(str(err))
    rows = {}
    for suite in chosen:
        draws = min(cities, SCENE_SUITE_DRAWS) if suite.scene else cities
        row = {"description": suite.description, "sources": list(suite.sources)}
        row |= geometry(suite.config, draws, suite.scene)
        if measure:
            times = fly(suite.config, cities, suite.scene)
            write_text(measured_path(results_dir(), suite.name), json.dumps(times, indent=2) + "\n")
        row["measured"] = load_measured(results_dir(), suite.name) or load_measured(
            shipped("results"), suite.name
        )
        rows[suite.name] = row
    if as_json:
        typer.echo(json.dumps(rows))
        return
    for name, row in rows.items():
        typer.echo(_suite_line(name, row))


SCENE_SUITE_DRAWS = 5
"""GU draws the geometry of a suite on a shipped scene is listed over (loading is slow)."""


def _suite_line(name: str, row: dict) -> str:
    """One suite as text: description, geometry, measured times."""
    text = (
        f"{name}: {row['description']}\n  buildings above the ceiling "
        f"{row['above_ceiling_share']:.0%}, schedule legs meeting one "
        f"{row['legs_blocked_share']:.0%} ({row['cities']} cities)"
    )
    m = row["measured"]
    if not m:
        return text + "\n  mission times: not measured (skytwin suites --measure)"
    from skytwin.suites.difficulty import FIXED_RULE, ORACLE

    def part(method: str) -> str:
        r = m[method]
        t = r["mission_time_s_mean"]
        return f"{method} {t:.1f} s ({r['completion_rate']:.0%})" if t else f"{method} -"

    ratio = ""
    if m[FIXED_RULE]["mission_time_s_mean"] and m[ORACLE]["mission_time_s_mean"]:
        ratio = f", {m[FIXED_RULE]['mission_time_s_mean'] / m[ORACLE]['mission_time_s_mean']:.2f} x"
    return text + f"\n  {part(FIXED_RULE)}, {part(ORACLE)}{ratio} ({m['cities']} cities)"


METHOD_AXES = (
    "algo", "planner", "shield", "state", "frame", "preset", "substitute", "boundary",
    "footprint", "reward", "action", "rule", "teacher", "residual", "train_obstacle_ratio",
    "one_change",
)  # fmt: skip
"""The fields of :class:`skytwin.methods.Method` that ``skytwin methods`` shows as axes."""


@app.command("methods")
def methods_command(
    tag: str = typer.Option(
        None, help="only the methods with this tag: paper, one-change, recommended, ..."
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """List every registered method: kind, tags, axes and its shipped runs."""
    import json

    from skytwin.methods import METHODS, MODELS_DIR, MethodError, tagged

    try:
        names = tagged(tag) if tag is not None else list(METHODS)
    except MethodError as err:
        fail(str(err))
    rows = {name: _method_row(METHODS[name], MODELS_DIR) for name in names}
    if as_json:
        typer.echo(json.dumps(rows))
        return
    _print_methods(rows)


def _method_row(m, models: Path) -> dict:
    """One method as data: kind, tags, its axes, and its shipped policy and runs."""
    from skytwin.learning.seed_runs import run_policies

    row = {"kind": m.kind, "tags": list(m.tags), "description": m.description}
    for axis in METHOD_AXES:
        value = getattr(m, axis)
        row[axis] = list(value) if isinstance(value, tuple) else value
    row["shipped"] = (models / f"{m.name}.pt").is_file()  # models/<name>.pt
    row["runs"] = len(run_policies(m.name, models))  # models/<name>/seed-*.pt
    return row


def _print_methods(rows: dict[str, dict]) -> None:
    """The rows of ``skytwin methods`` as one table (rich), wide when piped."""
    from rich.console import Console
    from rich.table import Table

    def cell(value) -> str:
        if value is None or value is False:
            return "-"
        if value is True:
            return "yes"
        if isinstance(value, list):
            return ", ".join(str(v) for v in value) or "-"
        return str(value)

    unused = {  # the defaults an axis keeps where it means nothing, as in docs/concepts.md
        "preset": lambda row: row["kind"] != "learned",
        "state": lambda row: row["kind"] == "planner",
        "frame": lambda row: row["kind"] == "planner",
    }
    table_rows = {
        name: row | {a: None for a, skip in unused.items() if skip(row)}
        for name, row in rows.items()
    }
    shown = [
        a
        for a in METHOD_AXES
        if a != "one_change"  # the tag says it; the text is in --json
        and any(row[a] not in (None, False) for row in table_rows.values())
    ]
    table = Table(
        title=f"{len(rows)} methods; policy: <models>/<name>.pt shipped, runs: "
        "<models>/<name>/seed-*.pt (--json: every field)",
        title_justify="left",
    )
    for column in ("method", "kind", "tags", *shown, "policy", "runs"):
        table.add_column(column, no_wrap=column == "method")
    for name, row in table_rows.items():
        axes = (cell(row[a]) for a in shown)
        table.add_row(name, row["kind"], cell(row["tags"]), *axes, cell(row["shipped"]),
                      str(row["runs"]))  # fmt: skip
    console = Console()
    if not console.is_terminal:  # a pipe or a file: one row a line, not wrapped at 80
        console = Console(width=400)
    console.print(table)


def _experiments():
    """The figure registry (``skytwin.experiments``)."""
    from skytwin.experiments import registry

    return registry


def _budget(
    scenarios,
    points,
    backend,
    workers,
    address,
    models=None,
    logs=None,
    methods=None,
    showcase=None,
):
    from skytwin.experiments.common import TRAIN_DIR, Budget, policies_in

    chosen = tuple(m.strip() for m in methods.split(",")) if methods else None
    for name in (*(chosen or ()), *([showcase] if showcase else [])):
        _method_or_fail(name)
    try:
        return Budget(
            scenarios,
            points,
            methods=chosen,
            backend=backend,
            workers=workers,
            address=address,
            policies=policies_in(models),
            train_dir=logs or TRAIN_DIR,
            **({"showcase": showcase} if showcase else {}),
        )
    except ValueError as err:
        fail(str(err))


def _figure_help() -> str:
    from skytwin.experiments.registry import FIGURES

    return ", ".join(FIGURES) + " (a fig_ prefix is fine)"


_FIGURE_HELP = _figure_help()


@app.command()
def figure(
    name: str = typer.Argument(..., help=_FIGURE_HELP),
    out: str = typer.Option(
        None, help="output folder (default results/reproduce; results/figures: the committed)"
    ),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: the whole grid)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    models: str = typer.Option(None, help="folder of <method>.pt (default: models/)"),
    logs: str = typer.Option(None, help="folder of training logs <method>.csv (results/train)"),
    methods: str = typer.Option(None, help="comma-separated methods the sweeps fly"),
    showcase: str = typer.Option(
        DEFAULT_MISSION_METHOD, help="method the state and trajectory figures fly"
    ),
    scene: str = typer.Option(None, help="trajectory: fly this scenario file instead"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Rebuild one figure of the paper's section V from the shipped logs and policies."""
    cfg = config_from(config, sets, suite)
    scene_file = _scene_file(scene, cfg)
    _out_dir(out)
    registry = _experiments()
    try:
        key = registry.canonical(name)
    except KeyError as err:
        fail(str(err.args[0]))
    if scene_file is not None and key != "trajectory":
        fail(f"--scene flies the trajectory figure only, not {key}")
    budget = _budget(scenarios, points, backend, workers, address, models, logs, methods, showcase)
    if scene_file is not None:
        import dataclasses

        budget = dataclasses.replace(budget, scene=scene_file.path)
    made = _guard(registry.make_figure, key, cfg, out=out, budget=budget)
    typer.echo(f"{key}: wrote {Path(made['png']).resolve()} and its CSV in {made['seconds']:.0f} s")


def _guard(fn, *args, **kwargs):
    """Run an experiment call; bad or missing data is a clear error, exit code 2.

    A missing policy or log, or data that do not fit together (a run's scenarios that
    are not the oracle's).
    """
    from skytwin.methods import MethodError

    try:
        return fn(*args, **kwargs)
    except (MethodError, FileNotFoundError, RuntimeError, ValueError) as err:
        fail(str(err))


@app.command()
def reproduce(
    retrain: bool = typer.Option(False, help="train the four methods first (hours)"),
    backend: str = typer.Option("local", help="local (process pool) or ray"),
    address: str = typer.Option(None, help="Ray cluster address (default: a local instance)"),
    workers: int = typer.Option(None, min=1, help="processes / local Ray CPUs (default: all)"),
    out: str = typer.Option(
        None, help="output folder (default results/reproduce; results/figures: the committed)"
    ),
    scenarios: int = typer.Option(50, min=1, help="held-out scenarios per sweep point"),
    points: int = typer.Option(None, min=1, help="sweep points (default: what fits --minutes)"),
    minutes: float = typer.Option(25.0, min=1.0, help="wall time the sweep points are planned for"),
    steps: int = typer.Option(None, min=1, help="with --retrain: env steps per method"),
    only: str = typer.Option(None, help="comma-separated figure names (default: all)"),
    models: str = typer.Option(None, help="folder of <method>.pt (default: models/)"),
    logs: str = typer.Option(None, help="folder of training logs <method>.csv (results/train)"),
    methods: str = typer.Option(None, help="comma-separated methods the sweeps fly"),
    suite: str = SUITE,
    config: str = CONFIG,
    sets: list[str] = SETS,
) -> None:
    """Rebuild every figure of the paper (from the shipped models, or --retrain)."""
    import time

    cfg = config_from(config, sets, suite)
    _out_dir(out)
    registry = _experiments()
    names = [n.strip() for n in only.split(",")] if only else list(registry.FIGURES)
    try:
        names = [registry.canonical(n) for n in names]
    except KeyError as err:
        fail(str(err.args[0]))
    budget = _budget(scenarios, points, backend, workers, address, models, logs, methods)
    start = time.perf_counter()
    made = _guard(
        registry.reproduce,
        names,
        out,
        budget,
        retrain=retrain,
        steps=steps,
        echo=typer.echo,
        cfg=cfg,
        minutes=minutes,
    )
    drawn = [m for m in made if "skipped" not in m]
    folder = registry.out_dir(out).resolve()
    typer.echo(
        f"reproduce: {len(drawn)} figures in {time.perf_counter() - start:.0f} s, written to "
        f"{folder}"
    )
    skipped = [m["name"] for m in made if "skipped" in m]
    if skipped:
        typer.echo(f"reproduce: skipped for lack of repository data: {', '.join(skipped)}")
    if not drawn:
        fail("reproduce: no figure could be drawn (see the reasons above)")


def main() -> None:
    """Console entry point."""
    app()
