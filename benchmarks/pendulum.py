"""Our TD3 against Stable-Baselines3's TD3 on Pendulum-v1: same budget, same settings.

Settings (rl-baselines3-zoo's Pendulum-v1 TD3 entry where it has one, our choice where
noted): 20 000 env steps, Adam lr 1e-3, batch 256, gamma 0.98, buffer 200 000,
tau 0.005, policy delay 2, target noise 0.2 clipped at 0.5, Gaussian exploration noise
0.1 (both in [-1, 1] action units), one update per step, uniform random actions for
the first 1 000 steps (the zoo uses 10 000; 1 000 leaves more of the small budget for
learning), MLP 256-256 for both (the zoo's 400-300 replaced by our ``mlp`` preset's
size), one torch thread each. After training, each agent is evaluated deterministically
on the same 10 episodes (reset seeds 1 000 000 ... 1 000 009).

    .venv/bin/python benchmarks/pendulum.py                  # 3 seeds each, 2 jobs
    .venv/bin/python benchmarks/pendulum.py --steps 5000 --seeds 0

The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

from skytwin.agents import TD3Agent
from skytwin.config import TD3Config
from skytwin.learning.loop import RunConfig, evaluate, train

ENV = "Pendulum-v1"
EVAL_SEED, EVAL_EPISODES = 1_000_000, 10
HP = {"lr": 1e-3, "batch": 256, "gamma": 0.98, "buffer": 200_000, "tau": 0.005,
      "starts": 1_000, "noise": 0.1, "hidden": [256, 256]}  # fmt: skip


def run_ours(seed: int, steps: int) -> float:
    cfg = TD3Config(
        lr=HP["lr"], buffer_size=HP["buffer"], batch_size=HP["batch"], gamma=HP["gamma"],
        tau=HP["tau"], learning_starts=HP["starts"], exploration_noise=HP["noise"],
    )  # fmt: skip
    env = gym.make(ENV)
    agent = TD3Agent(env.observation_space, env.action_space, cfg, "mlp", "cpu", seed=seed)
    run = RunConfig(
        total_steps=steps, eval_every_steps=0, eval_episodes=EVAL_EPISODES, eval_seed=EVAL_SEED,
        checkpoint_every_episodes=10**6, checkpoint_buffer=False, seed=seed, threads=1,
        progress=False,
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as out:
        result = train(lambda: gym.make(ENV), lambda: gym.make(ENV), agent, run, out)
    return float(result.final_eval_return)


class _Sb3Policy:
    """Our evaluate() expects act(obs) in [-1, 1]."""

    def __init__(self, model) -> None:
        self.model = model

    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        return self.model.policy.scale_action(action)


def run_sb3(seed: int, steps: int) -> float:
    from stable_baselines3 import TD3
    from stable_baselines3.common.noise import NormalActionNoise

    env = gym.make(ENV)
    model = TD3(
        "MlpPolicy", env, learning_rate=HP["lr"], buffer_size=HP["buffer"],
        learning_starts=HP["starts"], batch_size=HP["batch"], tau=HP["tau"],
        gamma=HP["gamma"], train_freq=1, gradient_steps=1, policy_delay=2,
        target_policy_noise=0.2, target_noise_clip=0.5,
        action_noise=NormalActionNoise(np.zeros(1), HP["noise"] * np.ones(1)),
        policy_kwargs={"net_arch": HP["hidden"]}, seed=seed, device="cpu", verbose=0,
    )  # fmt: skip
    model.learn(total_timesteps=steps)
    return float(np.mean(evaluate(_Sb3Policy(model), gym.make(ENV), EVAL_EPISODES, EVAL_SEED)))


def _job(args: tuple[str, int, int]) -> dict:
    algo, seed, steps = args
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    ret = (run_ours if algo == "ours" else run_sb3)(seed, steps)
    return {"algo": algo, "seed": seed, "eval_return": ret, "wall_s": time.perf_counter() - t0}


def _table(rows: list[dict], seeds: list[int]) -> dict:
    by = {(r["algo"], r["seed"]): r for r in rows}
    print(f"{'seed':>4} | {'ours':>9} {'s':>6} | {'SB3':>9} {'s':>6}")
    for s in seeds:
        o, b = by[("ours", s)], by[("sb3", s)]
        print(f"{s:4d} | {o['eval_return']:9.1f} {o['wall_s']:6.0f} | "
              f"{b['eval_return']:9.1f} {b['wall_s']:6.0f}")  # fmt: skip
    summary = {}
    for algo in ("ours", "sb3"):
        rets = [by[(algo, s)]["eval_return"] for s in seeds]
        summary[algo] = {"mean": float(np.mean(rets)), "std": float(np.std(rets)), "all": rets}
    print(f"mean | {summary['ours']['mean']:9.1f} {'':6} | {summary['sb3']['mean']:9.1f}")
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel")
    args = parser.parse_args()
    jobs = [(algo, s, args.steps) for s in args.seeds for algo in ("ours", "sb3")]
    with mp.get_context("spawn").Pool(args.jobs) as pool:
        rows = []
        for row in pool.imap_unordered(_job, jobs):
            print(f"{row['algo']:4s} seed {row['seed']}: eval return {row['eval_return']:.1f} "
                  f"({row['wall_s']:.0f} s)", flush=True)  # fmt: skip
            rows.append(row)
    summary = _table(rows, args.seeds)
    ok = summary["ours"]["mean"] >= -250 and summary["ours"]["mean"] >= summary["sb3"]["mean"]
    print(json.dumps({"env": ENV, "steps": args.steps, "hyper_parameters": HP,
                      "eval_episodes": EVAL_EPISODES, "summary": summary, "runs": rows,
                      "target_met": bool(ok)}))  # fmt: skip


if __name__ == "__main__":
    main()
