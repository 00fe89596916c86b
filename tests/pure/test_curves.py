"""Plane paths from waypoints and ball curves: lengths, end points, smoothness, exact jets."""

import numpy as np
import pytest

from sphere_common.errors import PlanningError
from sphere_control.curves.ball import great_circle, NoSpinTrace
from sphere_control.curves.connect import connecting_curves, geodesic_angle
from sphere_control.curves.plane import CirclePath, SplinePath
from sphere_control.curves.waypoints import clean_points, split_pieces, turning_angles


def fd_jet(fn, s, h):
    """Fourth-order central differences of fn for the first derivative."""
    return (fn(s - 2 * h) - 8 * fn(s - h) + 8 * fn(s + h) - fn(s + 2 * h)) / (12 * h)


@pytest.mark.parametrize('n', [200, 1000])
def test_spline_reproduces_analytic_curve(n):
    """A spline through dense samples of a circle of radius 1 matches it to 1e-6."""
    phi = np.linspace(0, 1.5 * np.pi, n)
    spline = SplinePath(np.stack([np.cos(phi), np.sin(phi)], 1))
    assert spline.length == pytest.approx(1.5 * np.pi, rel=1e-6)
    s = np.linspace(0, spline.length, 3001)
    r = spline.jet(s)
    exact = CirclePath(radius=1.0, end=1.5 * np.pi, phi0=0.0).jet(s)
    assert np.abs(r[0] - exact[0]).max() < 1e-6
    assert np.abs(np.linalg.norm(r[1], axis=1) - 1).max() < 1e-12, 'not by arc length'
    assert np.abs(r[2] - exact[2]).max() < 1e-4


def test_spline_jets_are_exact_derivatives():
    """Jets of the arc-length spline agree with finite differences of the lower order."""
    rng = np.random.default_rng(3)
    pts = np.cumsum(rng.uniform(0.1, 0.3, (12, 2)) * [1, 0.5], axis=0)
    spline = SplinePath(pts)
    s = np.linspace(0.2, spline.length - 0.2, 17)
    for k in (1, 2):
        fd = fd_jet(lambda v: spline.jet(v)[k - 1], s, 1e-4)
        np.testing.assert_allclose(spline.jet(s)[k], fd, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize('theta, lam', [(0.7, 0.7), (0.7, 1.5), (0.7, 5.5), (0.7, 12.0),
                                        (0.0, 2.0), (0.0, 9.0), (np.pi, np.pi),
                                        (np.pi, 7.0), (2.5, 3.5), (1e-4, 3.0)])
def test_connecting_curves_have_exact_length_and_ends(theta, lam):
    """Candidates join gamma0 to gamma_f with exactly the requested length and unit speed."""
    radius = 0.15
    g0 = np.array([0.0, 0.0, 1.0])
    gf = np.array([np.sin(theta), 0.0, np.cos(theta)])
    length = lam * radius
    curves = connecting_curves(g0, gf, length, radius)
    assert curves
    for c in curves:
        assert c.end == pytest.approx(length, rel=1e-10)
        s = np.linspace(0, c.end, 801)
        j = c.jet(s)
        assert np.abs(j[0][0] - g0).max() < 1e-9 and np.abs(j[0][-1] - gf).max() < 1e-8
        assert np.abs(np.linalg.norm(j[0], axis=1) - 1).max() < 1e-12
        assert np.abs(radius * np.linalg.norm(j[1], axis=1) - 1).max() < 1e-9
        mid = s[10:-10]
        for k in (1, 2, 3):
            fd = fd_jet(lambda v: c.jet(v)[k - 1], mid, 1e-5 * radius)
            np.testing.assert_allclose(c.jet(mid)[k], fd, atol=2e-5 * np.abs(fd).max())


def test_too_short_path_rejected_with_minimum():
    """A path shorter than R times the geodesic angle is rejected, naming the minimum."""
    g0, gf = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    with pytest.raises(PlanningError, match=r'at least 0\.235619 m'):
        connecting_curves(g0, gf, 0.2, 0.15)
    assert geodesic_angle(g0, gf) == pytest.approx(np.pi / 2)


def test_no_spin_trace_has_equal_curvatures():
    """For the no-spin trace k_b = k_p along a curved path (Lemma 1 with Omega_gamma = 0)."""
    phi = np.linspace(0, np.pi, 50)
    path = SplinePath(np.stack([0.4 * np.cos(phi), 0.3 * np.sin(phi)], 1))
    trace = NoSpinTrace(path, np.eye(3), 0.15)
    s = np.linspace(0, path.end, 200)
    r, g = path.jet(s), trace.jet(s)
    kp = r[1][:, 0] * r[2][:, 1] - r[1][:, 1] * r[2][:, 0]
    kb = 0.15 ** 2 * np.einsum('ni,ni->n', g[0], np.cross(g[1], g[2]))
    np.testing.assert_allclose(kb, kp, atol=1e-8 * np.abs(kp).max())
    assert np.abs(kp).max() > 1.0


def test_great_circle_is_paper_ball_curve():
    """(5.1): gamma(s) = (sin(s/R), cos(s/R), 0)."""
    s = np.linspace(0, 3, 31)
    g = great_circle([0, 1, 0], [1, 0, 0], 1.0, 3.0).jet(s)[0]
    np.testing.assert_allclose(g, np.stack([np.sin(s), np.cos(s), 0 * s], 1), atol=1e-15)


@pytest.mark.parametrize('points, words', [
    (np.zeros((0, 2)), 'empty'), ([[1.0, 2.0]], 'single point'),
    ([[0, 0], [np.nan, 1]], 'NaN'), ([[1, 1], [1, 1], [1, 1]], 'same point'),
    ([[0, 0], [1, 0], [np.inf, 0]], 'infinite')])
def test_bad_waypoints_rejected(points, words):
    """Empty, single, non-finite and all-duplicate paths raise with a clear reason."""
    with pytest.raises(PlanningError, match=words):
        clean_points(points)


def test_duplicates_collinear_corners_and_u_turns():
    """Duplicates drop, collinear points merge, corners split, a U-turn is a corner."""
    pts = [[0, 0], [0, 0], [1, 0], [2, 0], [2, 0], [2, 1], [2, 0.5]]
    assert clean_points(pts).shape[0] == 5
    pieces = split_pieces(pts, 'auto')
    assert [round(p.length, 9) for p in pieces] == [2.0, 1.0, 0.5]
    assert abs(turning_angles(clean_points(pts))[-1]) == pytest.approx(np.pi)
    with pytest.raises(PlanningError, match='U-turn'):
        split_pieces(pts, 'smooth')
    assert len(split_pieces(pts, 'corners')) == 3


@pytest.mark.parametrize('n', [2, 3, 4, 5])
def test_short_splines_have_all_jets(n):
    """Splines through 2 to 5 points give jets to third order (zero above their degree)."""
    pts = np.stack([np.linspace(0, 1, n), 0.1 * np.linspace(0, 1, n) ** 2], 1)
    spline = SplinePath(pts)
    j = spline.jet(np.linspace(0, spline.length, 7))
    assert j.shape == (4, 7, 2) and np.all(np.isfinite(j))


def test_cross_matches_numpy_with_broadcasting():
    """rotations.cross equals np.cross for (n, 3) x (n, 3), (n, 3) x (3,) and (3,) x (3,)."""
    from sphere_common.rotations import cross
    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(7, 3)), rng.normal(size=(7, 3)), rng.normal(size=3)
    for x, y in ((a, b), (a, c), (c, b), (c, c)):
        np.testing.assert_allclose(cross(x, y), np.cross(x, y), rtol=0, atol=1e-15)


@pytest.mark.parametrize('n', [2, 3, 6, 40, 1500])
def test_piecewise_polynomial_is_the_b_spline(n):
    """The power-basis pieces give the B-spline's value and derivatives (scipy) to round-off.

    Made-up uneven waypoints; a spline's third derivative is as large as its pieces are
    short, so each order is compared relative to its own largest value.
    """
    from scipy.interpolate import make_interp_spline
    from sphere_control.curves.piecewise import PiecewisePolynomial
    rng = np.random.default_rng(n)
    u = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.3, n - 1))])
    pts = np.column_stack([np.cos(3 * u), np.sin(2 * u)]) + rng.normal(0.0, 0.01, (n, 2))
    spline = make_interp_spline(u, pts, k=min(5, n - 1))
    poly = PiecewisePolynomial.from_spline(spline)
    at = np.concatenate([u, rng.uniform(0.0, u[-1], 2000)])
    got = poly.jet(at)
    for k in range(4):
        want = spline(at, k) if k <= spline.k else np.zeros_like(got[k])
        assert np.abs(got[k] - want).max() <= 1e-12 * max(1.0, np.abs(want).max())
    np.testing.assert_allclose(poly.derivative1(at), got[1], rtol=0, atol=0)


def test_the_compiled_arc_length_inverse_is_newtons():
    """The compiled u(s) of SplinePath agrees with the generic Newton iteration; s(u(s)) = s."""
    rng = np.random.default_rng(5)
    x = np.linspace(0.0, 3.0, 400)
    path = SplinePath(np.column_stack([x, 0.4 * np.sin(2.0 * x)]))
    arc = path._arc
    s = np.concatenate([[0.0, path.end], rng.uniform(0.0, path.end, 3000)])
    fast = arc.u_of_s(s)
    compiled, arc.inverse = arc.inverse, None
    try:
        generic = arc.u_of_s(s)
    finally:
        arc.inverse = compiled
    np.testing.assert_allclose(fast, generic, rtol=0, atol=1e-13)
    np.testing.assert_allclose(arc.s_of_u(fast), s, rtol=0, atol=1e-13)
