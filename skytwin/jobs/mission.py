"""The main job: one DT-assisted mission in a fresh city, with pictures and metrics.

The city of ``--seed S`` is ``scene_from_seed(cfg, MISSION_SEED_BASE + S)`` with
``MISSION_SEED_BASE = 2 * 10**6``: neither a training city (training draws from the
env's own rng stream) nor one of the evaluation cities (``10**6 + i``, i < 10**6).

Writes into the output folder:

- ``trajectory_2d.png``: buildings (with heights), GUs with their schedule numbers
  (red once served), the path, the completion point;
- ``trajectory_3d.png``: the same in 3-D;
- ``twin_map.png``: the true height map beside what the twin learned;
- ``metrics.json``: the episode metrics, the method, the seed, the schedule and the files
  (the policy and scenario files relative to the checkout, :func:`skytwin.paths.portable`:
  no machine's own absolute path);
- ``flight.csv``: the flight as data, one row per slot (:data:`FLIGHT_COLUMNS`): where the
  UAV was, the move it was commanded, whether the shield vetoed it, a crash or a clamp,
  the target and the served GU with the rate and the data of the slot, the slot's power
  and energy (``skytwin.energy``);
- ``replay.npz``: the mission slot by slot (``skytwin.replay``), for ``skytwin view``;
- with ``animate``: ``mission.gif``, the flight with the twin map filling in;
- with ``html``: ``mission.html``, the viewer (``skytwin.viewer``): the city in 3-D, a
  slot slider, the twin filling in, one offline page.

The city of ``--seed S`` of a suite other than ``paper`` comes from the suite's own seed
block (``skytwin.seeds``). Every output file is checked before the flight starts; a
write that fails (a full disk) removes what the mission wrote, and the folder it created,
and says so in one line (:func:`mission_folder`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from skytwin.agents.policies import load_policy
from skytwin.config import Config, to_dict
from skytwin.env.factory import make_env
from skytwin.methods import DEFAULT_MISSION_METHOD, Method, get_method
from skytwin.outputs import named, new_folder, prepare_dir, removed_on_failure, write_text
from skytwin.paths import portable
from skytwin.replay import FLIGHT_COLUMNS as FLIGHT_COLUMNS  # re-export
from skytwin.replay import Recorder, mission_record, mission_replay
from skytwin.replay import flight_row as flight_row  # re-export
from skytwin.rollout import fly
from skytwin.seeds import MISSION_SEED_BASE as MISSION_SEED_BASE  # re-export
from skytwin.seeds import split_base
from skytwin.world.city import scene_from_seed

OUTPUT_FILES = (
    "trajectory_2d.png",
    "trajectory_3d.png",
    "twin_map.png",
    "metrics.json",
    "flight.csv",
    "replay.npz",
    "mission.gif",
    "mission.html",
)
"""Every file a mission may write in its folder (checked before the flight)."""


def flight_csv(rows: list[list]) -> str:
    """The text of ``flight.csv``."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(FLIGHT_COLUMNS)
    writer.writerows(rows)
    return buf.getvalue()


def check_outputs(out: Path) -> None:
    """Refuse before any work when a file the mission writes cannot be written there.

    Raises:
        OutputPathError: an output name that is a folder, or an unwritable file.
    """
    from skytwin.outputs import prepare_file

    for name in OUTPUT_FILES:
        prepare_file(out / name, option="--out")


def summary_line(method: str, seed: int | str, metrics: dict) -> str:
    """One line: outcome, time, served GUs, averted collisions, crashes, path, energy, counts.

    ``seed``: the city index, or the name of the scenario file flown.

    The counts are the substitutions (by reason) and clamps, where the env reports them;
    the energy where the metrics have it (``skytwin.energy``).
    """
    outcome = "completed" if metrics["completed"] else "NOT completed"
    if metrics.get("out_of_energy"):
        outcome += " (out of energy)"
    time = metrics["mission_time_s"]
    time_text = (
        f"in {time:.1f} s ({metrics['slots']} slots)" if time else f"after {metrics['slots']} slots"
    )
    return (
        f"{method} mission on {f'city {seed}' if isinstance(seed, int) else seed}: "
        f"{outcome} {time_text}; "
        f"GUs served {metrics['gus_served']}, averted collisions {metrics['averted_collisions']}, "
        f"crashes {metrics['crashes']}, path {metrics['path_length_m']:.0f} m"
        + (f", energy {metrics['energy_j'] / 1e3:.1f} kJ" if metrics.get("energy_j") else "")
        + _counts_text(metrics)
    )


def _counts_text(metrics: dict) -> str:
    text = ""
    if "substitutions" in metrics:
        text += (
            f", substituted moves {metrics['substitutions']} ("
            f"{metrics.get('substitutions_boundary', 0)} at the band, "
            f"{metrics.get('substitutions_obstacle', 0)} at obstacles)"
        )
    if "clamps" in metrics:
        text += f", clamped moves {metrics['clamps']}"
    return text


def _replay_files(replay: Any, out: Path, html: bool) -> list[str]:
    """Write ``replay.npz`` (with ``html`` also ``mission.html``); the names written."""
    from skytwin.viewer import write_replay

    return write_replay(replay, out, html)


def _draw(rec: Any, out: Path, title: str, animate: bool) -> list[str]:
    from skytwin.plot import animate_mission, plot_trajectory_2d, plot_trajectory_3d, plot_twin_map

    files = [
        plot_trajectory_2d(rec, out / "trajectory_2d.png", title=title),
        plot_trajectory_3d(rec, out / "trajectory_3d.png", title=title),
        plot_twin_map(rec, out / "twin_map.png"),
    ]
    if animate:
        files.append(animate_mission(rec, out / "mission.gif", progress=True))
    return [p.name for p in files]


def run_mission(
    method: str | Method = DEFAULT_MISSION_METHOD,
    seed: int = 0,
    out: str | Path = "results/mission",
    animate: bool = False,
    policy_path: str | Path | None = None,
    cfg: Config | None = None,
    scene_file: Any = None,
    html: bool = False,
) -> dict:
    """Fly one deterministic mission and write its pictures and ``metrics.json``.

    Args:
        method: method name or registry entry (default ``DEFAULT_MISSION_METHOD``).
        seed: city index; the city is ``scene_from_seed(cfg, 2 * 10**6 + seed)``.
        out: output folder (created before the flight; an existing file is an error).
        animate: also write ``mission.gif``.
        policy_path: policy file (default ``models/<method>.pt``).
        cfg: scenario config (default the paper's).
        scene_file: a ``skytwin.scenes.file.SceneFile`` to fly instead of city ``seed``
            (its area, BS, start, GUs and buildings; the flight seeded with its seed).
        html: also write the viewer, ``mission.html``.

    Returns:
        The content of ``metrics.json``.

    Raises:
        MethodError, SceneGenerationError: unknown method, missing policy, impossible city.
        OutputPathError: ``out`` cannot be a folder.
    """
    method = get_method(method) if isinstance(method, str) else method
    cfg = cfg or Config()
    if scene_file is None:
        scene_seed, where = split_base("mission", cfg.mission.seed_block) + seed, f"city {seed}"
        scene = scene_from_seed(cfg, scene_seed)
    else:
        cfg, scene, scene_seed = scene_file.config(cfg), scene_file.scene(), scene_file.seed
        where = Path(scene_file.path or "scene").stem
    if cfg.fleet.n_uavs > 1:
        from skytwin.fleet.mission import run_fleet_mission

        with mission_folder(out) as out:
            return run_fleet_mission(
                method, cfg, scene, scene_seed, where, out, animate, policy_path, html
            )
    policy = load_policy(method, cfg, policy_path)
    with mission_folder(out) as out:  # the city and the policy are good: only now is it made
        env, recorder = make_env(method, cfg), Recorder(animate)
        metrics = fly(env, policy, scene, seed=scene_seed, on_step=recorder)
        rec, files = _write_flight(env, recorder, metrics, method.name, where, out, animate, html)
        result = _result(method, seed, rec, metrics, files + ["metrics.json"], policy_path)
        result["scene_seed"] = scene_seed
        if scene_file is not None:
            scene_path = portable(scene_file.path) if scene_file.path else None
            result |= {"seed": None, "scene_file": scene_path, "source": scene_file.source}
            result["summary"] = summary_line(method.name, where, metrics)
        result["config"] = to_dict(method.config(cfg))
        write_text(out / "metrics.json", json.dumps(result, indent=2) + "\n", option="--out")
        return result


def _write_flight(
    env: Any, recorder: Any, metrics: dict, name: str, where: str, out: Path, animate, html
) -> tuple[Any, list[str]]:
    """The pictures, ``flight.csv`` and the replay of a flown mission; its record, the names."""
    rec = mission_record(env, metrics, recorder.frames, recorder.served_slot)
    outcome = "completed" if metrics["completed"] else "not completed"
    files = _draw(rec, out, f"{name}, {where}: {outcome}", animate)
    write_text(out / "flight.csv", flight_csv(recorder.rows[0]), option="--out")
    summary = summary_line(name, where, metrics)
    files += [
        "flight.csv",
        *_replay_files(mission_replay(env, recorder, metrics, summary), out, html),
    ]
    return rec, files


@contextmanager
def mission_folder(out: str | Path) -> Iterator[Path]:
    """The mission's folder, made and its files checked; a failed write removes them.

    On a failed write (a full disk) the files this mission wrote go, and the folder too
    when the mission created it: :func:`skytwin.outputs.removed_on_failure`.

    Raises:
        OutputPathError: ``out`` cannot be the folder, or a write into it failed.
    """
    created = new_folder(named(out))
    folder = prepare_dir(out)
    check_outputs(folder)
    with removed_on_failure(folder, OUTPUT_FILES, created):
        yield folder


def _result(method: Method, seed: int, rec: Any, metrics: dict, files: list, policy_path) -> dict:
    """``metrics.json`` without the scenario's part (paths as :func:`portable` records them)."""
    policy = policy_path or method.default_policy_path
    return {
        "method": method.name,
        "shield": method.shield,
        "policy": portable(policy) if method.learned else None,
        "seed": seed,
        "metrics": metrics,
        "schedule": [int(k) for k in rec.schedule],
        "twin_cells_known_share": float(rec.known.mean()),
        "files": files,
        "summary": summary_line(method.name, seed, metrics),
    }
