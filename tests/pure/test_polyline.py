"""The one polyline projection (sphere_common.polyline) and its users.

The live view's cross-track error is tested with its scene in test_scene.py.
"""

import numpy as np
import pytest

from sphere_common import polyline
from sphere_harness.scenario_run import path_ahead
from sphere_log.series import cross_track

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])


def test_closed_forms():
    assert polyline.distance([0.5, -0.2], SQUARE) == pytest.approx(0.2)
    assert polyline.distance([1.3, 0.5], SQUARE) == pytest.approx(0.3)
    assert polyline.distance([-3.0, -4.0], SQUARE) == pytest.approx(5.0)
    assert polyline.distance([1.0, 2.0], SQUARE[:1]) == pytest.approx(np.sqrt(5.0))
    index, dist = polyline.nearest_segments([[0.5, -0.2], [1.3, 0.5], [0.9, 0.8]], SQUARE)
    assert index.tolist() == [0, 1, 1]
    np.testing.assert_allclose(dist, [0.2, 0.3, 0.1])
    with pytest.raises(ValueError):
        polyline.nearest_segments([[0.0, 0.0]], np.zeros((0, 2)))


def test_equal_consecutive_vertices_divide_nothing_by_zero():
    doubled = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    index, dist = polyline.nearest_segments([[1.5, 0.5], [1.0, 0.0], [0.2, 0.1]], doubled)
    assert np.all(np.isfinite(dist))
    np.testing.assert_allclose(dist, [0.5, 0.0, 0.1], atol=1e-15)
    assert index[0] == 2 and index[2] == 0
    ahead = path_ahead(doubled, np.array([1.1, 0.6]))
    np.testing.assert_array_equal(ahead, [[1.1, 0.6], [1.0, 1.0]])


def test_against_dense_sampling_and_in_chunks(monkeypatch):
    """Random polylines: the distance is the least over densely sampled segment points.

    To the sampling's half spacing, from above; chunked evaluation gives the same bits.
    """
    rng = np.random.default_rng(4)
    for _ in range(20):
        path = np.cumsum(rng.normal(size=(int(rng.integers(2, 9)), 2)), axis=0)
        pts = rng.normal(scale=3.0, size=(50, 2))
        index, dist = polyline.nearest_segments(pts, path)
        u = np.linspace(0.0, 1.0, 2001)[:, None]
        dense = np.vstack([a + u * (b - a) for a, b in zip(path[:-1], path[1:])])
        brute = np.min(np.hypot(*(pts[:, None, :] - dense[None]).transpose(2, 0, 1)), axis=1)
        step = np.max(np.hypot(*np.diff(path, axis=0).T)) / 2000
        assert np.all(dist <= brute + 1e-12) and np.all(brute - dist <= step / 2 + 1e-12)
        monkeypatch.setattr(polyline, 'CHUNK_PAIRS', 7)
        again = polyline.nearest_segments(pts, path)
        monkeypatch.undo()
        np.testing.assert_array_equal(again[0], index)
        np.testing.assert_array_equal(again[1], dist)


def test_the_users_see_the_same_distance():
    pts = np.array([[0.5, -0.2], [1.3, 0.5]])
    np.testing.assert_allclose(cross_track(pts, SQUARE), [0.2, 0.3])
    np.testing.assert_array_equal(path_ahead(SQUARE, pts[1]), [[1.3, 0.5], [1.0, 1.0]])


def test_a_plan_that_takes_over_is_drawn_joined_to_the_one_before():
    """A lead-in and the rest of its plan (published ahead of its switch) make one plan.

    A corrective loop, which starts after the plan ended, is not joined.
    """
    from sphere_log.series import _plan_in
    t1 = np.linspace(0.0, 3.0, 31)
    lead = (0.0, np.column_stack([t1, np.zeros_like(t1)]), t1)
    t2 = np.linspace(0.55, 6.0, 56)
    rest = (0.1, np.column_stack([t2, 0.01 * t2]), t2)
    t3 = np.linspace(9.0, 10.0, 11)
    loop = (8.5, np.column_stack([t3, np.ones_like(t3)]), t3)
    for window in ((0.0, 12.0), None):
        xy, t = _plan_in([lead, rest, loop] if window else [lead, rest], window)
        assert np.all(np.diff(t) > 0) and t[0] == 0.0 and t[-1] == 6.0
        np.testing.assert_array_equal(xy[t < 0.55], lead[1][t1 < 0.55])
        np.testing.assert_array_equal(xy[t >= 0.55], rest[1])
    xy, t = _plan_in([lead, rest, loop], (8.0, 12.0))     # the loop's own window
    np.testing.assert_array_equal(t, t3)
