"""Network presets: the paper's parameter count, shapes, ranges and validation."""

import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch.nn import functional

from skytwin.agents.networks import (
    PRESETS,
    GroupedHeads,
    PatchConv,
    make_networks,
    n_parameters,
)

IMG = spaces.Box(-1.0, 1.0, (2, 100, 100), np.float32)
ACT = spaces.Box(-1.0, 1.0, (3,), np.float32)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """One torch thread: on a shared 2-core machine two threads can run 20x slower."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _conv(c_in, c_out):
    return c_in * c_out * 9 + c_out


def _fc(widths):
    return sum(a * b + b for a, b in zip(widths[:-1], widths[1:], strict=True))


def _cbam(c, r):
    hidden = c // r
    return (c * hidden + hidden) + (hidden * c + c) + (2 * 7 * 7 + 1)


def test_paper_preset_has_the_table_s_parameter_count():
    with torch.device("meta"):  # count without allocating 130 M parameters
        _, actor, critics = make_networks("paper", IMG, ACT)
    encoder = 2 * (_conv(1, 128) + _conv(128, 256)) + _conv(512, 1024) + _conv(1024, 2048)
    encoder += _cbam(2048, 16)
    actor_want = encoder + _fc([2048, 4096, 2048]) + 3 * _fc([2048, 512, 128, 1])
    critic_want = encoder + _fc([2048 + 3, 4096, 2048]) + _fc([2048, 512, 128, 1])
    assert n_parameters(actor) == actor_want == 44_843_494
    assert n_parameters(critics[0]) == critic_want
    print(f"paper actor {n_parameters(actor):,} params, critic {n_parameters(critics[0]):,}")


@pytest.fixture(scope="module")
def compact():
    torch.manual_seed(0)
    return make_networks("compact", IMG, ACT)


def test_compact_shapes_and_action_range(compact):
    stem, actor, critics = compact
    obs = stem(torch.rand(5, 2, 100, 100) * 2 - 1)
    action = actor(obs)
    assert action.shape == (5, 3) and action.abs().max() <= 1.0
    assert len(critics) == 2 and critics[0](obs, action).shape == (5,)
    assert n_parameters(actor) < 100_000


def test_critic_depends_on_the_action_and_branches_on_their_own_channel(compact):
    stem, actor, critics = compact
    obs = stem(torch.rand(4, 2, 100, 100))
    a1, a2 = torch.zeros(4, 3), torch.ones(4, 3)
    assert not torch.allclose(critics[0](obs, a1), critics[0](obs, a2))
    encoder = actor.encoder
    other = obs.clone()
    other[:, 1] = torch.rand_like(other[:, 1])  # change S2 only

    def branches(x):
        return encoder.conv2(torch.relu(encoder.conv1(x.transpose(0, 1).unsqueeze(-1))))

    assert torch.equal(branches(obs)[0], branches(other)[0])  # S1's branch ignores S2
    assert not torch.equal(branches(obs)[1], branches(other)[1])


def test_v1_branches_read_their_own_channel():
    torch.manual_seed(0)
    stem, actor, _ = make_networks("compact-v1", IMG, ACT)
    obs = stem(torch.rand(4, 2, 100, 100))
    other = obs.clone()
    other[:, 1] = torch.rand_like(other[:, 1])
    s1_branch = actor.encoder.branches[0]
    assert torch.equal(s1_branch(obs[:, :1].contiguous()), s1_branch(other[:, :1].contiguous()))


@pytest.mark.parametrize(
    ("groups", "c_in", "c_out", "k"), [(2, 1, 8, 4), (2, 8, 16, 1), (3, 2, 5, 2)]
)
def test_patch_conv_is_exactly_a_grouped_strided_conv(groups, c_in, c_out, k):
    torch.manual_seed(1)
    conv = PatchConv(groups, c_in, c_out, k)
    x = torch.randn(5, groups * c_in, 4 * k, 2 * k)  # (B, G * C, H, W)
    weight = conv.weight.reshape(groups * c_out, c_in, k, k)
    want = functional.conv2d(x, weight, conv.bias.reshape(-1), stride=k, groups=groups)
    grouped = x.reshape(5, groups, c_in, 4 * k, 2 * k).permute(1, 0, 3, 4, 2)  # (G, B, H, W, C)
    got = conv(grouped).permute(1, 0, 4, 2, 3).reshape(want.shape)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)


def test_grouped_heads_equal_separate_linear_stacks():
    torch.manual_seed(2)
    heads = GroupedHeads(3, [6, 4, 1])
    x = torch.randn(7, 6)
    for i in range(3):
        w1, b1 = heads.weights[0][i], heads.biases[0][i]
        w2, b2 = heads.weights[1][i], heads.biases[1][i]
        want = (torch.relu(x @ w1 + b1) @ w2 + b2)[:, 0]
        torch.testing.assert_close(heads(x)[:, i], want)


def test_compact_features_keep_the_position_on_the_map(compact):
    """Global pooling would give the same features for a shifted map; compact does not."""
    stem, actor, _ = compact
    obs = torch.zeros(1, 2, 100, 100)
    obs[0, 0, 10:20, 10:20] = 1.0
    shifted = torch.roll(obs, shifts=(60, 60), dims=(2, 3))
    assert not torch.allclose(actor.encoder(stem(obs)), actor.encoder(stem(shifted)))


def test_compact_needs_maps_its_patches_tile():
    with pytest.raises(ValueError, match="divisible by 20"):
        make_networks("compact", spaces.Box(-1, 1, (2, 50, 50), np.float32), ACT)


def test_mlp_preset_for_vectors():
    obs_space = spaces.Box(-8.0, 8.0, (3,), np.float32)
    stem, actor, critics = make_networks("mlp", obs_space, spaces.Box(-2, 2, (1,)), n_critics=1)
    out = actor(stem(torch.randn(7, 3)))
    assert out.shape == (7, 1) and out.abs().max() <= 1.0 and len(critics) == 1


def test_presets_and_spaces_are_validated():
    with pytest.raises(ValueError, match=r"unknown network preset 'huge'.*compact"):
        make_networks("huge", IMG, ACT)
    with pytest.raises(ValueError, match=r"needs \(D,\) vectors"):
        make_networks("mlp", IMG, ACT)
    with pytest.raises(ValueError, match=r"needs \(C, H, W\) images"):
        make_networks("compact", spaces.Box(-1, 1, (3,)), ACT)
    with pytest.raises(ValueError, match="1-D Box"):
        make_networks("compact", IMG, spaces.Discrete(3))
    assert set(PRESETS) == {"paper", "compact", "compact-loc", "compact-v1", "mlp"}


def test_soft_argmax_finds_a_lone_bright_pixel():
    from skytwin.agents.networks import SpatialSoftArgmax

    keypoints = SpatialSoftArgmax(2, (10, 10), 1)
    with torch.no_grad():
        keypoints.score.weight[:] = torch.tensor([[60.0, 0.0]])
        keypoints.score.bias[:] = 0.0
    x = torch.zeros(3, 2, 10, 10)
    for b, (i, j) in enumerate([(0, 0), (9, 0), (4, 7)]):
        x[b, 0, i, j] = 1.0
    grid = torch.linspace(-1, 1, 10)
    want = torch.tensor([[grid[0], grid[0]], [grid[9], grid[0]], [grid[4], grid[7]]])
    torch.testing.assert_close(keypoints(x), want, atol=1e-4, rtol=0)


def test_compact_loc_appends_keypoints_to_the_compact_features():
    torch.manual_seed(0)
    stem, actor, critics = make_networks("compact-loc", IMG, ACT)
    features = actor.encoder(stem(torch.rand(2, 2, 100, 100)))
    assert features.shape == (2, 16 * 5 * 5 + 2 * 4)
    assert critics[0](stem(torch.rand(2, 2, 100, 100)), torch.zeros(2, 3)).shape == (2,)
