"""Actor and critic networks built from the observation space (paper section V, table I).

Presets (:data:`PRESETS`, validated by :func:`make_networks`):

- ``paper``: the paper's actor table. One CNN branch per state channel (S1, S2), each
  Conv 1->128->256; concatenation, fusion Conv 512->1024->2048; channel + spatial
  attention (CBAM, Woo et al. 2018: reduction 16, 7x7 spatial kernel); global average
  pooling to (batch, 2048); shared FC 2048->4096->2048; one head per action component,
  FC 2048->512->128->1, tanh. The critic has the same encoder, concatenates the action
  after pooling, FC (2048 + A)->4096->2048 and a single head ->512->128->1 giving Q.
  Convs are 3x3, stride 2, padding 1, ReLU after every layer but the outputs (docs/design.md
  section 5; the paper gives no strides). On 2 x 100 x 100 inputs the maps go
  100 -> 50 -> 25 (branches) -> 13 -> 7 (fusion). For a GPU.
- ``compact`` (our choice, the default without a GPU): the paper's per-channel
  branches and fusion with fewer, larger kernels, and no attention. A parameter-free
  5x5 average-pooling stem (100 -> 20); per channel a 4x4 stride-4 conv 1->8 (20 -> 5)
  and a 1x1 conv 8->16; a 1x1 fusion conv 32->16; the 16 x 5 x 5 features flattened
  (not pooled: they keep where on the map they lie, so the networks can localise);
  FC 400->128->64; heads ->32->16->1 (the actor's three as one batched matmul). The
  kernels equal their strides, so each conv is one patch gather and one matmul
  (:class:`PatchConv`, exactly ``conv2d`` with stride = kernel), the cheap form on a
  CPU; the agent stores the pooled 2 x 20 x 20 maps in its replay buffer (the stem has
  no parameters, so this is the same maths at 1/25 of the memory, the int8 rounding
  of the buffer now coming after the pooling). Measured costs are
  in ``benchmarks/td3_update.py`` and docs/results.md.
- ``compact-loc``: ``compact`` plus 4 spatial soft-argmax keypoints
  (:class:`SpatialSoftArgmax`) read off the maps pooled to 10 x 10 (100 m cells; the
  softmax weighting locates finer than a cell) and appended to the features,
  so the networks can read where the UAV and the target GU are (the ``*-map-safe``
  methods; measured: without them the map-safe critic could not tell a heading at
  the target from one away from it, see docs/results.md).
- ``compact-v1``: the earlier ``compact`` (the paper's topology narrow: branches 4->8,
  fusion 16->32 with 3x3 stride-2 convs, CBAM with reduction 4, global average
  pooling, FC 32->128->64, heads ->32->16->1, the same 5x5 stem); kept so that the
  policies trained with it still load.
- ``mlp``: for vector observations (shape (D,)), two hidden layers of 256, ReLU.

In ``paper`` and ``compact-v1`` the per-channel branches are separate convolutions on
channel i alone (a grouped
convolution would be the same maths, but its backward pass is 10x slower on CPU).
Every network takes ``stem(obs)`` of float observations (B, *obs_shape) and actions in
[-1, 1], shape (B, A); the actor returns (B, A) in [-1, 1], a critic (B,).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch
from gymnasium import spaces
from torch import nn


@dataclass(frozen=True)
class ConvPreset:
    """Widths of the convolutional actor/critic (see the module docstring)."""

    branch: tuple[int, int]
    """Output channels of the two convs of each per-channel branch."""
    fusion: tuple[int, int]
    """Output channels of the two fusion convs; the last is the pooled feature size."""
    fc: tuple[int, int]
    """Widths of the shared fully connected layers."""
    head: tuple[int, int]
    """Hidden widths of each output head (then a width-1 output)."""
    reduction: int
    """Channel-attention bottleneck reduction ratio."""
    stem_pool: int = 1
    """Average-pooling factor applied to the input first (1 = none)."""


@dataclass(frozen=True)
class PatchPreset:
    """Widths of the patch-convolution actor/critic ``compact`` (see the module docstring)."""

    branch: tuple[int, int]
    """Output channels of each branch's patch conv (kernel = stride) and 1x1 conv."""
    fusion: int
    """Output channels of the pointwise fusion conv."""
    fc: tuple[int, int]
    """Widths of the shared fully connected layers."""
    head: tuple[int, int]
    """Hidden widths of each output head (then a width-1 output)."""
    stem_pool: int
    """Average-pooling factor applied to the input first."""
    patch: int = 4
    """Kernel size and stride of the first branch convolution."""
    keypoints: int = 0
    """Spatial soft-argmax keypoints read off the pooled maps (0: none; see
    :class:`SpatialSoftArgmax`)."""
    keypoint_pool: int = 2
    """Average pooling of the stem's maps before the keypoints (20 -> 10 cells)."""


PRESETS: dict[str, ConvPreset | PatchPreset | tuple[int, ...]] = {
    "paper": ConvPreset((128, 256), (1024, 2048), (4096, 2048), (512, 128), 16),
    "compact": PatchPreset((8, 16), 16, (128, 64), (32, 16), stem_pool=5),
    "compact-loc": PatchPreset((8, 16), 16, (128, 64), (32, 16), stem_pool=5, keypoints=4),
    "compact-v1": ConvPreset((4, 8), (16, 32), (128, 64), (32, 16), 4, stem_pool=5),
    "mlp": (256, 256),
}


def _conv(c_in: int, c_out: int) -> nn.Conv2d:
    """3x3 convolution, stride 2, padding 1."""
    return nn.Conv2d(c_in, c_out, 3, stride=2, padding=1)


def _mlp(widths: list[int], final_activation: bool) -> nn.Sequential:
    """Linear layers between consecutive widths, ReLU between (and after, if asked)."""
    layers: list[nn.Module] = []
    for i, (w_in, w_out) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        layers.append(nn.Linear(w_in, w_out))
        if final_activation or i < len(widths) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ChannelAttention(nn.Module):
    """CBAM channel attention: sigmoid(MLP(avgpool) + MLP(maxpool)) scales channels."""

    def __init__(self, channels: int, reduction: int) -> None:
        super().__init__()
        hidden = max(channels // reduction, 1)
        self.mlp = nn.Sequential(
            nn.Linear(channels, hidden), nn.ReLU(), nn.Linear(hidden, channels)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, H, W)."""
        scores = self.mlp(x.mean(dim=(2, 3))) + self.mlp(x.amax(dim=(2, 3)))
        return x * torch.sigmoid(scores)[:, :, None, None]


class SpatialAttention(nn.Module):
    """CBAM spatial attention: a 7x7 conv over [mean, max] across channels scales pixels."""

    def __init__(self, kernel: int = 7) -> None:
        super().__init__()
        self.conv = nn.Conv2d(2, 1, kernel, padding=kernel // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, H, W)."""
        pooled = torch.cat([x.mean(dim=1, keepdim=True), x.amax(dim=1, keepdim=True)], dim=1)
        return x * torch.sigmoid(self.conv(pooled))


class ConvEncoder(nn.Module):
    """Per-channel branches, fusion, CBAM, global average pooling: (B, C, H, W) -> (B, F)."""

    def __init__(self, n_channels: int, preset: ConvPreset) -> None:
        super().__init__()
        b1, b2 = preset.branch
        f1, f2 = preset.fusion
        g = n_channels
        self.branches = nn.ModuleList(
            nn.Sequential(_conv(1, b1), nn.ReLU(), _conv(b1, b2), nn.ReLU()) for _ in range(g)
        )
        self.fusion = nn.Sequential(_conv(g * b2, f1), nn.ReLU(), _conv(f1, f2), nn.ReLU())
        self.attention = nn.Sequential(ChannelAttention(f2, preset.reduction), SpatialAttention())
        self.out_features = f2

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Pooled features (B, F) of observations (B, C, H, W)."""
        channels = [obs[:, i : i + 1].contiguous() for i in range(obs.shape[1])]
        x = torch.cat([branch(c) for branch, c in zip(self.branches, channels, strict=True)], 1)
        x = self.attention(self.fusion(x))
        return x.mean(dim=(2, 3))


class PatchConv(nn.Module):
    """A grouped convolution whose kernel equals its stride, as one batched matmul.

    Exactly ``torch.nn.functional.conv2d(x, weight, bias, stride=k, groups=G)`` on
    non-overlapping k x k patches (a test holds them equal), computed on group-major
    channels-last tensors (G, B, H, W, C) as one patch gather and one ``baddbmm``: on a
    CPU a few large kernels instead of mkldnn's many small ones for tiny channel counts.

    Args:
        groups: G, independent branches (one per state channel).
        c_in: input channels per group.
        c_out: output channels per group.
        k: kernel size = stride (1: a pointwise conv, no gather).
    """

    def __init__(self, groups: int, c_in: int, c_out: int, k: int) -> None:
        super().__init__()
        self.k = k
        self.weight = nn.Parameter(torch.empty(groups, c_out, c_in, k, k))
        self.bias = nn.Parameter(torch.empty(groups, c_out))
        for g in range(groups):  # nn.Conv2d's initialisation, group by group
            conv = nn.Conv2d(c_in, c_out, k, stride=k)
            self.weight.data[g], self.bias.data[g] = conv.weight.data, conv.bias.data

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(G, B, H, W, C_in) -> (G, B, H / k, W / k, C_out); H and W divisible by k."""
        g, b, h, w, c = x.shape
        k = self.k
        if k > 1:
            x = x.reshape(g, b, h // k, k, w // k, k, c).permute(0, 1, 2, 4, 6, 3, 5)
        patches = x.reshape(g, b * (h // k) * (w // k), c * k * k)
        kernel = self.weight.reshape(g, self.weight.shape[1], c * k * k).transpose(1, 2)
        out = torch.baddbmm(self.bias[:, None, :], patches, kernel)
        return out.reshape(g, b, h // k, w // k, -1)


class SpatialSoftArgmax(nn.Module):
    """Keypoints: the expected (x, y) of a softmax over the map of a 1x1 conv's outputs.

    Each of K keypoints scores every pixel by a learned linear function of the input
    channels, takes a softmax over the pixels and returns the expected pixel position,
    in [-1, 1] (Levine et al. 2016's spatial soft-argmax). On the paper's state a
    keypoint can sit on the UAV's disk (positive in S1 and S2) or on the deepest APF
    well (the target GU), so the networks can read where the UAV and the target are.

    Args:
        channels: C input channels.
        hw: (H, W) of the input maps.
        keypoints: K.
    """

    def __init__(self, channels: int, hw: tuple[int, int], keypoints: int) -> None:
        super().__init__()
        self.score = nn.Linear(channels, keypoints)
        nn.init.normal_(self.score.weight, std=3.0)  # peaky from the start
        ys, xs = torch.meshgrid(
            torch.linspace(-1.0, 1.0, hw[0]), torch.linspace(-1.0, 1.0, hw[1]), indexing="ij"
        )
        self.register_buffer("grid", torch.stack([ys.flatten(), xs.flatten()], 1), False)
        self.out_features = 2 * keypoints

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, 2K): each keypoint's expected (row, column) in [-1, 1]."""
        scores = self.score.weight @ x.flatten(2) + self.score.bias[:, None]  # (B, K, HW)
        weights = torch.softmax(scores, dim=2)  # over the pixels, the contiguous axis
        return (weights @ self.grid).flatten(1)


class PatchEncoder(nn.Module):
    """Per-channel patch-conv branches, pointwise fusion, flattened features (no attention).

    (B, C, H, W) -> (B, F) with F = fusion * (H / k) * (W / k): the features keep where
    on the map they were seen (no global pooling), so the networks can localise the
    UAV, the GUs and the buildings.
    """

    def __init__(self, n_channels: int, hw: tuple[int, int], preset: PatchPreset) -> None:
        super().__init__()
        b1, b2 = preset.branch
        k = preset.patch
        h, w = hw[0] // k, hw[1] // k
        self.conv1 = PatchConv(n_channels, 1, b1, k)
        self.conv2 = PatchConv(n_channels, b1, b2, 1)
        self.fusion = nn.Linear(n_channels * b2, preset.fusion)  # a 1x1 conv, channels-last
        self.out_features = preset.fusion * h * w
        self.keypoints = None
        if preset.keypoints:
            pool = preset.keypoint_pool
            self.keypoints = nn.Sequential(
                nn.AvgPool2d(pool),
                SpatialSoftArgmax(n_channels, (hw[0] // pool, hw[1] // pool), preset.keypoints),
            )
            self.out_features += 2 * preset.keypoints

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Features (B, F) of observations (B, C, H, W)."""
        x = obs.transpose(0, 1).unsqueeze(-1)  # (G, B, H, W, 1)
        x = torch.relu(self.conv2(torch.relu(self.conv1(x))))
        x = x.permute(1, 2, 3, 0, 4).flatten(3)  # (B, h, w, G * C)
        features = torch.relu(self.fusion(x)).flatten(1)
        if self.keypoints is None:
            return features
        return torch.cat([features, self.keypoints(obs)], dim=1)


class GroupedHeads(nn.Module):
    """``n`` independent MLP heads on the same input, each as one batched matmul a layer."""

    def __init__(self, n: int, widths: list[int]) -> None:
        super().__init__()
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for w_in, w_out in zip(widths[:-1], widths[1:], strict=True):
            layers = [nn.Linear(w_in, w_out) for _ in range(n)]  # nn.Linear's initialisation
            self.weights.append(nn.Parameter(torch.stack([lin.weight.data.T for lin in layers])))
            self.biases.append(
                nn.Parameter(torch.stack([lin.bias.data for lin in layers])[:, None])
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, D) -> (B, n): head i's scalar output in column i (no output activation)."""
        h = x.unsqueeze(0).expand(len(self.weights[0]), *x.shape)
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(bias, h, weight)
            if i < last:
                h = torch.relu(h)
        return h.squeeze(2).T


def _encoder(shape: tuple[int, ...], preset: ConvPreset | PatchPreset) -> nn.Module:
    """The encoder of a conv preset for stem outputs of ``shape`` (C, H, W)."""
    if isinstance(preset, PatchPreset):
        return PatchEncoder(shape[0], shape[1:], preset)
    return ConvEncoder(shape[0], preset)


class ConvActor(nn.Module):
    """Encoder, shared FC trunk and one tanh head per action component."""

    def __init__(
        self, shape: tuple[int, ...], action_dim: int, preset: ConvPreset | PatchPreset
    ) -> None:
        super().__init__()
        self.encoder = _encoder(shape, preset)
        self.trunk = _mlp([self.encoder.out_features, *preset.fc], final_activation=True)
        widths = [preset.fc[-1], *preset.head, 1]
        if isinstance(preset, PatchPreset):
            self.heads: nn.Module = GroupedHeads(action_dim, widths)
        else:
            self.heads = nn.ModuleList(_mlp(widths, False) for _ in range(action_dim))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions (B, A) in [-1, 1] for observations (B, C, H, W)."""
        h = self.trunk(self.encoder(obs))
        if isinstance(self.heads, GroupedHeads):
            return torch.tanh(self.heads(h))
        return torch.tanh(torch.cat([head(h) for head in self.heads], dim=1))


class ConvCritic(nn.Module):
    """Encoder, action concatenated after pooling, shared FC trunk and one Q head."""

    def __init__(
        self, shape: tuple[int, ...], action_dim: int, preset: ConvPreset | PatchPreset
    ) -> None:
        super().__init__()
        self.encoder = _encoder(shape, preset)
        self.trunk = _mlp(
            [self.encoder.out_features + action_dim, *preset.fc], final_activation=True
        )
        self.head = _mlp([preset.fc[-1], *preset.head, 1], final_activation=False)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q values (B,) of observations (B, C, H, W) and actions (B, A)."""
        h = self.trunk(torch.cat([self.encoder(obs), action], dim=1))
        return self.head(h).squeeze(1)


class MlpActor(nn.Module):
    """MLP actor for vector observations (B, D) -> actions (B, A) in [-1, 1]."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = _mlp([obs_dim, *hidden, action_dim], final_activation=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions (B, A) in [-1, 1]."""
        return torch.tanh(self.net(obs))


class MlpCritic(nn.Module):
    """MLP critic: Q (B,) of observations (B, D) and actions (B, A)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = _mlp([obs_dim + action_dim, *hidden, 1], final_activation=False)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q values (B,)."""
        return self.net(torch.cat([obs, action], dim=1)).squeeze(1)


class MlpValue(nn.Module):
    """MLP state value: V (B,) of observations (B, D) (the critic of an on-policy agent)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = _mlp([obs_dim, *hidden, 1], final_activation=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Values (B,)."""
        return self.net(obs).squeeze(1)


def _check_spaces(preset: str, obs_space: spaces.Space, action_space: spaces.Space) -> None:
    """Raise ValueError unless the spaces suit the preset."""
    if not isinstance(action_space, spaces.Box) or len(action_space.shape) != 1:
        raise ValueError(f"action space must be a 1-D Box, got {action_space!r}")
    if not isinstance(obs_space, spaces.Box):
        raise ValueError(f"observation space must be a Box, got {obs_space!r}")
    want = 1 if preset == "mlp" else 3
    if len(obs_space.shape) != want:
        kind = "(D,) vectors" if want == 1 else "(C, H, W) images"
        raise ValueError(f"preset {preset!r} needs {kind}; observation shape is {obs_space.shape}")


def _check_divisible(name: str, shape: tuple[int, ...], spec: ConvPreset | PatchPreset) -> None:
    """Raise ValueError unless the patch preset's pooling and patches tile the maps."""
    if not isinstance(spec, PatchPreset):
        return
    tile = spec.stem_pool * spec.patch
    if shape[1] % tile or shape[2] % tile:
        raise ValueError(
            f"preset {name!r} needs map sides divisible by {tile} (pooling {spec.stem_pool}, "
            f"patches of {spec.patch}); observation shape is {shape}"
        )


class Networks(NamedTuple):
    """What :func:`make_networks` builds.

    Attributes:
        stem: parameter-free input preprocessing, (B, *obs_shape) -> the networks' input
            (an average pooling for ``compact``, identity otherwise). It is shared so
            that an update pools each batch once rather than once per network.
        actor: stem(obs) (B, ...) -> actions (B, A) in [-1, 1].
        critics: each (stem(obs), actions (B, A)) -> Q (B,).
    """

    stem: nn.Module
    actor: nn.Module
    critics: list[nn.Module]


def make_networks(
    preset: str, obs_space: spaces.Space, action_space: spaces.Space, n_critics: int = 2
) -> Networks:
    """Build the stem, an actor and ``n_critics`` critics for the spaces.

    Args:
        preset: one of ``paper``, ``compact`` (image observations (C, H, W)) or ``mlp``
            (vector observations (D,)).
        obs_space: Box observation space.
        action_space: 1-D Box action space with A components.
        n_critics: number of critics (2 for TD3, 1 for DDPG).

    Returns:
        (stem, actor, [critic, ...]), freshly initialised from torch's current RNG.

    Raises:
        ValueError: for an unknown preset or spaces that do not fit it.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown network preset {preset!r}; allowed: {sorted(PRESETS)}")
    if n_critics < 1:
        raise ValueError(f"n_critics = {n_critics} must be at least 1")
    _check_spaces(preset, obs_space, action_space)
    spec, shape, action_dim = PRESETS[preset], obs_space.shape, action_space.shape[0]
    if isinstance(spec, (ConvPreset, PatchPreset)):
        _check_divisible(preset, shape, spec)
        stem = nn.AvgPool2d(spec.stem_pool) if spec.stem_pool > 1 else nn.Identity()
        inner = (shape[0], shape[1] // spec.stem_pool, shape[2] // spec.stem_pool)
        actor: nn.Module = ConvActor(inner, action_dim, spec)
        critics = [ConvCritic(inner, action_dim, spec) for _ in range(n_critics)]
    else:
        stem, actor = nn.Identity(), MlpActor(shape[0], action_dim, spec)
        critics = [MlpCritic(shape[0], action_dim, spec) for _ in range(n_critics)]
    return Networks(stem, actor, critics)


def n_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
