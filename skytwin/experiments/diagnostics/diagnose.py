"""What a method does on held-out cities: its actions and why its moves were vetoed.

``skytwin diagnose METHOD [N [POLICY]]`` (:func:`diagnose`) flies the shipped policy of
``METHOD`` (or the policy file POLICY, e.g. a seed run ``models/<m>/seed-<s>.pt``) on the
first N held-out evaluation cities and prints a JSON object: the mean and standard
deviation of each action component over all slots (a state-independent actor has
standard deviation 0), the share of slots at a corner of the action box (every component
at -1 or 1: a saturated actor), the share of vetoed slots by reason (``ceiling``, ``floor``,
``wall``: the end point left the flight box; ``obstacle``: a known building), the
altitude the UAV ends at, and per mission the slot from which it stopped moving for
good (a hover to the end of the episode).

``skytwin diagnose METHOD --crashes A:B [--set section.field=value ...]`` (:func:`crashes`)
explains every crash of ``METHOD`` on held-out cities A..B-1 (optionally with config
overrides, e.g. ``--set city.obstacle_ratio=0.1``): the slot, the UAV's position and
altitude, the commanded end point, the building hit and how many of its cells the twin
knew before the move (the ``twin`` shield vetoes only moves into known obstacles). Both
take ``--config FILE.toml`` and ``--set``.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from skytwin.agents.policies import load_policy
from skytwin.config import Config
from skytwin.env.factory import make_env
from skytwin.evaluate import heldout_seed
from skytwin.methods import get_method
from skytwin.world.city import scene_from_seed


def veto_reason(proposed_m: np.ndarray, cfg: Config) -> str:
    """Why a vetoed move's end point was refused: the band, the area, or an obstacle."""
    x, y, z = proposed_m
    if z > cfg.uav.z_max_m:
        return "ceiling"
    if z < cfg.uav.z_min_m:
        return "floor"
    if not (0.0 <= x <= cfg.area.size_x_m and 0.0 <= y <= cfg.area.size_y_m):
        return "wall"
    return "obstacle"


def _fly(env, policy, scene, seed: int, cfg: Config) -> dict:
    """One mission: its actions, veto reasons, final altitude and last moving slot."""
    obs, _ = env.reset(seed=seed, options={"scene": scene})
    policy.reset(env)
    actions, reasons, last_move, done = [], Counter(), 0, False
    while not done:
        action = policy.act(obs, env)
        obs, _, terminated, truncated, info = env.step(action)
        out = env.unwrapped.last_outcome
        actions.append(np.asarray(action, dtype=float))
        if out.averted:
            reasons[veto_reason(np.asarray(out.proposed_m), cfg)] += 1
        if out.moved_m > 0.0:
            last_move = out.t
        done = terminated or truncated
    z = float(env.unwrapped.sim.position_m[2])
    return {"actions": actions, "reasons": reasons, "z_end_m": z, "last_move_slot": last_move,
            "slots": int(info["slots"]), "completed": bool(info["completed"])}  # fmt: skip


CORNER_TOL = 1e-3
"""How close to -1 or 1 an action component counts as saturated (a tanh actor never
reaches the bound exactly)."""


def diagnose(
    name: str, missions: int = 10, cfg: Config | None = None, policy_path: str | None = None
) -> dict:
    """The summary described in the module docstring for ``missions`` held-out cities."""
    cfg = cfg or Config()
    method = get_method(name)
    env, policy = make_env(method, cfg), load_policy(method, cfg, policy_path)
    runs = []
    for i in range(missions):
        seed = heldout_seed(cfg, i)
        runs.append(_fly(env, policy, scene_from_seed(cfg, seed), seed, cfg))
    actions = np.concatenate([np.array(r["actions"]) for r in runs])
    reasons = sum((r["reasons"] for r in runs), Counter())
    vetoed = sum(reasons.values())
    return {
        "method": name,
        "missions": missions,
        "slots": int(len(actions)),
        "completed": sum(r["completed"] for r in runs),
        "action_mean": np.round(actions.mean(axis=0), 3).tolist(),
        "action_std": np.round(actions.std(axis=0), 3).tolist(),
        "corner_share_of_slots": round(float(_at_corner(actions).mean()), 3),
        "vetoed_share_of_slots": round(vetoed / len(actions), 3),
        "veto_reasons": {k: round(v / max(vetoed, 1), 3) for k, v in reasons.most_common()},
        "z_end_m": [round(r["z_end_m"], 1) for r in runs],
        "hover_from_slot": [
            r["last_move_slot"] if r["last_move_slot"] < r["slots"] else None for r in runs
        ],  # fmt: skip
    }


def _at_corner(actions: np.ndarray) -> np.ndarray:
    """(slots,) True where every component of the (slots, dims) actions is at -1 or 1."""
    return np.all(np.abs(np.abs(actions) - 1.0) <= CORNER_TOL, axis=1)


def critic_scan(run_dir: str, name: str, scenario: int = 3, every: int = 10) -> dict:
    """The first critic's Q over the heading a_3 in [-1, 1] along one held-out mission.

    Loads ``run_dir/checkpoint.pt`` (a training run of ``name``), flies the actor on
    held-out city ``scenario`` and, every ``every`` slots, evaluates Q(s, (a_1, a_2, a_3))
    for five headings with the actor's own speed and vertical angle: a critic that
    resolves the heading's effect is peaked near the best heading; a flat or monotone
    Q drives the deterministic actor to a saturated heading.
    """
    import torch

    from skytwin.agents.checkpoint import load_checkpoint
    from skytwin.agents.td3 import TD3Agent
    from skytwin.config import TD3Config

    cfg = Config()
    env = make_env(get_method(name), cfg)
    state = load_checkpoint(f"{run_dir}/checkpoint.pt", required=("agent",))["agent"]
    agent = TD3Agent(env.observation_space, env.action_space, TD3Config(**state["cfg"]),
                     preset=state["preset"])  # fmt: skip
    agent.load_state_dict(state)
    grid = torch.linspace(-1.0, 1.0, 5)
    seed = heldout_seed(cfg, scenario)
    obs, _ = env.reset(seed=seed, options={"scene": scene_from_seed(cfg, seed)})
    rows, done, t = [], False, 0
    while not done:
        action = agent.act(obs)
        if t % every == 0:
            x = agent.stem(torch.from_numpy(obs)[None]).expand(5, -1, -1, -1)
            acts = torch.stack([torch.full((5,), float(action[0])),
                                torch.full((5,), float(action[1])), grid], 1)  # fmt: skip
            with torch.no_grad():
                q = agent.critics[0](x, acts).numpy()
            rows.append({"slot": t, "action": np.round(action, 3).tolist(),
                         "q": np.round(q, 1).tolist()})  # fmt: skip
        obs, _, terminated, truncated, _ = env.step(action)
        done, t = terminated or truncated, t + 1
    return {"method": name, "updates": agent.n_updates, "a3": grid.tolist(), "slots": rows}


def _hit_building(scene, p: np.ndarray, q: np.ndarray, clearance_m: float) -> int:
    """The first true building whose clearance box the segment p-q meets (-1: none)."""
    from skytwin.world.geometry import segments_hit_boxes

    lo = np.asarray(scene.box_min_m) - clearance_m
    hi = np.asarray(scene.box_max_m) + clearance_m
    for b in range(len(lo)):
        if np.any(segments_hit_boxes(p[None], q[None], lo[b : b + 1], hi[b : b + 1])):
            return b
    return -1


def _cells_of(box_min, box_max, cfg: Config) -> tuple[slice, slice]:
    gx, gy = cfg.area.size_x_m / cfg.area.grid_m, cfg.area.size_y_m / cfg.area.grid_n
    i0, i1 = int(box_min[0] // gx), int(np.ceil(box_max[0] / gx))
    j0, j1 = int(box_min[1] // gy), int(np.ceil(box_max[1] / gy))
    return slice(i0, i1), slice(j0, j1)


def crashes(name: str, indices: range, cfg: Config | None = None) -> dict:
    """Every crash of ``name`` on held-out cities ``indices``, as described above."""
    from skytwin.twin.footprint import sensing_radius_m

    cfg = cfg or Config()
    method = get_method(name)
    env, policy = make_env(method, cfg), load_policy(method, cfg)
    fly_cfg = method.config(cfg)
    sen = (fly_cfg.radio.beta_sen_rad, fly_cfg.radio.footprint)
    found = []
    for i in indices:
        seed = heldout_seed(cfg, i)
        scene = scene_from_seed(cfg, seed)
        obs, _ = env.reset(seed=seed, options={"scene": scene})
        policy.reset(env)
        sim, done, count = env.unwrapped.sim, False, 0
        while not done:
            p, known = np.array(sim.position_m, dtype=float), np.array(sim.known, dtype=bool)
            obs, _, terminated, truncated, info = env.step(policy.act(obs, env))
            done, out = terminated or truncated, env.unwrapped.last_outcome
            if not out.crash:
                continue
            count += 1
            if count > 1:  # the UAV stays where it was: the same crash repeats
                continue
            q = np.asarray(out.proposed_m, dtype=float)
            b = _hit_building(scene, p, q, fly_cfg.uav.clearance_m)
            cells = known[_cells_of(scene.box_min_m[b], scene.box_max_m[b], cfg)]
            found.append({
                "scenario": i, "slot": int(out.t), "uav_m": np.round(p, 1).tolist(),
                "proposed_m": np.round(q, 1).tolist(), "building": b,
                "building_height_m": round(float(scene.box_max_m[b][2]), 1),
                "building_cells_known_before": int(cells.sum()), "building_cells": cells.size,
                "sensing_radius_m": round(sensing_radius_m(p[2], *sen), 1),
                "move_m": round(float(np.linalg.norm(q - p)), 1),
            })  # fmt: skip
        if count:
            found[-1]["crashes_in_mission"] = count
    return {"method": name, "cities": len(indices), "missions_with_crashes": len(found),
            "crashes": found}  # fmt: skip
