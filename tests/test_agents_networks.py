"""Network presets: the paper's parameter count, shapes, ranges and validation."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from skytwin.agents.networks import PRESETS, make_networks, n_parameters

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
    s1_branch = encoder.branches[0]
    assert torch.equal(s1_branch(obs[:, :1].contiguous()), s1_branch(other[:, :1].contiguous()))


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
    assert set(PRESETS) == {"paper", "compact", "mlp"}
