"""TD3 updates per second at batch 256, 1 024 and 4 096, each preset on its own observations.

The conv presets (``compact``, ``compact-v1``, ``paper``) read the paper's 2 x 100 x 100
maps, ``mlp`` the egocentric vector of the ``*-ego`` methods. Each timed update samples
a batch from a quantised replay buffer holding what training stores (int8 network
inputs: the pooled maps for the conv presets with a pooling stem) and runs one TD3
iteration (the actor and targets every second one, policy_delay 2), so the rate is
what a training run gets from its learner. Runs on CPU, and on CUDA when
present. The paper preset is huge on a CPU: only a couple of its updates are timed.
Besides wall time it reports the process's CPU time per update: on a machine shared with
other jobs, the CPU time of a one-thread run is what the update costs on an idle core.

The learner against the machine's limit: the floating-point operations of one update are
counted by ``torch.utils.flop_counter.FlopCounterMode`` (matrix multiplies and
convolutions, forward and backward; elementwise work and Adam are not counted), the
achieved rate is that count over the measured time, and the machine's rate is a float32
``torch.mm`` of ``MATMUL_N`` x ``MATMUL_N`` at the same thread count, so
``share_of_matmul_rate`` says how close an update comes to what the CPU can do. The
matmul rate is measured in the same run, before each preset's updates.

Batches: larger ones run at a higher share of the matmul rate (the same work in fewer,
larger matrix products); ``skytwin train --envs N`` (N > 1) uses
``spec.VECTOR_BATCH``, and the JSON line says whether ``mlp`` reaches half the
matmul rate there (issue 36's target). Fewer updates are timed at larger batches
(``--updates`` x 256 / batch, at least 1).

    .venv/bin/python benchmarks/td3_update.py --presets compact mlp   # the issue's check
    .venv/bin/python benchmarks/td3_update.py --presets compact compact-v1 mlp paper
    .venv/bin/python benchmarks/td3_update.py --presets compact --threads 1 2

The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import torch
from gymnasium import spaces

from skytwin.agents import ReplayBuffer, TD3Agent, n_parameters
from skytwin.config import TD3Config
from skytwin.env.ego_state import ego_dim
from skytwin.threads import available_cores

MAPS = spaces.Box(-1.0, 1.0, (2, 100, 100), np.float32)
EGO = spaces.Box(-1.0, 1.0, (ego_dim(),), np.float32)
ACT = spaces.Box(-1.0, 1.0, (3,), np.float32)


def obs_space(preset: str) -> spaces.Box:
    """The observations a preset reads: the ego vector for ``mlp``, else the maps."""
    return EGO if preset == "mlp" else MAPS


def _filled_buffer(
    agent: TD3Agent, n: int, device: torch.device, rng: np.random.Generator
) -> ReplayBuffer:
    """A buffer of ``n`` random transitions stored as training stores them."""
    buf = ReplayBuffer(agent.input_space, ACT, capacity=n, device=device)
    shape = agent.obs_space.shape
    obs = agent.preprocess(rng.uniform(-1, 1, shape).astype(np.float32))
    for t in range(n):
        nxt = agent.preprocess(rng.uniform(-1, 1, shape).astype(np.float32))
        buf.add(obs, rng.uniform(-1, 1, 3), rng.normal(), nxt, False, t % 500 == 499)
        obs = nxt
    return buf


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


MATMUL_N = 1024


def matmul_gflops(device: torch.device, n: int = MATMUL_N, repeats: int = 5) -> float:
    """The best of ``repeats`` float32 n x n matrix multiplies, in GFLOP/s."""
    a = torch.randn(n, n, device=device)
    b = torch.randn(n, n, device=device)
    a @ b
    best = float("inf")
    for _ in range(repeats):
        _sync(device)
        t0 = time.perf_counter()
        a @ b
        _sync(device)
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best / 1e9


def update_flops(agent: TD3Agent, buf: ReplayBuffer, batch: int, rng) -> int:
    """Counted FLOPs of one critic-and-actor update (two iterations / 2, policy delay 2)."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        agent.update(buf.sample(batch, rng))
        agent.update(buf.sample(batch, rng))
    return counter.get_total_flops() // 2


def time_updates(preset: str, device: torch.device, batch: int, n: int, warmup: int) -> dict:
    rng = np.random.default_rng(0)
    space = obs_space(preset)
    agent = TD3Agent(space, ACT, TD3Config(batch_size=batch), preset=preset, device=device)
    buf = _filled_buffer(agent, max(1024, 2 * batch), device, rng)
    machine = matmul_gflops(device)
    for _ in range(warmup):
        agent.update(buf.sample(batch, rng))
    _sync(device)
    t0 = time.perf_counter()
    for _ in range(5):
        buf.sample(batch, rng)
    _sync(device)
    sample_s = (time.perf_counter() - t0) / 5
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        agent.update(buf.sample(batch, rng))
    _sync(device)
    per_update_s = (time.perf_counter() - t0) / n
    cpu_s = (time.process_time() - c0) / n
    flops = update_flops(agent, buf, batch, rng)
    achieved = flops / per_update_s / 1e9
    return {
        "preset": preset,
        "obs_shape": list(space.shape),
        "stored_shape": list(agent.input_space.shape),
        "device": str(device),
        "threads": torch.get_num_threads(),
        "batch": batch,
        "timed_updates": n,
        "actor_params": n_parameters(agent.actor),
        "critic_params": n_parameters(agent.critics[0]),
        "ms_per_update": round(per_update_s * 1e3, 2),
        "cpu_ms_per_update": round(cpu_s * 1e3, 2),
        "ms_sampling_per_batch": round(sample_s * 1e3, 2),
        "updates_per_s": round(1.0 / per_update_s, 3),
        "hours_per_100k_updates": round(per_update_s * 1e5 / 3600, 2),
        "counted_mflop_per_update": round(flops / 1e6, 2),
        "achieved_gflops": round(achieved, 3),
        "matmul_gflops": round(machine, 2),
        "share_of_matmul_rate": round(achieved / machine, 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="+", default=["compact", "mlp"])
    parser.add_argument("--batch", type=int, nargs="+", default=[256, 1024, 4096])
    parser.add_argument(
        "--updates", type=int, default=80, help="timed updates at batch 256 (not paper)"
    )
    parser.add_argument("--paper-updates", type=int, default=2, help="timed paper updates")
    parser.add_argument("--threads", type=int, nargs="+", default=[1])
    parser.add_argument("--cpu-only", action="store_true")
    args = parser.parse_args()
    devices = [torch.device("cpu")]
    if torch.cuda.is_available() and not args.cpu_only:
        devices.append(torch.device("cuda"))
    results = []
    for device in devices:
        for threads in args.threads if device.type == "cpu" else [args.threads[0]]:
            torch.set_num_threads(min(threads, available_cores()))
            for preset in args.presets:
                for batch in args.batch:
                    r = time_updates(preset, device, batch, *_counts(args, preset, batch, device))
                    results.append(r)
                    _print(r)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    summary = {"results": results, "ratio_to_mlp": ratios_to_mlp(results)}
    summary |= {"share_by_batch": shares_by_batch(results)} | vector_target(results)
    print(json.dumps(summary | {"cores": available_cores(), "load_avg_1min": load}))


def _counts(args: argparse.Namespace, preset: str, batch: int, device: torch.device) -> tuple:
    """(timed updates, warm-up updates): fewer at larger batches, a couple for paper."""
    if preset == "paper":
        return args.paper_updates, 1 if device.type == "cpu" else 3
    return max(1, args.updates * 256 // batch), 3


def _print(r: dict) -> None:
    print(
        f"{r['preset']:8s} {r['device']:5s} threads {r['threads']} batch {r['batch']}: "
        f"{r['ms_per_update']:9.1f} ms/update ({r['updates_per_s']:.2f}/s; CPU time "
        f"{r['cpu_ms_per_update']:.1f} ms; "
        f"sampling {r['ms_sampling_per_batch']:.1f} ms) -> 100k updates in "
        f"{r['hours_per_100k_updates']:.2f} h; actor {r['actor_params']:,} params; "
        f"{r['counted_mflop_per_update']:.1f} MFLOP, {r['achieved_gflops']:.2f} "
        f"GFLOP/s of the machine's {r['matmul_gflops']:.1f} (matmul)",
        flush=True,
    )


def shares_by_batch(results: list[dict]) -> dict[str, float]:
    """share_of_matmul_rate by ``preset/device/threads/batch``."""
    return {
        f"{r['preset']}/{r['device']}/{r['threads']}/{r['batch']}": r["share_of_matmul_rate"]
        for r in results
    }


def vector_target(results: list[dict]) -> dict:
    """Whether ``mlp`` reaches half the matmul rate on CPU at the batch of ``--envs`` > 1."""
    from skytwin.learning.spec import VECTOR_BATCH

    shares = [
        r["share_of_matmul_rate"]
        for r in results
        if (r["preset"], r["device"], r["batch"]) == ("mlp", "cpu", VECTOR_BATCH)
    ]
    met = bool(shares) and min(shares) >= 0.5
    return {"vector_batch": VECTOR_BATCH, "mlp_half_matmul_at_vector_batch": met}


def ratios_to_mlp(results: list[dict]) -> dict[str, float]:
    """ms_per_update of each preset over the mlp's, per device, thread count and batch."""
    mlp = {
        (r["device"], r["threads"], r["batch"]): r["ms_per_update"]
        for r in results
        if r["preset"] == "mlp"
    }
    out = {}
    for r in results:
        key = (r["device"], r["threads"], r["batch"])
        if key in mlp and r["preset"] != "mlp":
            out[f"{r['preset']}/{r['device']}/{r['threads']}/{r['batch']}"] = round(
                r["ms_per_update"] / mlp[key], 2
            )
    return out


if __name__ == "__main__":
    main()
