"""The clairvoyant reference: the best of a portfolio of flights, each tried on the true city.

``planner-oracle`` is the yardstick of every "x oracle" ratio, so no method may beat it
on a city (issue 35, item 1). It is clairvoyant by definition: before the first slot it
flies every candidate of its portfolio to the end on a copy of the episode's simulator
(:meth:`skytwin.simulator.Simulator.fork`: the same city, GUs, schedule, twin and RNG
state, so the same fading and echoes), keeps the completed one (every GU served, no
crash) of fewest slots, then commands exactly that flight on the real episode.

The candidates (:func:`portfolio`): the oracle's own plan (:mod:`skytwin.planning.oracle`),
serving on the move at the ceiling (:mod:`skytwin.planning.onthemove`; also closing in
on a GU it serves slowly), the replanners ``planner-twin`` and ``planner-free`` (they fly
the twin as sensed, so under noisy sensing too the reference flies what they fly), and
every scripted method of :mod:`skytwin.methods` (the fixed actions and the glide rules),
and every learned method's shipped policy (:func:`shipped_policies`), each in its own env
(frame, state, substitution, band rule) with the reference's shield mode. Under noisy
sensing the learned policies fly in their own shield modes (as they are evaluated), the
runs trained under noise (``models/noisy/``) join them, and the reference's own env
vetoes no obstacle of its noisy twin (``Simulator.obstacle_vetoes``): it knows the city,
so a false alarm does not stop its flight or a replay (a crash is still a crash). The rules are
flown twice: as they fly (the twin starts empty; for a scripted method the reference then
matches it exactly) and with the twin holding the whole true city from the first slot
(the full-knowledge version; noise-free sensing only); the replanners and the learned
policies once, as they fly. So the reference is the best flight known for the city: a
method ships a policy that beats it only until the reference is evaluated again
(``skytwin unbeaten`` counts that over the committed evaluations, and
``tests/test_unbeaten.py`` holds them to no missed city and at most one slot), and from
a wheel without ``models/`` the learned candidates are absent.

Replay. A candidate's flight is recorded as what reached its simulator each slot (the
action after its wrappers, whether the band clamped it or the shield cancelled it) and
replayed in the reference's own env (the paper's: cancelling band, its shield mode) on a
second copy: a move flown unclamped from the very same position is replayed with the
same action (bit for bit the same end point); a clamped move is replayed as the float64
action aimed at the clamped end point, nudged ``INSIDE_M`` into the flight box (the
paper's band would cancel a move that ends a rounding error beyond the ceiling); a
cancelled move (or one that crashed) as hovering. The outcome compared is the replay's,
so what the reference flies on the real episode is exactly the chosen replay
(:attr:`Flight.positions_m`), whatever the candidate's own env did differently. A
candidate flight is cut once it has used as many slots as the best replay so far (it
cannot win). When no candidate completes, the reference flies its own plan (which
serves the GUs it can reach and fails honestly).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from skytwin.agents.policies import load_policy
from skytwin.env.factory import make_env
from skytwin.methods import METHODS, SCRIPTED, Method
from skytwin.planning.onthemove import OnTheMovePolicy
from skytwin.policy import Policy
from skytwin.world.kinematics import displacement_to_action

INSIDE_M = 1e-6
"""How far inside the flight box a replayed clamped end point is aimed [m]."""


@dataclass(frozen=True)
class Candidate:
    """One flight of the portfolio: an env (a method's axes), a policy, what its twin knows.

    Attributes:
        label: its name in the portfolio (the method's, ``+map`` for the full-map twin).
        method: the method whose env it flies (its shield mode set to the reference's).
        make_policy: a fresh policy for one flight.
        full_map: its twin holds the whole true city from the first slot.
    """

    label: str
    method: Method
    make_policy: Callable[[], Policy]
    full_map: bool = False


@dataclass
class Flight:
    """One flown episode: what reached the simulator slot by slot, and how it ended.

    Attributes:
        label: the candidate's label.
        actions: (slots, 3) the simulator's action each slot.
        positions_m: (slots + 1, 3) the UAV's positions, the start first.
        clamped: (slots,) the band clamped the move.
        moved: (slots,) the move was flown (not cancelled by the shield, no crash).
        completed: every GU served and no crash.
        cut: the flight was stopped before its end (it could not win).
        energy_j: the energy it spent (``skytwin.energy``) [J].
    """

    label: str
    actions: np.ndarray
    positions_m: np.ndarray
    clamped: np.ndarray
    moved: np.ndarray
    completed: bool
    cut: bool = False
    energy_j: float = float("nan")

    @property
    def slots(self) -> int:
        """Slots flown."""
        return len(self.actions)


CLOSE_IN_M = 10.0
"""The on-the-move candidate that closes in: its margin grows this much a slot [m]."""


def portfolio(
    plan: Callable[[], Policy],
    shield: str,
    full_map: bool = True,
    cfg: Any = None,
    learned: bool = False,
    replanners: dict[str, Callable[[], Policy]] | None = None,
    own_modes: bool = False,
) -> list[Candidate]:
    """The reference's candidates: its own plan first, serving on the move, every scripted method.

    Args:
        plan: a fresh policy flying the oracle's own plan.
        shield: the reference env's shield mode (every candidate flies in it, except the
            learned policies where ``own_modes``).
        full_map: add each rule's full-map version (noise-free sensing only).
        cfg: the configuration the shipped policies fly (``learned``).
        learned: add every learned method's shipped policy (:func:`shipped_policies`;
            needs ``cfg``).
        replanners: name -> a fresh policy, the replanners flown as candidates (as
            they fly: on the twin as sensed; :class:`~skytwin.planning.policy.OraclePlanner`
            passes ``planner-twin`` and ``planner-free``).
        own_modes: fly each learned policy in its own method's shield mode, as it is
            evaluated (noisy sensing, where the reference's replay vetoes no obstacle).
    """
    own = _in_mode(METHODS["planner-oracle"], shield)
    out = [Candidate("plan", own, plan)]
    rules = {
        "on-the-move": OnTheMovePolicy,
        "on-the-move-close": lambda: OnTheMovePolicy(close_in_m=CLOSE_IN_M),
    }
    for label, rule in rules.items():
        out.append(Candidate(label, own, rule))
        if full_map:
            out.append(Candidate(f"{label}+map", own, rule, full_map=True))
    out += [Candidate(name, own, make) for name, make in (replanners or {}).items()]
    for name in SCRIPTED:
        method = _in_mode(METHODS[name], shield)
        rule = _policy_maker(method)
        out.append(Candidate(name, method, rule))
        if full_map:
            out.append(Candidate(f"{name}+map", method, rule, full_map=True))
    if learned:
        if cfg is None:
            raise ValueError("portfolio(learned=True) needs cfg: the config the policies fly")
        for label, policy in shipped_policies(cfg).items():
            method = METHODS[label.split("@")[0]]
            mode = method if own_modes else _in_mode(method, shield)
            out.append(Candidate(label, mode, _shared(policy)))
    return out


_SHIPPED: dict[tuple, dict[str, Policy]] = {}
"""Loaded shipped policies by (models folder, trained area): each is loaded once a process."""


NOISY_RUNS = "noisy"
"""The folder of ``models/`` holding the runs trained under noisy sensing
(``<method>/seed-<s>.pt``, docs/design.md section 11)."""
RACE_RUNS = "race"
"""The folder of ``models/`` holding the race's runs (``skytwin.experiments.race``)."""


def shipped_policies(cfg: Any) -> dict[str, Policy]:
    """Every learned method's shipped policy that flies ``cfg``, by candidate label.

    The default policies (``models/<name>.pt``, labelled by the method's name); under
    noisy sensing the runs trained with it (``models/noisy/<name>/seed-<s>.pt``,
    labelled ``<name>@noisy-seed-<s>``); under exact sensing the race's runs
    (:func:`_race_files`), one of which completed a city faster than the reference. A
    method without a shipped file, or whose policy
    was trained on another area, is left out (from a wheel without ``models/`` there are
    none). The policies are deterministic and memoryless, so one loaded copy serves
    every flight.
    """
    from skytwin.methods import MODELS_DIR

    key = (str(MODELS_DIR), repr(cfg.area), cfg.sensing.exact)
    if key not in _SHIPPED:
        files = _policy_files(MODELS_DIR, noisy=not cfg.sensing.exact)
        _SHIPPED[key] = {
            label: policy
            for label, (name, path) in files.items()
            if (policy := _loaded(METHODS[name], cfg, path)) is not None
        }
    return _SHIPPED[key]


def _policy_files(models: Any, noisy: bool) -> dict[str, tuple[str, Any]]:
    """Candidate label -> (method, policy file) of the shipped policies (see above)."""
    from skytwin.methods import LEARNED

    files = {}
    for name in LEARNED:
        default = METHODS[name].default_policy_path
        if default.exists():
            files[name] = (name, default)
        if noisy:
            for path in sorted((models / NOISY_RUNS / name).glob("seed-*.pt")):
                files[f"{name}@noisy-{path.stem}"] = (name, path)
    if not noisy:
        files |= _race_files(models)
    return files


def _race_files(models: Any) -> dict[str, tuple[str, Any]]:
    """The race's runs, labelled ``<method>@race-<suite>-<recipe>-seed-<s>``.

    Each is ``models/race/<suite>/<recipe>/seed-<s>.pt`` with its record naming its method.
    """
    import json

    files = {}
    for path in sorted((models / RACE_RUNS).glob("*/*/seed-*.pt")):
        record = path.with_suffix(".json")
        name = (
            json.loads(record.read_text(encoding="utf-8")).get("method")
            if record.is_file()
            else None
        )
        if name in METHODS:
            label = f"{name}@race-{path.parent.parent.name}-{path.parent.name}-{path.stem}"
            files[label] = (name, path)
    return files


def _loaded(method: Method, cfg: Any, path: Any) -> Policy | None:
    """The policy in ``path`` for ``cfg``, or None when it cannot fly it (another area)."""
    import warnings

    from skytwin.methods import MethodError

    try:
        with warnings.catch_warnings():  # other dynamics: it flies all the same
            warnings.simplefilter("ignore")
            return load_policy(method, cfg, path)
    except MethodError:
        return None


def _shared(policy: Policy) -> Callable[[], Policy]:
    return lambda: policy


def _in_mode(method: Method, shield: str) -> Method:
    return dataclasses.replace(method, shield=shield)


def _policy_maker(method: Method) -> Callable[[], Policy]:
    def make() -> Policy:
        return load_policy(method, None)  # scripted: reads no config

    return make


OBJECTIVES = ("time", "energy")
"""What :func:`best_flight` minimises: slots flown, or the energy spent."""


def best_flight(
    env: Any, candidates: list[Candidate], objective: str = "time"
) -> tuple[Flight, list[Flight]]:
    """The completed replay of fewest slots (or least energy), and every replay.

    Ties go to the earlier candidate. When none completes: the first candidate's replay
    (never cut: nothing completed to cut it). A candidate is cut once it has spent as
    many slots (``time``) or joules (``energy``) as the best replay so far.

    Args:
        env: the reference's env, just reset (its simulator is not stepped).
        candidates: the portfolio, the fallback first.
        objective: one of :data:`OBJECTIVES`.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective {objective!r}; allowed: {', '.join(OBJECTIVES)}")
    sim = env.unwrapped.sim
    by_time = objective == "time"
    best: Flight | None = None
    replays = []
    for cand in candidates:
        cap = best.slots if best is not None and by_time else None
        energy_cap = best.energy_j if best is not None and not by_time else None
        flown = fly_candidate(cand, env, cap, energy_cap)
        if flown.cut or (not flown.completed and replays):
            replays.append(flown)
            continue
        again = replay(flown, env, sim)
        replays.append(again)
        better = best is None or (
            again.slots < best.slots if by_time else again.energy_j < best.energy_j
        )
        if again.completed and better:
            best = again
    return (best if best is not None else replays[0]), replays


def fly_candidate(
    cand: Candidate, env: Any, cap: int | None = None, energy_cap_j: float | None = None
) -> Flight:
    """Fly ``cand`` on a copy of ``env``'s simulator in its own env, cut at a cap.

    The caps: ``cap`` slots, or ``energy_cap_j`` joules spent.
    """
    ref = env.unwrapped
    fork = ref.sim.fork(cand.method.boundary, cand.method.shield)
    if cand.method.kind != "planner":  # a method flies as it flies; the reference's own
        fork.obstacle_vetoes = True  # candidates keep its flag (no noisy-twin veto)
    if cand.full_map:
        twin = fork.twin
        full = np.ones(twin.known.shape, dtype=bool)
        twin.reveal((slice(0, full.shape[0]), slice(0, full.shape[1])), full)
    own, obs = _env_on(cand.method, ref.cfg, fork)
    policy = cand.make_policy()
    policy.reset(own)
    return _fly(cand.label, own, obs, policy.act, cap, energy_cap_j)


def replay(flight: Flight, env: Any, sim: Any) -> Flight:
    """``flight`` flown in the reference's env on a fresh copy of ``sim`` (module docstring)."""
    fork = sim.fork()
    own, obs = _env_on(
        _in_mode(METHODS["planner-oracle"], sim.shield_mode), env.unwrapped.cfg, fork
    )
    slot = iter(range(flight.slots))

    def act(_obs: Any, _env: Any) -> np.ndarray:
        i = next(slot, None)
        return _hover() if i is None else _replay_action(flight, i, fork)

    return _fly(flight.label, own, obs, act, flight.slots)


def _replay_action(flight: Flight, i: int, sim: Any) -> np.ndarray:
    """The action that puts the UAV where ``flight`` was after slot ``i``."""
    here = np.asarray(sim.position_m, dtype=float)
    if not flight.moved[i]:
        return _hover()
    if not flight.clamped[i] and np.array_equal(here, flight.positions_m[i]):
        return flight.actions[i]
    cfg = sim.cfg
    lo = np.array([0.0, 0.0, cfg.uav.z_min_m]) + INSIDE_M
    hi = np.array([cfg.area.size_x_m, cfg.area.size_y_m, cfg.uav.z_max_m]) - INSIDE_M
    goal = np.clip(flight.positions_m[i + 1], lo, hi)
    return displacement_to_action(goal - here, cfg.uav.v_max_mps, cfg.slot.slot_s, np.float64)


def _hover() -> np.ndarray:
    return np.array([-1.0, 0.0, 0.0])


def _env_on(method: Method, cfg: Any, sim: Any) -> tuple[Any, Any]:
    """``method``'s env on config ``cfg`` started on ``sim`` itself, and its first observation.

    ``sim`` is a fork at slot 0; the env and its wrappers start their episode on it
    (``reset(options={"simulator": sim})``), so the first observation is the episode's.
    """
    env = make_env(method, cfg)
    obs, _ = env.reset(options={"simulator": sim})
    return env, obs


def _fly(
    label: str, env: Any, obs: Any, act: Callable, cap: int | None, energy_cap_j=None
) -> Flight:
    """Fly ``act`` in ``env`` from observation ``obs`` to the end or a cap, recording.

    What is recorded is what reached the simulator (the action after every wrapper).
    """
    sim = env.unwrapped.sim
    step = sim.step
    actions, clamped, moved, positions = [], [], [], [np.asarray(sim.position_m, float)]

    def recorded(action: np.ndarray) -> Any:
        actions.append(np.array(action, dtype=float))
        out = step(action)
        clamped.append(out.clamped)
        moved.append(not (out.averted or out.crash))
        positions.append(np.asarray(out.position_m, dtype=float))
        return out

    sim.step = recorded
    done, cut = False, False
    while not done:
        if (cap is not None and sim.t >= cap) or (
            energy_cap_j is not None and sim.energy_j >= energy_cap_j
        ):
            cut = True
            break
        obs, _, terminated, truncated, _ = env.step(act(obs, env))
        done = terminated or truncated
    completed = bool(np.all(sim.served)) and sim.crashes_total == 0 and not cut
    return Flight(
        label,
        np.array(actions).reshape(-1, 3),
        np.array(positions),
        np.array(clamped, dtype=bool),
        np.array(moved, dtype=bool),
        completed,
        cut,
        float(sim.energy_j),
    )
