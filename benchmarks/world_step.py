"""Benchmark: whole world slots per second with random actions on the default scene.

Runs ``Simulator.step`` with uniform random actions in [-1, 1]^3 on the default scene
(K = 10 GUs, 8 buildings, ``scene_from_seed``), one episode after another (a fresh
Simulator when all GUs are served or after T slots), and reports slots per second.
A second pass runs the same phases as ``step`` one by one (propose, shield + crash test
+ move, sense + cover, service, building the SlotOutcome) to say where the time goes, in
microseconds per slot (their sum differs a little from the whole step: the timer calls,
Simulator construction per episode and run-to-run noise). Each figure is the best of
``--repeats`` runs (the machine is shared; the best run is the least disturbed one).

Usage:
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/world_step.py [--slots N] [--mode twin]

The last line printed is a JSON object with at least "slots_per_s".
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from skytwin.config import Config
from skytwin.simulator import (
    SHIELD_MODES,
    Simulator,
    SlotOutcome,
    _frozen,
    _make_outcome,
)
from skytwin.world.city import scene_from_seed
from skytwin.world.kinematics import move_floats


def _episodes(cfg: Config, mode: str, seed: int):
    """Endless fresh simulators on the default scene of ``seed``."""
    scene = scene_from_seed(cfg, seed)
    schedule = list(range(scene.n_users))
    k = 0
    while True:
        yield Simulator(cfg, scene, schedule, mode, np.random.default_rng(k))
        k += 1


def _run_steps(cfg: Config, mode: str, actions: np.ndarray, seed: int) -> tuple[float, dict]:
    """Seconds for all actions through ``Simulator.step`` (construction included)."""
    sims = _episodes(cfg, mode, seed)
    sim, stats = next(sims), {"episodes": 1, "averted": 0, "crashes": 0, "served_slots": 0}
    t0 = time.perf_counter()
    for a in actions:
        out = sim.step(a)
        stats["averted"] += out.averted
        stats["crashes"] += out.crash
        stats["served_slots"] += out.served_user >= 0
        if out.done or out.t >= cfg.slot.max_slots:
            sim = next(sims)
            stats["episodes"] += 1
    return time.perf_counter() - t0, stats


def _outcome(sim: Simulator, p: tuple, q: tuple, pieces: tuple) -> SlotOutcome:
    """The SlotOutcome that ``step`` builds from one slot's pieces (same work)."""
    (averted, crash), (revealed, covered), (served, rate, bits, completed), target = pieces
    new = sim._pos
    return _make_outcome(
        t=sim.t,
        position_m=sim.position_m,
        proposed_m=_frozen(q),
        speed_mps=0.0,
        averted=averted,
        crash=crash,
        clamped=False,
        moved_m=math.dist(p, new),
        target_user=target,
        target_dist_before_m=sim._dist_to(target, p),
        target_dist_after_m=sim._dist_to(target, new),
        served_user=served,
        rate_uk_bps=rate,
        bits=bits,
        completed_user=completed,
        revealed_cells=revealed,
        covered_cells=covered,
        done=not sim._queue,
    )


def _run_phases(cfg: Config, mode: str, actions: np.ndarray, seed: int) -> dict[str, float]:
    """Seconds per phase, running the phases of ``Simulator.step`` one by one."""
    sims = _episodes(cfg, mode, seed)
    sim = next(sims)
    clock = time.perf_counter
    names = ("propose", "shield_crash_move", "sense_cover", "service", "outcome")
    spent = dict.fromkeys(names, 0.0)
    v_max, slot_s = cfg.uav.v_max_mps, cfg.slot.slot_s
    for a in actions:
        t0 = clock()
        p = sim._pos
        q, _ = move_floats(p, a, v_max, slot_s)
        sim.t += 1
        target = sim.target_user()
        t1 = clock()
        flown = sim._fly(p, q)
        t2 = clock()
        sensed = sim._sense_and_cover()
        t3 = clock()
        service = sim._serve(target)
        t4 = clock()
        _outcome(sim, p, q, (flown, sensed, service, target))
        t5 = clock()
        for name, dt in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
            spent[name] += dt
        if not sim._queue or sim.t >= cfg.slot.max_slots:
            sim = next(sims)
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slots", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--mode", default="twin", choices=SHIELD_MODES)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cfg = Config()
    actions = np.random.default_rng(args.seed).uniform(-1.0, 1.0, (args.slots, 3))
    _run_steps(cfg, args.mode, actions[:1000], args.seed)  # warm-up
    runs = [_run_steps(cfg, args.mode, actions, args.seed) for _ in range(args.repeats)]
    best_s, stats = min(runs, key=lambda r: r[0])
    phases = [_run_phases(cfg, args.mode, actions, args.seed) for _ in range(args.repeats)]
    per_phase = {k: min(p[k] for p in phases) / args.slots * 1e6 for k in phases[0]}
    slots_per_s = args.slots / best_s
    us_per_slot = 1e6 / slots_per_s
    phase_sum = sum(per_phase.values())
    print(f"mode {args.mode}: {args.slots} slots x {args.repeats} repeats, {stats}")
    print(f"best {best_s:.3f} s -> {slots_per_s:,.0f} slots/s ({us_per_slot:.1f} us/slot)")
    for name, us in per_phase.items():
        print(f"  {name:18s} {us:6.1f} us/slot")
    print(f"  {'sum of phases':18s} {phase_sum:6.1f} us/slot (timed one by one)")
    result = {
        "slots_per_s": round(slots_per_s, 1),
        "us_per_slot": round(us_per_slot, 2),
        "phase_us": {k: round(v, 2) for k, v in per_phase.items()},
        "phase_sum_us": round(phase_sum, 2),
        "mode": args.mode,
        "slots": args.slots,
        **stats,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
