"""What a training run checks before it starts or resumes, with the error it gives.

What: a resumed run must be the same method, seed and config as the one it continues
(or say what changed, with ``--allow-changes``), at the same number of envs, with steps
and wall time left; a fresh run must take at least one update and fit the batched env
when ``envs`` > 1. Each refusal is a :class:`TrainingError` naming the value and the way
on. Why apart: these are the command line's bad-input rules, read before any work.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from skytwin.agents.logbook import CHECKPOINT
from skytwin.config import Config, to_dict
from skytwin.learning.learner import TrainingError
from skytwin.learning.spec import RunSpec, td3_config
from skytwin.methods import Method


def run_identity(method: Method, spec: RunSpec, cfg: Config) -> dict[str, Any]:
    """What a resumed run must share with the run it continues: method, seed, config."""
    return {"method": method.name, "seed": spec.seed, "config": to_dict(cfg)}


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for key, value in tree.items():
        out |= _flat(value, f"{prefix}.{key}" if prefix else str(key))
    return out


def identity_changes(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """The fields where two :func:`run_identity` records differ, as ``"name: a -> b"``."""
    old, new = _flat(saved), _flat(now)
    return [
        f"{key}: {old.get(key)!r} -> {new.get(key)!r}"
        for key in sorted(old.keys() | new.keys())
        if old.get(key) != new.get(key)
    ]


def resume_state(out: Path) -> dict[str, Any]:
    """The checkpoint in ``out`` to resume from; a missing or corrupt one is a TrainingError."""
    from skytwin.agents.checkpoint import CheckpointError, load_checkpoint

    try:
        return load_checkpoint(out / CHECKPOINT, required=("agent", "counters"))
    except CheckpointError as err:
        raise TrainingError(f"cannot resume: {err}") from err


def saved_identity(state: dict[str, Any], out: Path) -> dict[str, Any] | None:
    """The checkpoint's identity (older checkpoints: from ``policy_last.pt``'s record)."""
    if "identity" in state:
        return state["identity"]
    from skytwin.agents.checkpoint import CheckpointError, load_checkpoint

    try:
        meta = load_checkpoint(out / "policy_last.pt", required=("meta",))["meta"]
    except CheckpointError:
        return None
    return {"method": meta.get("method"), "seed": meta.get("seed"), "config": meta.get("config")}


def check_resume(
    saved: dict[str, Any] | None, now: dict[str, Any], out: Path, allow_changes: bool
) -> list[str]:
    """Refuse to resume another method's run, or (unless allowed) other settings."""
    if saved is None:
        return []
    if saved["method"] != now["method"]:
        raise TrainingError(
            f"cannot resume: the run in {out} belongs to method {saved['method']!r}, not "
            f"{now['method']!r}; pass --method {saved['method']} or choose another --out"
        )
    changes = identity_changes(saved, now)
    if changes and not allow_changes:
        raise TrainingError(
            f"cannot resume: the run in {out} was started with other settings "
            f"({'; '.join(changes)}); pass the same --seed and --config, or --allow-changes "
            "to resume anyway (recorded in policy.json)"
        )
    return changes


def resumed_spec(spec: RunSpec, state: dict[str, Any]) -> RunSpec:
    """``spec`` with the buffer size (off-policy) and preset of the run being resumed."""
    agent = state["agent"]
    if "buffer_size" not in agent["cfg"]:  # an on-policy agent keeps no buffer
        return dataclasses.replace(spec, preset=agent["preset"])
    size = int(agent["cfg"]["buffer_size"])
    return dataclasses.replace(spec, buffer_size=size, preset=agent["preset"])


def check_steps(method: Method, spec: RunSpec, cfg: Config, state, out: Path) -> None:
    """Refuse a run that would take no update, or a resume already at ``spec.steps``."""
    if state is not None:
        step = int(state["counters"]["step"])
        if spec.steps <= step:
            raise TrainingError(
                f"--steps {spec.steps}: the run in {out} is already at step {step}; pass "
                f"--steps above it to go on"
            )
        _check_cap_left(spec, float(state["counters"]["wall_s"]), out)
        return
    starts = 0 if method.algo == "ppo" else td3_config(method, spec, cfg).learning_starts
    if spec.steps <= starts:
        raise TrainingError(
            f"--steps {spec.steps} <= learning starts {starts}: the run would take no update; "
            f"pass more --steps or a smaller --learning-starts"
        )


def check_envs(method: Method, spec: RunSpec, cfg: Config, state, out: Path) -> None:
    """Refuse ``envs`` > 1 for what the batched env cannot fly, or a resume at another N."""
    if state is not None and int(state.get("envs", 1)) != spec.envs:
        saved = int(state.get("envs", 1))
        raise TrainingError(
            f"--envs {spec.envs}: the run in {out} was trained with --envs {saved} (its buffer"
            f" and streams are laid out for that); pass --envs {saved}"
        )
    if spec.envs == 1 and method.algo != "ppo":  # PPO steps the batched env even of 1
        return
    if method.teacher:
        raise TrainingError(
            f"--envs {spec.envs}: {method.name} is taught by the {method.teacher!r} rule, which "
            "acts on one env; train it with --envs 1"
        )
    from skytwin.env.factory import make_vec_env

    try:
        make_vec_env(method, cfg, 1).close()
    except ValueError as err:
        raise TrainingError(f"--envs {spec.envs}: {method.name}: {err}") from None


def _check_cap_left(spec: RunSpec, wall_s: float, out: Path) -> None:
    """Refuse a resume whose ``--max-minutes`` the run has already spent (no step would run)."""
    if spec.max_minutes is not None and wall_s >= 60.0 * spec.max_minutes:
        raise TrainingError(
            f"--max-minutes {spec.max_minutes:g}: the run in {out} has already trained "
            f"{wall_s / 60:.1f} min (the cap counts the whole run); raise it or leave it out"
        )
