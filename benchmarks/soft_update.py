"""The target networks' soft update, three ways side by side, per preset (issue 22, item 5).

``theta' <- tau theta + (1 - tau) theta'`` over the critics and the actor of a
:class:`skytwin.agents.TD3Agent`: parameter by parameter ``mul_`` + ``add_`` (the
update before), ``torch._foreach_mul_`` / ``_foreach_add_`` (one call per list: what
``skytwin.agents.td3._soft_update`` does now, bit for bit the same), and
``torch._foreach_lerp_`` (one fused call).
Reports microseconds per update for each, and the largest difference of the results from
today's (lerp rounds differently: ``a + w (b - a)`` against ``(1 - w) a + w b``).

    .venv/bin/python benchmarks/soft_update.py --presets compact mlp --repeats 200

The last line is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import torch
from td3_update import ACT, obs_space  # noqa: E402  (benchmarks/ is the script's folder)

from skytwin.agents import TD3Agent
from skytwin.agents.td3 import _soft_update
from skytwin.config import TD3Config


def _pairs(agent: TD3Agent) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    targets = [*agent.critic_targets.parameters(), *agent.actor_target.parameters()]
    online = [*agent.critics.parameters(), *agent.actor.parameters()]
    return targets, online


def _all(agent: TD3Agent) -> list[torch.Tensor]:
    targets, online = _pairs(agent)
    return targets + online


def _per_parameter(agent: TD3Agent, tau: float) -> None:
    with torch.no_grad():
        for p_target, p_online in zip(*_pairs(agent), strict=True):
            p_target.mul_(1.0 - tau).add_(p_online, alpha=tau)


def _foreach(agent: TD3Agent, tau: float) -> None:
    _soft_update(agent.critic_targets, agent.critics, tau)
    _soft_update(agent.actor_target, agent.actor, tau)


def _lerp(agent: TD3Agent, tau: float) -> None:
    targets, online = _pairs(agent)
    with torch.no_grad():
        torch._foreach_lerp_(targets, online, tau)


VARIANTS = {"per_parameter": _per_parameter, "foreach": _foreach, "foreach_lerp": _lerp}


def measure(preset: str, repeats: int, tau: float = 0.005) -> dict:
    """Microseconds per soft update of each variant, and its difference from today's."""
    torch.manual_seed(0)
    base = TD3Agent(obs_space(preset), ACT, TD3Config(), preset=preset)
    for p in [*base.critics.parameters(), *base.actor.parameters()]:
        with torch.no_grad():
            p.add_(torch.randn_like(p) * 0.01)  # online != target, so the update moves them
    out = {"preset": preset, "parameters": sum(p.numel() for p in _pairs(base)[0])}
    reference = None
    for name, fn in VARIANTS.items():
        agent = TD3Agent(obs_space(preset), ACT, TD3Config(), preset=preset)
        with torch.no_grad():
            for dst, src in zip(_all(agent), _all(base), strict=True):
                dst.copy_(src)
        fn(agent, tau)  # warm-up, and the one step compared
        result = torch.cat([t.detach().flatten() for t in _pairs(agent)[0]])
        reference = result if reference is None else reference
        start = time.perf_counter()
        for _ in range(repeats):
            fn(agent, tau)
        out[f"{name}_us"] = 1e6 * (time.perf_counter() - start) / repeats
        out[f"{name}_max_abs_diff"] = float((result - reference).abs().max())
    out["speedup_foreach_lerp"] = out["per_parameter_us"] / out["foreach_lerp_us"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="+", default=["compact", "mlp"])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = [measure(p, args.repeats) for p in args.presets]
    for r in rows:
        print(
            f"{r['preset']:8s} {r['parameters']:>9d} params: per parameter "
            f"{r['per_parameter_us']:.0f} us, foreach {r['foreach_us']:.0f} us, foreach_lerp "
            f"{r['foreach_lerp_us']:.0f} us (x{r['speedup_foreach_lerp']:.2f}; max diff "
            f"{r['foreach_lerp_max_abs_diff']:.1e})"
        )
    print(json.dumps({"threads": args.threads, "results": rows}))


if __name__ == "__main__":
    main()
