"""PPO (Schulman et al. 2017), clipped objective, in the CleanRL manner, for vector states.

What: a Gaussian policy whose mean is the ``mlp`` preset's actor (tanh, so in [-1, 1]^A,
the same network and file as a TD3 actor: a trained PPO policy ships, loads and flies
as every learned method does), a state-independent log standard deviation, and a state
value network of the same widths. :meth:`PPOAgent.update` takes one rollout's
advantages and returns (generalised advantage estimation is the learner's,
``skytwin.learning.ppo``) through ``epochs`` passes of ``minibatches`` mini-batches:
the clipped surrogate, the value loss, an entropy bonus, gradients clipped by global
norm, Adam with the learning rate annealed linearly to 0 over the run.

Why written here rather than taken from Stable-Baselines3: the learner must step the
batched env (``skytwin.env.vector``) and fit the one training driver
(``skytwin.learning.driver``: its schedule, checkpoints, resume, validation and logs),
and ship its policy in the actor format every loader reads; SB3's PPO owns its own
loop, logger and files. The defaults are CleanRL's ``ppo_continuous_action.py`` where
they apply (lr 3e-4, gamma 0.99, lambda 0.95, clip 0.2, value coefficient 0.5, max
gradient norm 0.5, advantages normalised per mini-batch); a rollout is 64 slots of each
env, and each is passed over 4 times in 4 mini-batches (the PPO paper's many-actor
setting: CleanRL's 10 epochs of 32 mini-batches are sized for one env's 2 048 steps, and
at N = 64 envs cost three times the CPU per env step).

Randomness: the networks are initialised and the actions sampled from torch generators
seeded by ``seed``; the mini-batch order from the numpy ``rng`` the caller passes in.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from skytwin.agents.networks import PRESETS, MlpValue, make_networks
from skytwin.agents.td3 import NonFiniteLossError, resolve_device
from skytwin.config import Validated
from skytwin.config import ranged as _rng


@dataclass(frozen=True)
class PPOConfig(Validated):
    """PPO's hyper-parameters (CleanRL's continuous-action defaults where they apply)."""

    lr: float = _rng(3e-4, 0.0, 1.0, lo_open=True)
    """Adam learning rate at the start (annealed linearly to 0 over the run)."""
    rollout_slots: int = _rng(64, 1, 10**6)
    """Slots each env flies per rollout (a rollout is N x this many transitions)."""
    epochs: int = _rng(4, 1, 1000)
    """Passes over each rollout."""
    minibatches: int = _rng(4, 1, 10**4)
    """Mini-batches per pass."""
    gamma: float = _rng(0.99, 0.0, 1.0)
    """Discount factor."""
    gae_lambda: float = _rng(0.95, 0.0, 1.0)
    """GAE's lambda."""
    clip: float = _rng(0.2, 0.0, 10.0, lo_open=True)
    """The surrogate's ratio clip."""
    value_coef: float = _rng(0.5, 0.0, 100.0)
    """Weight of the value loss."""
    entropy_coef: float = _rng(0.0, 0.0, 10.0)
    """Weight of the entropy bonus."""
    max_grad_norm: float = _rng(0.5, 0.0, 1e6, lo_open=True)
    """Gradients are clipped to this global norm."""
    log_std_init: float = _rng(-0.5, -20.0, 2.0)
    """The policy's initial log standard deviation (every action component)."""


class PPOAgent:
    """A Gaussian policy over the ``mlp`` actor and a state value (module docstring).

    Args:
        obs_space: Box of (D,) vector observations.
        action_space: 1-D Box action space; the agent acts in [-1, 1]^A.
        cfg: hyper-parameters.
        preset: ``mlp`` (vector states only).
        device: torch device; ``None`` picks ``cuda`` when available, else ``cpu``.
        seed: seeds the network initialisation and the action sampling.
    """

    def __init__(
        self,
        obs_space: spaces.Box,
        action_space: spaces.Box,
        cfg: PPOConfig | None = None,
        preset: str = "mlp",
        device: str | torch.device | None = None,
        seed: int = 0,
    ) -> None:
        if preset != "mlp":
            raise ValueError(f"PPO flies vector states on the 'mlp' preset, not {preset!r}")
        self.cfg = cfg if cfg is not None else PPOConfig()
        self.preset, self.seed = preset, seed
        self.obs_space, self.action_space = obs_space, action_space
        self.device = resolve_device(device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            stem, actor, _ = make_networks(preset, obs_space, action_space, 1)
            value = MlpValue(obs_space.shape[0], PRESETS[preset])
        self.stem, self.actor, self.value = stem, actor.to(self.device), value.to(self.device)
        self.log_std = nn.Parameter(
            torch.full((self.action_dim,), self.cfg.log_std_init, device=self.device)
        )
        params = [*self.actor.parameters(), *self.value.parameters(), self.log_std]
        self.opt = torch.optim.Adam(params, lr=self.cfg.lr, eps=1e-5)
        self.generator = torch.Generator(self.device).manual_seed(seed + 1)
        self.n_updates = 0
        """Mini-batch updates done so far."""

    @property
    def action_dim(self) -> int:
        """Number of action components A."""
        return int(self.action_space.shape[0])

    def _obs(self, obs: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """The policy's mean actions (N, A) in [-1, 1]: how it flies once trained."""
        with torch.no_grad():
            return self.actor(self._obs(obs)).cpu().numpy()

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The mean action (A,) for one observation."""
        return self.act_batch(np.asarray(obs)[None])[0]

    def sample(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sampled actions (N, A), their log-probabilities (N,) and the values (N,)."""
        with torch.no_grad():
            x = self._obs(obs)
            mean, std = self.actor(x), self.log_std.exp()
            noise = torch.randn(mean.shape, generator=self.generator, device=self.device)
            action = mean + std * noise
            logp = torch.distributions.Normal(mean, std).log_prob(action).sum(1)
            return action.cpu().numpy(), logp.cpu().numpy(), self.value(x).cpu().numpy()

    def values(self, obs: np.ndarray) -> np.ndarray:
        """State values (N,)."""
        with torch.no_grad():
            return self.value(self._obs(obs)).cpu().numpy()

    def update(
        self, batch: dict[str, np.ndarray], rng: np.random.Generator, lr: float
    ) -> dict[str, float]:
        """``epochs`` passes of the clipped objective over ``batch``; the last losses.

        ``batch`` holds ``obs``, ``actions``, ``logp``, ``advantages`` and ``returns``
        (one row per transition).

        Raises:
            NonFiniteLossError: a loss became NaN or inf (that step is not applied).
        """
        cfg = self.cfg
        for group in self.opt.param_groups:
            group["lr"] = lr
        data = {k: torch.as_tensor(v, device=self.device) for k, v in batch.items()}
        n = len(data["obs"])
        size = max(1, n // cfg.minibatches)
        losses: dict[str, float] = {}
        for _ in range(cfg.epochs):
            order = rng.permutation(n)
            for start in range(0, n - size + 1, size):
                idx = torch.as_tensor(order[start : start + size], device=self.device)
                losses = self._step({k: v[idx] for k, v in data.items()})
        return losses

    def _step(self, mb: dict[str, torch.Tensor]) -> dict[str, float]:
        cfg = self.cfg
        mean, std = self.actor(mb["obs"]), self.log_std.exp()
        dist = torch.distributions.Normal(mean, std)
        logp = dist.log_prob(mb["actions"]).sum(1)
        ratio = (logp - mb["logp"]).exp()
        adv = mb["advantages"]
        if len(adv) > 1:  # a one-sample batch keeps its sign
            adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
        policy_loss = -torch.min(ratio * adv, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv).mean()
        value_loss = 0.5 * (self.value(mb["obs"]) - mb["returns"]).pow(2).mean()
        entropy = dist.entropy().sum(1).mean()
        loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
        if not torch.isfinite(loss).item():
            raise NonFiniteLossError(
                f"PPO loss is {loss.item()} at update {self.n_updates + 1}; the update was not "
                "applied (check rewards/observations for NaN or inf, or lower the learning rate)"
            )
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        params = [p for group in self.opt.param_groups for p in group["params"]]
        nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
        self.opt.step()
        self.n_updates += 1
        with torch.no_grad():
            approx_kl = ((ratio - 1) - (logp - mb["logp"])).mean()
        return {
            "actor_loss": policy_loss.item(),
            "critic_loss": value_loss.item(),
            "entropy": entropy.item(),
            "approx_kl": approx_kl.item(),
        }

    def state_dict(self) -> dict[str, Any]:
        """The whole learning state: networks, log std, optimiser, generator, counter."""
        return {
            "kind": "skytwin.PPOAgent",
            "cfg": dataclasses.asdict(self.cfg),
            "preset": self.preset,
            "seed": self.seed,
            "actor": self.actor.state_dict(),
            "value": self.value.state_dict(),
            "log_std": self.log_std.detach().clone(),
            "opt": self.opt.state_dict(),
            "generator": self.generator.get_state(),
            "generator_device": self.device.type,
            "n_updates": self.n_updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict` (raises KeyError/RuntimeError on a mismatch)."""
        if state.get("kind") != "skytwin.PPOAgent":
            raise KeyError(f"not a PPO agent's state (kind {state.get('kind')!r})")
        self.actor.load_state_dict(state["actor"])
        self.value.load_state_dict(state["value"])
        with torch.no_grad():
            self.log_std.copy_(state["log_std"])
        self.opt.load_state_dict(state["opt"])
        if state.get("generator_device") == self.device.type:
            self.generator.set_state(state["generator"].cpu())
        self.n_updates = int(state["n_updates"])
