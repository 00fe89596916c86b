"""Path mode ``rounded``: corners cut within a tolerance, passed without stopping.

The geometry is checked against dense sampling of the joined path (not against the blend's own
formulas); the plan against the simulator's independent integrator of the full dynamics.
"""

import numpy as np
import pytest

from sphere_common.errors import PlanningError
from sphere_common.polyline import nearest_segments
from sphere_control.curves.rounding import CompositePath, HermiteBlend, MAX_TURN
from sphere_control.curves.waypoints import split_pieces, turning_angles
from sphere_control.planning import plan_waypoints, PlanOptions
from tests.pure.simhelp import quat_distance
from tests.pure.test_plans_follow_dynamics import check

CORNER = np.radians(30.0)


def random_polyline(rng, n):
    """Return made-up waypoints: corners of every size (some beyond MAX_TURN), smooth runs."""
    heading, pts = 0.0, [np.zeros(2)]
    for _ in range(n):
        heading += rng.choice([rng.uniform(-0.2, 0.2), rng.uniform(-2.4, 2.4)])
        step = rng.uniform(0.15, 0.5)
        pts.append(pts[-1] + step * np.array([np.cos(heading), np.sin(heading)]))
    return np.array(pts)


def join_jumps(path: CompositePath) -> np.ndarray:
    """Return the largest jump of r, r_s and r_ss across the joins of a composite path.

    Each part's jet at its end against the next one's at its start (r_sss jumps: a blend of
    a few millimetres has r_sss ~ 1e6 / m^2, so even 1e-9 m to each side would show it).
    """
    jumps = [np.abs(a.jet(np.array([a.end]))[:3, 0] - b.jet(np.array([0.0]))[:3, 0]).max(axis=1)
             for a, b in zip(path.parts[:-1], path.parts[1:])]
    return np.max(jumps, axis=0)


def test_a_blend_matches_its_end_jets_and_is_by_arc_length():
    rng = np.random.default_rng(11)
    for _ in range(10):
        p0, p1 = rng.normal(size=2), rng.normal(size=2)
        t0, t1 = (v / np.linalg.norm(v) for v in rng.normal(size=(2, 2)))
        k0 = rng.normal() * np.array([-t0[1], t0[0]])
        k1 = rng.normal() * np.array([-t1[1], t1[0]])
        blend = HermiteBlend([p0, t0, k0], [p1, t1, k1])
        jet = blend.jet(np.array([0.0, blend.end]))
        np.testing.assert_allclose(jet[0], [p0, p1], atol=1e-12)
        np.testing.assert_allclose(jet[1], [t0, t1], atol=1e-9)
        np.testing.assert_allclose(jet[2], [k0, k1], atol=1e-7)
        s = np.linspace(0.0, blend.end, 501)
        np.testing.assert_allclose(np.linalg.norm(blend.jet(s)[1], axis=1), 1.0, atol=1e-9)
        # its length is that of dense polylines through it (their h^2 error extrapolated)
        chords = [np.hypot(*np.diff(blend.point(np.linspace(0.0, blend.end, n)), axis=0).T)
                  .sum() for n in (10001, 20001)]
        assert blend.end == pytest.approx(chords[1] + (chords[1] - chords[0]) / 3, rel=1e-9)


@pytest.mark.parametrize('seed', [3, 17, 2026])
@pytest.mark.parametrize('tolerance', [0.002, 0.01, 0.05])
def test_rounded_corners_within_tolerance_other_waypoints_exact(seed, tolerance):
    pts = random_polyline(np.random.default_rng(seed), 8)
    turn = np.abs(turning_angles(pts))
    pieces = split_pieces(pts, 'rounded', CORNER, tolerance)
    hard = int(np.sum(turn > MAX_TURN))
    assert len(pieces) == hard + 1          # stops only where a corner is too sharp to round
    # every part sampled densely (a blend of a few millimetres too: the polyline through the
    # samples is farther from the corner than the curve by their sagitta)
    parts = [q for p in pieces for q in getattr(p, 'parts', [p])]
    dense = np.vstack([q.point(np.linspace(0.0, q.end, 20001)) for q in parts])
    dist = nearest_segments(pts, dense)[1]
    corner = np.concatenate([[False], turn > CORNER, [False]])
    rounded = corner & np.concatenate([[False], turn <= MAX_TURN, [False]])
    assert np.all(dist[rounded] <= tolerance * (1 + 1e-6) + 1e-9), dist[rounded]
    assert np.all(dist[rounded] > 0.0)     # (they are cut, not passed)
    assert np.all(dist[~rounded] < 1e-7), dist[~rounded]
    np.testing.assert_allclose(pieces[0].point([0.0])[0], pts[0], atol=1e-12)
    np.testing.assert_allclose(pieces[-1].point([pieces[-1].end])[0], pts[-1], atol=1e-9)
    for piece in pieces:
        if isinstance(piece, CompositePath):
            jumps = join_jumps(piece)
            assert jumps[0] < 1e-12 and jumps[1] < 1e-10 and jumps[2] < 1e-8, jumps


def test_a_corner_nearly_back_on_itself_still_stops():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.2, 0.1], [0.2, 0.8]])
    pieces = split_pieces(pts, 'rounded', CORNER, 0.01)
    assert len(pieces) == 2                 # 173 degrees: a stop; 90 degrees: rounded
    with pytest.raises(PlanningError, match='corner_tolerance'):
        split_pieces(pts, 'rounded', CORNER, 0.0)
    with pytest.raises(PlanningError, match='corner_tolerance'):
        PlanOptions(path_mode='rounded', corner_tolerance=-1.0)


def test_rounded_plan_passes_corners_without_stopping_and_follows_dynamics(sphere_robot):
    """An L with a zig-zag, planned rounded and auto.

    Rounded is one roll (no spin in place, no stop), shorter in time, ends at the last
    waypoint; the simulator's integrator follows it (the cycloidal law) and passes every corner
    within the tolerance.
    """
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.4], [0.8, 0.6], [1.1, 0.3]])
    rounded = plan_waypoints(pts, sphere_robot, options=PlanOptions(path_mode='rounded',
                                                                    corner_tolerance=0.02))
    auto = plan_waypoints(pts, sphere_robot)
    assert [p.kind for p in rounded.phases] == ['roll']
    assert sum(p.kind == 'spin_start' for p in auto.phases) == 3
    assert rounded.duration < 0.8 * auto.duration, (rounded.duration, auto.duration)
    end = rounded.sample(np.array([rounded.duration]))
    np.testing.assert_allclose(end.position[0], pts[-1], atol=1e-9)
    speed = rounded.sample(np.linspace(0.0, rounded.duration, 2001)).speed
    assert np.all(speed[50:-50] > 0.0)      # it never stops on the way
    tab, traj = check(plan_waypoints(pts, sphere_robot, options=PlanOptions(
        path_mode='rounded', corner_tolerance=0.02, profile='cycloidal')))
    # (the simulated samples are ~1 mm apart: their polyline passes up to h^2 kappa / 8 ~ 1e-5
    # m farther from a corner than the ball)
    gap = nearest_segments(pts[1:-1], traj.y[:, 0:2])[1]
    assert np.all(gap <= 0.02 + 2e-5) and np.all(gap > 0.01), gap


def test_rounded_plan_with_a_required_orientation_ends_in_it(sphere_robot):
    """The full pose still exact at the end (the spread spin along the rounded path).

    Followed by the simulator to 1e-7 of the path length (5e-8 measured; the smooth spline
    through the same four points: 7e-7).
    """
    pts = np.array([[0.0, 0.0], [0.6, 0.0], [0.6, 0.5], [1.0, 0.7]])
    qf = np.array([np.cos(0.6), 0.0, 0.6 * np.sin(0.6), 0.8 * np.sin(0.6)])
    plan = plan_waypoints(pts, sphere_robot, qf=qf, options=PlanOptions(
        path_mode='rounded', profile='cycloidal'))
    assert [p.kind for p in plan.phases] == ['roll'] and not plan.notes
    tab, traj = check(plan, tol_rel=1e-7)
    assert quat_distance(traj.y[-1:, 2:6], qf[None])[0] < 1e-7
