"""Benchmark: LawnEnv.step with uniform random actions on the default scenario.

K = 10 GUs, 8 buildings, 100 x 100 maps, twin shield; the observation is rendered every
step. Only step() is timed; resets (a new city plus its schedule, after each 500-slot
episode) are timed apart. Run on one core:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/env_step.py --steps 20000

``--profile`` first prints where the step time goes (env.step, of which simulator.step,
observation build and reward terms; cumulative microseconds per step under cProfile,
which inflates every number but keeps the proportions roughly).

``--scene FILE`` also times a scenario file (``skytwin scene``; for example the shipped
real city ``skytwin/data/scenes/helsinki.json``, hundreds of buildings): every reset
flies that city again. Both rows come from one run, side by side.

The last line printed is a JSON object with "steps_per_s" (the default scenario) and,
with ``--scene``, "scene_file" (the same figures on the file).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from skytwin.env.lawn import LawnEnv


def run(steps: int, shield: str, seed: int, scene_path: str | None = None) -> dict:
    options, env = None, LawnEnv(shield=shield)
    if scene_path:
        from skytwin.scenes.file import load_scene_file

        scene_file = load_scene_file(scene_path)
        env = LawnEnv(shield=shield, config=scene_file.config())
        options = {"scene": scene_file.scene()}
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, 3)).astype(np.float32)
    step_s = reset_s = 0.0
    resets = 1
    t0 = time.perf_counter()
    env.reset(seed=seed, options=options)
    reset_s += time.perf_counter() - t0
    for i in range(steps):
        t0 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(actions[i])
        t1 = time.perf_counter()
        step_s += t1 - t0
        if terminated or truncated:
            env.reset(options=options)
            reset_s += time.perf_counter() - t1
            resets += 1
    return {
        "scene": scene_path or "generated default",
        "buildings_boxes": int(len(env.unwrapped.sim.scene.box_min_m)),
        "steps": steps,
        "shield": shield,
        "steps_per_s": steps / step_s,
        "step_us": 1e6 * step_s / steps,
        "resets": resets,
        "reset_ms": 1e3 * reset_s / resets,
        "steps_per_s_with_resets": steps / (step_s + reset_s),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
    }


def profile(steps: int, shield: str, seed: int) -> dict:
    """Where step() time goes: cumulative seconds per step in the main callees [us]."""
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    run(steps, shield, seed)
    prof.disable()
    stats = pstats.Stats(prof).stats
    wanted = {
        ("lawn.py", "step"): "env_step",
        ("simulator.py", "step"): "simulator_step",
        ("observation.py", "build"): "observation",
        ("reward.py", "reward_terms"): "reward",
    }
    out = {}
    for (path, _, name), (_, _, _, cum, _) in stats.items():
        key = wanted.get((os.path.basename(path), name))
        if key:
            out[key + "_us"] = 1e6 * cum / steps
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--shield", default="twin")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="print a time breakdown first")
    parser.add_argument("--scene", help="also time this scenario file")
    args = parser.parse_args()
    if args.profile:
        print(
            json.dumps({"profile (cProfile-inflated)": profile(args.steps, args.shield, args.seed)})
        )
    result = run(args.steps, args.shield, args.seed)
    if args.scene:
        result["scene_file"] = run(args.steps, args.shield, args.seed, args.scene)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
