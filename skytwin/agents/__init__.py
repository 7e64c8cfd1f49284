"""skytwin.agents: networks, replay buffer and the TD3/DDPG agent (torch, numpy, spaces only).

The names below are loaded on first use (PEP 562), so that importing a module of this
package that needs no torch (:mod:`skytwin.agents.policies`, which the evaluation, the
mission job and the planners import) does not load torch with it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from skytwin.agents.buffer import (
        QUANT_ERROR_BOUND,
        Batch,
        BufferMemoryError,
        ReplayBuffer,
        available_memory_bytes,
    )
    from skytwin.agents.checkpoint import (
        POLICY_KIND,
        CheckpointError,
        load_checkpoint,
        save_checkpoint,
        save_policy,
    )
    from skytwin.agents.networks import PRESETS, make_networks, n_parameters
    from skytwin.agents.td3 import NonFiniteLossError, TD3Agent, ddpg_config, resolve_device

__all__ = [
    "POLICY_KIND",
    "PRESETS",
    "QUANT_ERROR_BOUND",
    "Batch",
    "BufferMemoryError",
    "CheckpointError",
    "NonFiniteLossError",
    "ReplayBuffer",
    "TD3Agent",
    "available_memory_bytes",
    "ddpg_config",
    "load_checkpoint",
    "make_networks",
    "n_parameters",
    "resolve_device",
    "save_checkpoint",
    "save_policy",
]

_HOME = {
    "buffer": ("QUANT_ERROR_BOUND", "Batch", "BufferMemoryError", "ReplayBuffer",
               "available_memory_bytes"),
    "checkpoint": ("POLICY_KIND", "CheckpointError", "load_checkpoint", "save_checkpoint",
                   "save_policy"),
    "networks": ("PRESETS", "make_networks", "n_parameters"),
    "td3": ("NonFiniteLossError", "TD3Agent", "ddpg_config", "resolve_device"),
}  # fmt: skip
_MODULE_OF = {name: module for module, names in _HOME.items() for name in names}
"""Each name of ``__all__`` -> the module of this package that defines it."""


def __getattr__(name: str) -> Any:
    """The exported ``name``, imported from its module on first use."""
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"skytwin.agents.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_MODULE_OF})
