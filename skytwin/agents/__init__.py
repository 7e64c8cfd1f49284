"""skytwin.agents: networks, replay buffer and the TD3/DDPG agent (torch, numpy, spaces only)."""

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
