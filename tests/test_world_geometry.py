"""Segment-vs-box geometry against brute force and an independent exact method.

Two references:
* ``_liang_barsky``: the segment clipped to the grown box in plain Python with exact
  rational arithmetic (``fractions.Fraction``; every float is a rational), so it is
  exact for any input.
* ``_sampled_hits``: dense sampling of the segment at t = k / N, k = 0..N, tested in
  exact integer arithmetic. On integer-grid cases (integer corners, endpoints and
  clearances, |d| <= 10 per axis) every face crossing lies at t = a / |d_i| with
  |d_i| <= 10, so with N = lcm(1..10) = 2520 the first point of any non-empty overlap
  (even a single touching point) is one of the samples: sampling is then exact too.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skytwin.world.geometry import line_of_sight, segment_hits_any, segments_hit_boxes

N_SAMPLES = math.lcm(*range(1, 11))  # 2520
BOXES_MIN = np.array([[-3, -3, -3], [0, 0, 0], [-2, 1, -1], [1, -3, 2]])
BOXES_MAX = np.array([[-1, -1, -1], [2, 2, 2], [1, 1, 3], [3, 3, 2]])  # incl. flat box


def _liang_barsky(p0, p1, lo, hi, clearance) -> tuple[Fraction, Fraction] | None:
    """Exact parameter interval [u0, u1] of the segment inside the grown box, or None."""
    c = Fraction(clearance)
    u0, u1 = Fraction(0), Fraction(1)
    for i in range(3):
        a, d = Fraction(p0[i]), Fraction(p1[i]) - Fraction(p0[i])
        for p, q in ((-d, a - (Fraction(lo[i]) - c)), (d, Fraction(hi[i]) + c - a)):
            if p == 0:
                if q < 0:
                    return None
            elif p < 0:
                u0 = max(u0, q / p)
            else:
                u1 = min(u1, q / p)
    return (u0, u1) if u0 <= u1 else None


def _sampled_hits(p0, p1, lo, hi, clearance: int) -> np.ndarray:
    """(S, B) brute force on integer input: any sample N*p0 + k*d inside N*[lo-c, hi+c]."""
    k = np.arange(N_SAMPLES + 1)
    out = np.zeros((len(p0), len(lo)), dtype=bool)
    lo_n = (lo - clearance) * N_SAMPLES
    hi_n = (hi + clearance) * N_SAMPLES
    for s in range(len(p0)):
        pts = p0[s] * N_SAMPLES + k[:, None] * (p1[s] - p0[s])  # (N+1, 3) exact ints
        inside = (pts[:, None, :] >= lo_n[None]) & (pts[:, None, :] <= hi_n[None])
        out[s] = inside.all(axis=2).any(axis=0)
    return out


def _face_point(rng, lo, hi, clearance):
    """A random integer point on a face of the grown box [lo - c, hi + c]."""
    point = rng.integers(lo - clearance - 1, hi + clearance + 2)
    axis = rng.integers(3)
    point[axis] = (lo - clearance)[axis] if rng.random() < 0.5 else (hi + clearance)[axis]
    return point, axis


def _designed_segments(rng, clearance: int, count: int):
    """Integer segments: random, zero-length, lying in a face, grazing an edge or corner."""
    starts, ends, kinds = [], [], []
    for i in range(count):
        b = rng.integers(len(BOXES_MIN))
        lo, hi = BOXES_MIN[b], BOXES_MAX[b]
        kind = ("random", "zero", "in_face", "edge", "corner")[i % 5]
        if kind == "random":
            p0, p1 = rng.integers(-4, 5, 3), rng.integers(-4, 5, 3)
        elif kind == "zero":
            p0 = (
                _face_point(rng, lo, hi, clearance)[0]
                if rng.random() < 0.5
                else rng.integers(-4, 5, 3)
            )
            p1 = p0.copy()
        elif kind == "in_face":
            p0, axis = _face_point(rng, lo, hi, clearance)
            p1 = rng.integers(-4, 5, 3)
            p1[axis] = p0[axis]
        else:
            corner = np.where(rng.random(3) < 0.5, lo - clearance, hi + clearance)
            p0 = corner + rng.integers(-2, 3, 3)
            p1 = 2 * corner - p0  # "corner": through the corner point
            if kind == "edge":  # along the line of an edge: two coordinates on the corner
                free = rng.integers(3)
                p0, p1 = corner.copy(), corner.copy()
                p0[free], p1[free] = rng.integers(-5, 6, 2)
        starts.append(p0)
        ends.append(p1)
        kinds.append(kind)
    return np.array(starts), np.array(ends), np.array(kinds)


def _exact_table(p0, p1, lo, hi, clearance):
    """(S, B) Liang-Barsky intervals (None for a miss)."""
    return [
        [_liang_barsky(a, b, l_, h, clearance) for l_, h in zip(lo, hi, strict=True)]
        for a, b in zip(p0, p1, strict=True)
    ]


def test_integer_grid_cases_match_sampling_and_liang_barsky():
    rng = np.random.default_rng(20240601)
    n_cases, touch_only, hits = 0, 0, 0
    for clearance in (0, 1, 2):
        p0, p1, kinds = _designed_segments(rng, clearance, 800)
        assert np.abs(p1 - p0).max() <= 10
        got = segments_hit_boxes(p0, p1, BOXES_MIN, BOXES_MAX, clearance)
        exact = _exact_table(p0, p1, BOXES_MIN, BOXES_MAX, clearance)
        exact_hit = np.array([[iv is not None for iv in row] for row in exact])
        np.testing.assert_array_equal(got, exact_hit)
        np.testing.assert_array_equal(got, _sampled_hits(p0, p1, BOXES_MIN, BOXES_MAX, clearance))
        n_cases += got.size
        hits += int(got.sum())
        touch_only += sum(iv is not None and iv[0] == iv[1] for row in exact for iv in row)
        assert (kinds == "zero").sum() >= 100 and (kinds == "in_face").sum() >= 100
    assert n_cases >= 2000
    assert touch_only >= 200, "the cases must include many single-point touches"
    assert 0.2 * n_cases <= hits <= 0.8 * n_cases


def test_random_float_cases_match_liang_barsky_and_dense_sampling():
    rng = np.random.default_rng(7)
    s, b = 600, 5
    p0 = rng.uniform(0, 100, (s, 3))
    p1 = np.where(rng.random((s, 1)) < 0.1, p0, p0 + rng.normal(0, 30, (s, 3)))
    lo = rng.uniform(0, 80, (b, 3))
    hi = lo + rng.uniform(0, 40, (b, 3))
    for clearance in (0.0, 3.7):
        got = segments_hit_boxes(p0, p1, lo, hi, clearance)
        exact = _exact_table(p0, p1, lo, hi, clearance)
        np.testing.assert_array_equal(got, [[iv is not None for iv in row] for row in exact])
        t = np.linspace(0.0, 1.0, 4001)
        pts = p0[:, None, :] + t[None, :, None] * (p1 - p0)[:, None, :]  # (S, T, 3)
        inside = (pts[:, :, None] >= lo - clearance) & (pts[:, :, None] <= hi + clearance)
        sampled = inside.all(axis=3).any(axis=1)  # (S, B)
        assert not np.any(sampled & ~got), "a sampled point lies in a box the slab test missed"
        overlap = np.array(
            [[0.0 if iv is None else float(iv[1] - iv[0]) for iv in r] for r in exact]
        )
        assert np.all(sampled[overlap > 2 * t[1]]), "a long overlap was not sampled"


def test_degenerate_and_special_inputs():
    box_lo, box_hi = np.array([[0.0, 0.0, 0.0]]), np.array([[10.0, 10.0, 10.0]])
    cases = [  # (start, end, clearance, expected)
        ((5, 5, 5), (5, 5, 5), 0, True),  # zero length inside
        ((10, 10, 10), (10, 10, 10), 0, True),  # zero length on the corner
        ((12, 5, 5), (12, 5, 5), 2, True),  # zero length on the grown face
        ((12.001, 5, 5), (12.001, 5, 5), 2, False),
        ((-5, 10, 5), (15, 10, 5), 0, True),  # lies in the face y = 10
        ((-5, 10.5, 5), (15, 10.5, 5), 0, False),
        ((-1, 11, 5), (11, -1, 5), 0, True),  # cuts a corner region of the box
        ((0, 20, 5), (20, 0, 5), 0, True),  # touches the vertical edge x = y = 10 only
        ((0, 20.5, 5), (20.5, 0, 5), 0, False),
        ((20, 20, 20), (30, 30, 30), 0, False),  # beyond the box on the line through it
    ]
    for start, end, clearance, expected in cases:
        got = segments_hit_boxes(np.array(start), np.array(end), box_lo, box_hi, clearance)
        assert got.shape == (1, 1)
        assert bool(got[0, 0]) is expected, (start, end, clearance)
    assert segment_hits_any(np.zeros(3), np.ones(3), np.zeros((0, 3)), np.zeros((0, 3))) is False


def test_subnormal_displacement_is_exact_and_silent():
    import warnings

    lo, hi = np.full((1, 3), 5.0), np.full((1, 3), 6.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 5 / 1e-310 overflows to inf: must stay silent
        assert not segments_hit_boxes(np.zeros(3), np.array([0, 0, 1e-310]), lo, hi)[0, 0]
        assert segments_hit_boxes(
            np.array([5.5, 5.5, 5]), np.array([5.5, 5.5, 5 + 1e-310]), lo, hi
        )[0, 0]


@settings(max_examples=300, deadline=None)
@given(
    p0=st.lists(st.integers(-4, 4), min_size=3, max_size=3),
    p1=st.lists(st.integers(-4, 4), min_size=3, max_size=3),
    clearance=st.integers(0, 2),
)
def test_property_integer_segments(p0, p1, clearance):
    p0, p1 = np.array([p0]), np.array([p1])
    got = segments_hit_boxes(p0, p1, BOXES_MIN, BOXES_MAX, clearance)[0]
    exact = [
        _liang_barsky(p0[0], p1[0], l_, h, clearance) is not None
        for l_, h in zip(BOXES_MIN, BOXES_MAX, strict=True)
    ]
    np.testing.assert_array_equal(got, exact)
    np.testing.assert_array_equal(got, _sampled_hits(p0, p1, BOXES_MIN, BOXES_MAX, clearance)[0])
    assert segment_hits_any(p0[0], p1[0], BOXES_MIN, BOXES_MAX, clearance) == any(exact)


def _dyadic(lo: float, hi: float):
    """Floats on a 1/64 m grid: differences are exact and distinct slab parameters differ
    by far more than an ulp, so rounding cannot turn a near miss into a touch. (With
    arbitrary floats the slab method is exact only up to the rounding of d = end - start,
    about 1e-16 relative: hypothesis finds e.g. end z = 2e-119 becoming 0.)"""
    return st.integers(int(lo * 64), int(hi * 64)).map(lambda v: v / 64)


@settings(max_examples=300, deadline=None)
@given(
    p=st.lists(_dyadic(-50, 150), min_size=6, max_size=6),
    corner=st.lists(_dyadic(0, 80), min_size=3, max_size=3),
    size=st.lists(_dyadic(0, 40), min_size=3, max_size=3),
    clearance=st.sampled_from([0.0, 0.5, 5.0]),
)
def test_property_dyadic_float_segments(p, corner, size, clearance):
    lo = np.array([corner])
    hi = lo + np.array([size])
    got = segments_hit_boxes(np.array(p[:3]), np.array(p[3:]), lo, hi, clearance)[0, 0]
    assert bool(got) == (_liang_barsky(p[:3], p[3:], lo[0], hi[0], clearance) is not None)


def _random_city(rng, n_boxes):
    lo = np.column_stack([rng.uniform(0, 900, (n_boxes, 2)), np.zeros(n_boxes)])
    hi = lo + np.column_stack([rng.uniform(40, 100, (n_boxes, 2)), rng.uniform(40, 150, n_boxes)])
    return lo, hi


def test_line_of_sight_for_k_users_equals_per_user_checks():
    rng = np.random.default_rng(3)
    blocked = 0
    for _ in range(40):
        lo, hi = _random_city(rng, 8)
        uav = np.array([*rng.uniform(0, 1000, 2), rng.uniform(10, 140)])
        users = np.column_stack([rng.uniform(0, 1000, (25, 2)), np.zeros(25)])
        los = line_of_sight(uav, users, lo, hi)
        assert los.shape == (25,)
        for k, user in enumerate(users):
            assert los[k] == (not segment_hits_any(uav, user, lo, hi))
            assert los[k] == all(
                _liang_barsky(uav, user, a, b, 0) is None for a, b in zip(lo, hi, strict=True)
            )
        blocked += int((~los).sum())
    assert blocked > 20, "the cases must include blocked links"


def test_line_of_sight_simple_cases():
    lo, hi = np.array([[40.0, -10.0, 0.0]]), np.array([[60.0, 10.0, 50.0]])
    users = np.array([[100.0, 0.0, 0.0], [0.0, 100.0, 0.0]])
    np.testing.assert_array_equal(line_of_sight([0.0, 0.0, 20.0], users, lo, hi), [False, True])
    np.testing.assert_array_equal(line_of_sight([0.0, 0.0, 140.0], users, lo, hi), [True, True])
    no_boxes = np.zeros((0, 3))
    np.testing.assert_array_equal(
        line_of_sight([0, 0, 20.0], users, no_boxes, no_boxes), [True] * 2
    )
