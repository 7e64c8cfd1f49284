"""Deterministic missions on held-out cities, per scenario and in aggregate.

Held-out scenarios: scenario ``i`` is the city and GUs of
``scene_from_seed(cfg, HELDOUT_SEED_BASE + i)`` (``HELDOUT_SEED_BASE = 10**6``), for i in
the ``--seeds A:B`` range (default 0:100). Training never uses these: the env draws
its training scenes from its own ``np_random`` stream (seeded by the training seed),
never through ``scene_from_seed``, so the held-out cities are unseen (a collision of a
training draw with one of these 100 cities has probability zero in practice).
The episode itself (fading draws) is seeded with the same scenario seed, so a scenario
flies the same way every time.

Scenarios are flown in parallel by the task runner (:mod:`skytwin.tasks`: a local pool
of spawned processes over the machine's cores, or Ray); each worker loads the policy
once and uses one torch thread.

Per scenario: the env's final episode metrics (``completed`` = all GUs served and no
crash, ``mission_time_s`` for completed missions, ``gus_served``, ``averted_collisions``,
``crashes``, ``path_length_m``, ``energy_j``, ``bits_per_j``, ``out_of_energy``,
``slots``, ``episode_return``). Aggregate: see
:func:`aggregate`. Paths in a result (``policy``, ``files``, a row's ``file``) are
recorded relative to the repository when inside it (:func:`skytwin.paths.portable`).

``progress(done, total)`` is called as missions finish. Ctrl-C keeps what was flown:
the missions not started are cancelled, those in flight finish, and
:class:`EvaluationInterrupted` carries the result of the missions done, marked partial.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from skytwin.agents.policies import load_policy
from skytwin.config import Config, from_dict, to_dict
from skytwin.env.factory import make_env
from skytwin.env.lawn import scenario_config as scenario_config  # re-export
from skytwin.methods import Method, get_method
from skytwin.paths import portable
from skytwin.rollout import EXTRA_COUNTS, SENSING_KEYS, fly
from skytwin.seeds import EVALUATION_SEED_BASE, split_base
from skytwin.tasks import run_tasks
from skytwin.world.city import scene_from_seed

HELDOUT_SEED_BASE = EVALUATION_SEED_BASE

Progress = Callable[[int, int], None]
"""``progress(done, total)``: missions done of the evaluation's total (0 before the first)."""


class EvaluationInterrupted(KeyboardInterrupt):
    """Ctrl-C during an evaluation; ``partial`` is the result of the missions flown.

    ``partial`` is the evaluation's result over the rows done, in scenario order, with
    ``"partial": True``, ``missions_done`` and ``missions_planned``. Still a
    KeyboardInterrupt: a caller that does not look for it stops as on any Ctrl-C.
    """

    def __init__(self, partial: dict) -> None:
        done, planned = partial["missions_done"], partial["missions_planned"]
        super().__init__(f"interrupted after {done} of {planned} missions")
        self.partial = partial


def heldout_seed(cfg: Config, index: int) -> int:
    """The city seed of held-out scenario ``index`` in the suite of ``cfg`` (its seed block)."""
    return split_base("evaluation", cfg.mission.seed_block) + index


"""The evaluation split of :mod:`skytwin.seeds` (the name this module always used)."""


def parse_seeds(text: str, option: str = "--seeds") -> range:
    """``"A:B"`` -> range(A, B) of scenario indices (``"7"`` means 7:8).

    Raises:
        ValueError: unless 0 <= A < B are integers.
    """
    from skytwin.seeds import SPLIT_SIZE

    allowed = f"must be A:B (scenarios A..B-1) or one index A, integers 0 <= A < B <= {SPLIT_SIZE}"
    parts = text.split(":")
    try:
        lo, hi = (int(parts[0]), int(parts[0]) + 1) if len(parts) == 1 else map(int, parts)
    except ValueError:
        raise ValueError(f"{option} {text!r} {allowed}") from None
    if len(parts) > 2 or not 0 <= lo < hi <= SPLIT_SIZE:
        raise ValueError(f"{option} {text!r} {allowed}")
    return range(lo, hi)


class _Flyer:
    """An env and a policy for one method, reused across scenarios."""

    def __init__(
        self,
        method: Method,
        cfg: Config,
        policy_path: str | None,
        bound: bool,
        fleet: bool = False,
    ) -> None:
        self.cfg, self.bound = cfg, bound
        self.fleet = None
        if fleet or cfg.fleet.n_uavs > 1:
            from skytwin.fleet.core import Fleet

            self.fleet = Fleet(method, cfg, policy_path)
            return
        self.env = make_env(method, cfg)
        self.policy = load_policy(method, cfg, policy_path)

    def __call__(self, task: int | tuple) -> dict:
        if isinstance(task, tuple):  # a scenario file, its own GUs or a GU draw
            scene, row = _file_scene(self.cfg, *task)
        else:
            seed = heldout_seed(self.cfg, task)
            scene, row = scene_from_seed(self.cfg, seed), {"scenario": task, "seed": seed}
        if self.fleet is not None:
            from skytwin.fleet.core import fly_fleet

            row.update(fly_fleet(self.fleet, scene, seed=row["seed"]))
            return row
        row.update(fly(self.env, self.policy, scene, seed=row["seed"]))
        if self.bound:
            from skytwin.planning import mission_time_lower_bound_s

            row["lower_bound_s"] = float(mission_time_lower_bound_s(scene, self.cfg))
        return row


def _file_scene(cfg: Config, path: str, gu_seed: int | None) -> tuple:
    """The scene of a scenario file (GUs drawn with ``gu_seed`` unless None), its row."""
    from skytwin.scenes.file import draw_users, load_scene_file

    scene_file = load_scene_file(path, cfg)
    if gu_seed is not None:
        scene_file = draw_users(scene_file, cfg, len(scene_file.users_m), gu_seed)
    seed = scene_file.seed if gu_seed is None else gu_seed
    row = {"scenario": Path(path).stem, "file": portable(path), "gu_seed": gu_seed, "seed": seed}
    return scene_file.scene(), row


_FLYERS: dict[str, _Flyer] = {}
"""The flyers of this process (a worker keeps its env and policy across scenarios)."""


def _fly_scenario(job: tuple) -> dict:
    """One scenario of :func:`evaluate`, in whichever process the task runner chose."""
    import json

    from skytwin.methods import with_shield

    name, shield, cfg_tree, policy_path, bound, index, *rest = job
    fleet = bool(rest and rest[0])
    key = json.dumps([name, shield, cfg_tree, policy_path, bound, fleet], sort_keys=True)
    if key not in _FLYERS:
        method = with_shield(get_method(name), shield)
        _FLYERS[key] = _Flyer(method, from_dict(cfg_tree), policy_path, bound, fleet)
    return _FLYERS[key](index)


def _mean(values: Sequence[float]) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


ENERGY_KEYS = ("energy_j", "bits_per_j")
"""Per-mission energy (``skytwin.energy``), averaged over every mission when all rows have it
(an evaluation committed before it existed has none)."""

FLEET_KEYS = ("uav_crashes", "building_cells_known_share", "building_cells_known_share_per_uav")
"""Per-mission numbers of a fleet (``skytwin.fleet``), averaged when every row has them."""


def _per_uav(rows: Sequence[dict]) -> dict:
    """A fleet's per-UAV means: ``per_uav`` = [{mission_time_s_mean, ...} for each UAV]."""
    n = max(len(r["per_uav"]) for r in rows)
    out = []
    for k in range(n):
        flown = [r["per_uav"][k] for r in rows if k < len(r["per_uav"]) and r["per_uav"][k]]
        out.append(
            {
                "missions": len(flown),
                "mission_time_s_mean": _mean([m["mission_time_s"] for m in flown]),
                "served_mean": _mean([m["gus_served"] for m in flown]),
                "path_length_m_mean": _mean([m["path_length_m"] for m in flown]),
                "averted_mean": _mean([m["averted_collisions"] for m in flown]),
            }
        )
    return {"per_uav": out}


def aggregate(rows: Sequence[dict]) -> dict:
    """Summary of per-scenario rows.

    Returns:
        ``completion_rate`` (share completed), ``crash_free_rate`` (share with no crash),
        ``mission_time_s_mean`` (over completed missions; None if none), ``served_mean``,
        ``averted_mean``, ``crashes_total``, ``path_length_m_mean``, ``slots_mean``,
        ``return_mean``, ``missions`` and, when every row carries it, ``lower_bound_s_mean``
        and the means of :data:`EXTRA_COUNTS` (``substitutions_mean``, ...) and of
        :data:`FLEET_KEYS` (``uav_crashes_mean``, ...) and of :data:`ENERGY_KEYS`
        (``energy_j_mean``, ``bits_per_j_mean``: over every mission, completed or not) and
        ``out_of_energy_total`` (missions the battery ended, beside ``crashes_total``);
        for a fleet also ``per_uav`` (each UAV's means over the missions it flew).
    """
    done = [r for r in rows if r["completed"]]
    extra = _per_uav(rows) if rows and all(r.get("per_uav") for r in rows) else {}
    for key in ("lower_bound_s", *EXTRA_COUNTS, *FLEET_KEYS, *SENSING_KEYS, *ENERGY_KEYS):
        if rows and all(key in r for r in rows):
            extra[f"{key}_mean"] = _mean([r[key] for r in rows])
    if rows and all("out_of_energy" in r for r in rows):
        extra["out_of_energy_total"] = int(sum(bool(r["out_of_energy"]) for r in rows))
    return extra | {
        "completion_rate": len(done) / len(rows) if rows else 0.0,
        "crash_free_rate": _mean([float(r["crashes"] == 0) for r in rows]),
        "mission_time_s_mean": _mean([r["mission_time_s"] for r in done]),
        "served_mean": _mean([r["gus_served"] for r in rows]),
        "averted_mean": _mean([r["averted_collisions"] for r in rows]),
        "crashes_total": int(sum(r["crashes"] for r in rows)),
        "path_length_m_mean": _mean([r["path_length_m"] for r in rows]),
        "slots_mean": _mean([r["slots"] for r in rows]),
        "return_mean": _mean([r["episode_return"] for r in rows]),
        "missions": len(rows),
    }


def check_scenarios(cfg: Config, indices: Sequence[int]) -> None:
    """Generate the first held-out scene up front, so an impossible request fails fast.

    Raises:
        SceneGenerationError: the city or GUs cannot be generated.
    """
    scene_from_seed(cfg, heldout_seed(cfg, indices[0]))


def evaluate(
    method: str | Method,
    cfg: Config | None = None,
    indices: Sequence[int] = range(100),
    policy_path: str | Path | None = None,
    workers: int | None = None,
    lower_bound: bool | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: Progress | None = None,
) -> dict:
    """Fly ``method`` deterministically on held-out scenarios ``indices``.

    Args:
        method: a method name or registry entry.
        cfg: the scenario config (default: the paper's).
        indices: scenario indices; scenario i is ``scene_from_seed(cfg, 10**6 + i)``.
        policy_path: policy file of a learned method (default ``models/<name>.pt``).
        workers: processes (default: the machine's cores, at most one per scenario);
            1 flies in this process.
        lower_bound: add each scenario's mission-time lower bound ``lower_bound_s``
            (``skytwin.planning``); None: for planners only (it costs about a second).
            A fleet (``fleet.n_uavs`` > 1) has none: the bound is the single UAV's.
        backend: ``local`` (process pool) or ``ray`` (:func:`skytwin.tasks.run_tasks`).
        address: Ray cluster address (None: a local instance).
        progress: called with (missions done, total) as they finish.

    Returns:
        ``{"method", "shield", "policy", "config", "aggregate", "scenarios"}``, scenarios
        in order (``shield``: the mode flown, the method's own unless replaced).

    Raises:
        MethodError, SceneGenerationError: unknown method, missing policy, impossible city.
        EvaluationInterrupted: Ctrl-C while flying; it holds the partial result.
    """
    method = get_method(method) if isinstance(method, str) else method
    cfg = cfg or Config()
    indices = list(indices)
    check_scenarios(cfg, indices)
    path = str(policy_path) if policy_path else None
    if method.learned:
        path = str(policy_path or method.default_policy_path)
        load_policy(method, cfg, path)  # fail fast on a missing or bad file
    bound = (not method.learned) if lower_bound is None else lower_bound
    tree = to_dict(cfg)
    jobs = [(method.name, method.shield, tree, path, bound, i) for i in indices]
    result = functools.partial(_result, method, path, cfg)
    return _flown(jobs, (backend, workers, address), progress, result)


def _flown(jobs: list, run: tuple, progress: Progress | None, result: Callable) -> dict:
    """``result(rows)`` of the missions ``jobs`` flown on ``run`` (backend, workers, address).

    Raises:
        EvaluationInterrupted: on Ctrl-C, holding ``result`` of the rows done so far.
    """
    done: dict[int, dict] = {}

    def arrived(i: int, row: dict) -> None:
        done[i] = row
        if progress is not None:
            progress(len(done), len(jobs))

    if progress is not None:
        progress(0, len(jobs))
    try:
        rows = run_tasks(_fly_scenario, jobs, *run, on_result=arrived, workers_interruptible=False)
    except KeyboardInterrupt:
        rows = [done[i] for i in sorted(done)]
        marks = {"partial": True, "missions_done": len(rows), "missions_planned": len(jobs)}
        raise EvaluationInterrupted(result(rows, **marks)) from None
    return result(rows)


def _result(method: Method, path: str | None, cfg: Config, rows: list, **extra) -> dict:
    """An evaluation's JSON: method, shield, policy, (``extra``), config, aggregate, rows."""
    return (
        {"method": method.name, "shield": method.shield, "policy": portable(path) if path else None}
        | extra
        | {
            "config": to_dict(cfg),
            "aggregate": aggregate(rows),
            "scenarios": rows,
        }
    )


def evaluate_files(
    method: str | Method,
    paths: Sequence[str | Path],
    cfg: Config | None = None,
    gu_seeds: Sequence[int] | None = None,
    policy_path: str | Path | None = None,
    workers: int | None = None,
    lower_bound: bool | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: Progress | None = None,
) -> dict:
    """Fly ``method`` on scenario files: each once, or once per GU seed of ``gu_seeds``.

    A file's flight is seeded with its generator seed (0 for an imported city); a GU
    draw with its GU seed (the GUs of ``skytwin.scenes.file.draw_users``, as many as
    the file has). ``cfg`` gives everything the files do not (radio, slots, ...).

    Returns:
        As :func:`evaluate`, with ``files`` and ``gu_seeds``; each row names its
        ``file`` and ``gu_seed``.

    Raises:
        SceneFileError: a file is missing or invalid; MethodError as :func:`evaluate`
            (also a learned method on an area it was not trained on);
            EvaluationInterrupted as :func:`evaluate`.
    """
    from skytwin.scenes.file import load_scene_file

    method = get_method(method) if isinstance(method, str) else method
    cfg = cfg or Config()
    path = str(policy_path or method.default_policy_path) if method.learned else None
    draws = list(gu_seeds) if gu_seeds is not None else [None]
    bound = (not method.learned) if lower_bound is None else lower_bound
    jobs = []
    for file in paths:
        file_cfg = load_scene_file(file, cfg).config(cfg)
        load_policy(method, file_cfg, path)  # fail fast: a missing policy, another area
        tree = to_dict(file_cfg)
        jobs += [(method.name, method.shield, tree, path, bound, (str(file), s)) for s in draws]
    files, seeds = [portable(p) for p in paths], None if gu_seeds is None else draws
    result = functools.partial(_result, method, path, cfg, files=files, gu_seeds=seeds)
    return _flown(jobs, (backend, workers, address), progress, result)


def fly_points(
    points: Sequence[tuple[str, Config]],
    indices: Sequence[int],
    policies: dict[str, str] | None = None,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    fleet: bool = False,
) -> list[list[dict]]:
    """Per-scenario rows of every (method, config) point on held-out ``indices``.

    All points' scenarios go to the task runner at once (one pool for a whole figure).
    ``fleet``: fly through ``skytwin.fleet`` even with one UAV (its rows then carry the
    fleet's numbers too, such as the known building share).
    """
    jobs, sizes = [], []
    for name, cfg in points:
        method = get_method(name)
        path = str((policies or {}).get(name) or method.default_policy_path)
        path = path if method.learned else None
        tree = to_dict(cfg)
        jobs += [(method.name, method.shield, tree, path, False, i, fleet) for i in indices]
        sizes.append(len(indices))
    rows = run_tasks(_fly_scenario, jobs, backend, workers, address)
    out, at = [], 0
    for size in sizes:
        out.append(rows[at : at + size])
        at += size
    return out
