"""Atomic checkpoint files and clear errors when one is missing or corrupt.

A checkpoint is a dict of plain Python values and torch tensors written with
``torch.save`` to a temporary file in the same folder, flushed to disk, then moved over
the target with ``os.replace``: a crash mid-write leaves the previous checkpoint whole.
Loading uses ``torch.load(weights_only=True)``, so a file can hold no executable code.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import torch


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, corrupt or lacks what was asked of it."""

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"checkpoint {str(path)!r}: {problem}")
        self.path = Path(path)
        self.problem = problem


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` to ``path`` atomically (tmp file + fsync + os.replace).

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(path: str | Path, required: Iterable[str] = ()) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint` onto the CPU.

    Args:
        path: the checkpoint file.
        required: top-level keys it must hold.

    Raises:
        CheckpointError: if the file is missing, cannot be unpickled, is not a dict or
            lacks a required key; the message names the path and the problem.
    """
    path = Path(path)
    if path.is_dir():
        raise CheckpointError(path, "is a folder, not a checkpoint or policy file")
    if not path.is_file():
        raise CheckpointError(path, "no such file (nothing to load or resume from)")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a damaged file
        raise CheckpointError(
            path,
            "corrupt, truncated or not a checkpoint written by skytwin "
            f"(torch.load: {_first_sentence(err)})",
        ) from err
    if not isinstance(state, dict):
        raise CheckpointError(path, f"holds a {type(state).__name__}, not a checkpoint dict")
    missing = [key for key in required if key not in state]
    if missing:
        raise CheckpointError(path, f"lacks {missing}; it has {sorted(state)}")
    return state


def _first_sentence(err: Exception) -> str:
    """The error's first sentence, whole (torch's messages run on for lines)."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    text = text.split(". ")[0].rstrip(".")
    if len(text) < 8:  # an opcode or errno alone ("101") says nothing to a reader
        return f"{type(err).__name__} {text}: the file is neither a zip archive nor a pickle"
    return text


POLICY_KIND = "skytwin.Policy"


def save_policy(agent: Any, path: str | Path, meta: dict) -> Path:
    """Write the deployable part of a trained agent: its actor weights and ``meta``.

    ``skytwin.agents.policies.load_agent_policy`` flies the file.

    Args:
        agent: a ``skytwin.agents.td3.TD3Agent``.
        path: the ``.pt`` file (written atomically).
        meta: plain values (config, seed, steps, ...), kept in the file.
    """
    actor = {k: v.detach().cpu() for k, v in agent.actor.state_dict().items()}
    state = {
        "kind": POLICY_KIND,
        "preset": agent.preset,
        "obs_shape": list(agent.obs_space.shape),
        "action_dim": agent.action_dim,
        "actor": actor,
        "meta": meta,
    }
    return save_checkpoint(path, state)
