"""Property tests of the collision primitives against brute-force sampling."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from pyoppt_movo import collision as col

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord)


def brute_segments(p0, p1, q0, q1, n=201):
    t = np.linspace(0, 1, n)[:, None]
    a = np.asarray(p0) + t * (np.asarray(p1) - np.asarray(p0))
    b = np.asarray(q0) + t * (np.asarray(q1) - np.asarray(q0))
    return np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(point, point, point, point)
# nearly parallel, sharing an end at the far side: taking s = 0 alone missed it by 1.2e-7 m
@example((0.0, 1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 1.192092896e-07))
def test_segment_distance_is_the_true_minimum(p0, p1, q0, q1):
    d, s, t = col.segment_segment_distance(p0, p1, q0, q1)
    assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
    # the reported parameters realise the distance ...
    a = [p0[i] + s * (p1[i] - p0[i]) for i in range(3)]
    b = [q0[i] + t * (q1[i] - q0[i]) for i in range(3)]
    assert math.dist(a, b) == np.float64(d) or abs(math.dist(a, b) - d) < 1e-9
    # ... and no sampled pair of points is closer (up to the sampling step)
    assert d <= brute_segments(p0, p1, q0, q1) + 1e-9
    assert d >= brute_segments(p0, p1, q0, q1) - 0.02
    # symmetric in the two segments
    assert abs(col.segment_segment_distance(q0, q1, p0, p1)[0] - d) < 1e-9


box_lo = (0.55, -0.60, 0.0)
box_hi = (1.35, 0.20, 0.74)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(point, point, st.floats(0.0, 0.1))
def test_capsule_box_gap_sign_matches_sampled_points(p0, p1, r):
    shift = np.array([0.95, -0.2, 0.74])
    a, b = np.asarray(p0) * 0.5 + shift, np.asarray(p1) * 0.5 + shift
    gap = col.capsule_box_gap(tuple(a), tuple(b), r, box_lo, box_hi)
    t = np.linspace(0, 1, 401)[:, None]
    pts = a + t * (b - a)
    outside = np.maximum(np.maximum(np.asarray(box_lo) - pts, pts - np.asarray(box_hi)), 0.0)
    d = np.linalg.norm(outside, axis=1).min()
    inside = np.all(
        (pts > np.asarray(box_lo) + 1e-6) & (pts < np.asarray(box_hi) - 1e-6), axis=1
    ).any()
    if inside:
        assert gap < 0
    else:
        assert abs((gap + r) - d) < 0.01  # the distance of the axis, up to the sampling step
