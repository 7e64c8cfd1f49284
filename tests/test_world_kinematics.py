"""UAV kinematics (paper eq. 1) and the action mapping from [-1, 1]^3."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skytwin.world.kinematics import action_to_command, displacement_m, propose_move

V_MAX = 40.0
SLOT_S = 1.2


def test_action_endpoints_map_to_the_range_ends():
    assert action_to_command(np.array([-1.0, -1.0, -1.0]), V_MAX) == (0.0, 0.0, 0.0)
    v, ver, hor = action_to_command(np.array([1.0, 1.0, 1.0]), V_MAX)
    assert (v, ver, hor) == (V_MAX, pytest.approx(math.pi), pytest.approx(2 * math.pi))
    v, ver, hor = action_to_command(np.zeros(3), V_MAX)
    assert (v, ver, hor) == (V_MAX / 2, pytest.approx(math.pi / 2), pytest.approx(math.pi))


def test_out_of_range_actions_are_clipped():
    assert action_to_command(np.array([5.0, -7.0, 2.0]), V_MAX) == action_to_command(
        np.array([1.0, -1.0, 1.0]), V_MAX
    )


@pytest.mark.parametrize(
    "bad", [[np.nan, 0, 0], [0, np.inf, 0], [0, 0, -np.inf], [0, 0], [0, 0, 0, 0]]
)
def test_bad_actions_raise(bad):
    with pytest.raises(ValueError, match="action"):
        action_to_command(np.array(bad, dtype=float), V_MAX)


@settings(max_examples=300, deadline=None)
@given(a=st.lists(st.floats(-1, 1), min_size=3, max_size=3))
def test_property_displacement_norm_is_speed_times_slot(a):
    speed, ver, hor = action_to_command(np.array(a), V_MAX)
    assert 0.0 <= speed <= V_MAX and 0.0 <= ver <= math.pi and 0.0 <= hor <= 2 * math.pi
    step = displacement_m(speed, ver, hor, SLOT_S)
    assert np.linalg.norm(step) == pytest.approx(speed * SLOT_S, abs=1e-9)
    assert step[2] == pytest.approx(speed * SLOT_S * math.cos(ver), abs=1e-9)  # ver from +z
    if speed > 1e-6 and 1e-3 < ver < math.pi - 1e-3:  # heading from +x, counter-clockwise
        heading = math.atan2(step[1], step[0]) % (2 * math.pi)
        assert math.cos(heading - hor) == pytest.approx(1.0, abs=1e-6)


def test_special_directions():
    up = displacement_m(10.0, 0.0, 1.234, SLOT_S)  # vertical angle 0 climbs straight up
    np.testing.assert_allclose(up, [0.0, 0.0, 12.0], atol=1e-12)
    down = displacement_m(10.0, math.pi, 0.0, SLOT_S)
    np.testing.assert_allclose(down, [0.0, 0.0, -12.0], atol=1e-12)
    east = displacement_m(10.0, math.pi / 2, 0.0, SLOT_S)
    np.testing.assert_allclose(east, [12.0, 0.0, 0.0], atol=1e-12)
    north = displacement_m(10.0, math.pi / 2, math.pi / 2, SLOT_S)
    np.testing.assert_allclose(north, [0.0, 12.0, 0.0], atol=1e-12)


def test_propose_move_adds_the_displacement():
    start = np.array([10.0, 10.0, 20.0])
    new, speed = propose_move(start, np.array([1.0, -1.0, 0.3]), V_MAX, SLOT_S)
    assert speed == V_MAX
    np.testing.assert_allclose(new, start + [0.0, 0.0, V_MAX * SLOT_S], atol=1e-12)
    hover, speed = propose_move(start, np.array([-1.0, 0.2, 0.7]), V_MAX, SLOT_S)
    assert speed == 0.0
    np.testing.assert_array_equal(hover, start)
    np.testing.assert_array_equal(start, [10.0, 10.0, 20.0])  # input not mutated
