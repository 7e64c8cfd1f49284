"""Today's TD3 update against two faster ways to run it, side by side (issue 22, item 5).

Three ways to do the same TD3 iteration (critics, then actor and soft targets every
``policy_delay``) on the same batches, from the same initial networks:

- ``today``: :meth:`skytwin.agents.TD3Agent.update` as training runs it (fused Adam,
  ``_foreach`` soft update, one critic call per critic);
- ``vmap``: both critics (and both target critics) in one call, their parameters stacked
  with ``torch.func.stack_module_state`` and evaluated with ``torch.vmap`` over
  ``torch.func.functional_call``; fused Adam over the stacked parameters (``mlp`` only:
  the conv presets' critic heads are already one batched matmul, ``GroupedHeads``);
- ``compile``: today's update with the actor, critics and their targets wrapped by
  ``torch.compile`` (``TD3Agent(compile_networks=True)``, ``skytwin train --compile``;
  inductor, the C++ CPU backend); the time of the first updates (the compiling) is
  reported apart.

For each it prints the wall and CPU milliseconds per update (the CPU time of a one-thread
run is what an update costs on an idle core, even on a shared machine) and the largest
difference of the critic parameters from ``today``'s after the same updates, so a reader
sees whether a faster way would also change what is learned (any change in rounding
changes every trained run).

    .venv/bin/python benchmarks/td3_variants.py --presets mlp compact --updates 300

The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time

import numpy as np
import torch
from td3_update import ACT, _filled_buffer, obs_space  # noqa: E402  (benchmarks/ folder)
from torch.func import functional_call, stack_module_state
from torch.nn import functional

from skytwin.agents import TD3Agent, td3
from skytwin.agents.td3 import _soft_update
from skytwin.config import TD3Config


class VmapCritics:
    """The agent's critics and target critics as stacked parameters, evaluated in one call."""

    def __init__(self, agent: TD3Agent) -> None:
        self.agent = agent
        self.base = copy.deepcopy(agent.critics[0]).to("meta")
        params, buffers = stack_module_state(list(agent.critics))
        self.params = {k: v.detach().clone().requires_grad_(True) for k, v in params.items()}
        self.buffers = buffers
        tparams, _ = stack_module_state(list(agent.critic_targets))
        self.target_params = {k: v.detach().clone() for k, v in tparams.items()}
        self.opt = torch.optim.Adam(self.params.values(), lr=agent.cfg.lr, fused=True)

    def q(self, params: dict, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """(n_critics, B) values of every critic at (obs, actions)."""

        def one(p, b, o, a):
            return functional_call(self.base, (p, b), (o, a))

        return torch.vmap(one, in_dims=(0, 0, None, None))(params, self.buffers, obs, actions)

    def update(self, batch) -> None:
        """The iteration of :meth:`TD3Agent.update` with the critics in one call."""
        agent, cfg = self.agent, self.agent.cfg
        with torch.no_grad():
            noise = torch.randn(batch.actions.shape, generator=agent.generator)
            clipped = (noise * cfg.target_noise).clamp(
                -cfg.target_noise_clip, cfg.target_noise_clip
            )
            next_action = (agent.actor_target(batch.next_obs) + clipped).clamp(-1.0, 1.0)
            min_q = self.q(self.target_params, batch.next_obs, next_action).min(dim=0).values
            target_q = batch.rewards + cfg.gamma * (1.0 - batch.terminated) * min_q
        qs = self.q(self.params, batch.obs, batch.actions)
        loss = functional.mse_loss(qs, target_q.expand_as(qs)) * qs.shape[0]
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        agent.n_updates += 1
        if agent.n_updates % cfg.policy_delay == 0:
            frozen = {k: v.detach() for k, v in self.params.items()}
            pi = agent.actor(batch.obs)
            actor_loss = -self.q(frozen, batch.obs, pi)[0].mean()
            agent.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            agent.actor_opt.step()
            with torch.no_grad():
                targets, online = list(self.target_params.values()), list(self.params.values())
                torch._foreach_mul_(targets, 1.0 - cfg.tau)
                torch._foreach_add_(targets, online, alpha=cfg.tau)
            _soft_update(agent.actor_target, agent.actor, cfg.tau)

    def critic_params(self) -> list[torch.Tensor]:
        """The critics' parameters in the order of today's agent."""
        n = len(self.agent.critics)
        names = [k for k, _ in self.agent.critics[0].named_parameters()]
        return [self.params[k][i] for i in range(n) for k in names]


def _agent(preset: str, batch: int, compiled: bool = False) -> TD3Agent:
    cfg = TD3Config(batch_size=batch)
    return TD3Agent(obs_space(preset), ACT, cfg, preset, seed=0, compile_networks=compiled)


def _critic_params(agent: TD3Agent) -> list[torch.Tensor]:
    return [p for c in agent.critics for p in c.parameters()]


def _max_diff(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    with torch.no_grad():
        return max(float((x - y).abs().max()) for x, y in zip(a, b, strict=True))


def _timed(step, batches: list) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    for b in batches:
        step(b)
    n = len(batches)
    return (time.perf_counter() - t0) / n * 1e3, (time.process_time() - c0) / n * 1e3


def compare(preset: str, batch: int, n: int, warmup: int) -> dict:
    """The three ways on the same ``warmup + n`` batches; times over the last ``n``."""
    rng = np.random.default_rng(0)
    ref = _agent(preset, batch)
    buf = _filled_buffer(ref, 1024, torch.device("cpu"), rng)
    batches = [buf.sample(batch, rng) for _ in range(warmup + n)]
    out: dict = {"preset": preset, "batch": batch, "timed_updates": n, "warmup": warmup}
    _timed(ref.update, batches[:warmup])
    today_ms, today_cpu = _timed(ref.update, batches[warmup:])
    out["today"] = {"ms_per_update": round(today_ms, 3), "cpu_ms_per_update": round(today_cpu, 3)}
    reference = _critic_params(ref)
    if preset == "mlp":
        agent = _agent(preset, batch)
        v = VmapCritics(agent)
        _timed(v.update, batches[:warmup])
        ms, cpu = _timed(v.update, batches[warmup:])
        out["vmap"] = {
            "ms_per_update": round(ms, 3),
            "cpu_ms_per_update": round(cpu, 3),
            "speedup": round(today_ms / ms, 3),
            "max_param_diff": _max_diff(v.critic_params(), reference),
        }
    agent = _agent(preset, batch, compiled=True)
    t0 = time.perf_counter()
    _timed(agent.update, batches[:warmup])
    compile_s = time.perf_counter() - t0
    ms, cpu = _timed(agent.update, batches[warmup:])
    out["compile"] = {
        "ms_per_update": round(ms, 3),
        "cpu_ms_per_update": round(cpu, 3),
        "speedup": round(today_ms / ms, 3),
        "first_updates_s": round(compile_s, 2),
        "max_param_diff": _max_diff(_critic_params(agent), reference),
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="+", default=["mlp", "compact"])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--compile-backend", default=td3.COMPILE_BACKEND, help="aot_eager: quick")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    td3.COMPILE_BACKEND = args.compile_backend
    results = []
    for preset in args.presets:
        r = compare(preset, args.batch, args.updates, args.warmup)
        results.append(r)
        line = f"{preset:8s} today {r['today']['ms_per_update']:.2f} ms"
        for k in ("vmap", "compile"):
            if k in r:
                line += (
                    f" | {k} {r[k]['ms_per_update']:.2f} ms (x{r[k]['speedup']:.2f}, "
                    f"CPU {r[k]['cpu_ms_per_update']:.2f} ms, params differ by "
                    f"{r[k]['max_param_diff']:.1e})"
                )
        print(line, flush=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    meta = {"threads": args.threads, "compile_backend": args.compile_backend}
    print(json.dumps({"results": results} | meta | {"load_avg_1min": load}))


if __name__ == "__main__":
    main()
