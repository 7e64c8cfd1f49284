"""Benchmark: the batched env (N missions stepped together) against N single envs in a loop.

For the paper's state (``dt-td3``: (2, 100, 100) maps, twin shield) and the ego state
(``dt-td3-ego``: the 240-entry vector, target frame), at N = 1, 8, 64, 256, one thread:
env steps a second of ``skytwin.env.factory.make_vec_env`` (``LawnVectorEnv``; its
observations copied, as ``SyncVectorEnv`` does, and not copied, ``copy=False``) and of
N ``make_env`` envs stepped one after the other, uniform random actions, the paper's
config. Each point runs ``--slots`` steps of every mission (520 by default: every
mission ends and resets at least once). A reset (a new city and its adaptive-SA
schedule, the same code in both) is timed apart: ``steps_per_s`` leaves it out (as
``env_step.py`` does), ``steps_per_s_with_resets`` keeps it in. Run on one core:

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/vector_step.py

The last line printed is a JSON object; ``ratio_at_64`` holds batched / loop at N = 64
per state (resets left out; ``..._nocopy`` without the copy, ``..._with_resets`` with
them).
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from skytwin.config import Config  # noqa: E402
from skytwin.env.factory import make_env, make_vec_env  # noqa: E402
from skytwin.methods import get_method  # noqa: E402

STATES = {"maps": "dt-td3", "ego": "dt-td3-ego"}


class _ResetClock:
    """Wraps a callable and adds up the seconds spent in it."""

    def __init__(self, fn):
        self.fn, self.seconds = fn, 0.0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0


def batched(method_name: str, n: int, slots: int, seed: int, copy: bool) -> dict:
    env = make_vec_env(get_method(method_name), Config(), n, copy=copy)
    env.reset(seed=seed)
    env.step(np.zeros((n, 3), np.float32))  # compiled kernels loaded
    clock = _ResetClock(env._start)
    env._start = clock
    actions = np.random.default_rng(seed).uniform(-1, 1, (slots, n, 3)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    total = time.perf_counter() - t0
    return _rates(n * slots, total - clock.seconds, total)


def loop(method_name: str, n: int, slots: int, seed: int) -> dict:
    envs = [make_env(get_method(method_name), Config()) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    actions = np.random.default_rng(seed).uniform(-1, 1, (slots, n, 3)).astype(np.float32)
    step_s = reset_s = 0.0
    for a in actions:
        for i, env in enumerate(envs):
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(a[i])
            t1 = time.perf_counter()
            step_s += t1 - t0
            if terminated or truncated:
                env.reset()
                reset_s += time.perf_counter() - t1
    return _rates(n * slots, step_s, step_s + reset_s)


def _rates(steps: int, step_s: float, total_s: float) -> dict:
    return {"steps_per_s": steps / step_s, "steps_per_s_with_resets": steps / total_s}


def run(sizes: list[int], slots: int, seed: int) -> dict:
    rows, ratio, ratio_nocopy, ratio_resets = [], {}, {}, {}
    for state, name in STATES.items():
        for n in sizes:
            row = {"state": state, "method": name, "n": n}
            row["loop"] = loop(name, n, slots, seed)
            row["batched"] = batched(name, n, slots, seed, copy=True)
            row["batched_nocopy"] = batched(name, n, slots, seed, copy=False)
            base = row["loop"]["steps_per_s"]
            row["ratio"] = row["batched"]["steps_per_s"] / base
            row["ratio_nocopy"] = row["batched_nocopy"]["steps_per_s"] / base
            row["ratio_with_resets"] = (
                row["batched"]["steps_per_s_with_resets"] / row["loop"]["steps_per_s_with_resets"]
            )
            print(json.dumps(row), flush=True)
            rows.append(row)
            if n == 64:
                ratio[state], ratio_nocopy[state] = row["ratio"], row["ratio_nocopy"]
                ratio_resets[state] = row["ratio_with_resets"]
    return {
        "slots_per_mission": slots,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "results": rows,
        "ratio_at_64": ratio,
        "ratio_at_64_nocopy": ratio_nocopy,
        "ratio_at_64_with_resets": ratio_resets,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,8,64,256", help="comma-separated N")
    parser.add_argument("--slots", type=int, default=520, help="steps of every mission")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(json.dumps(run(sizes, args.slots, args.seed)))


if __name__ == "__main__":
    main()
