"""The time-optimal speed law against toppra, its limits, its continuity and its motor model.

toppra (Pham and Pham's reachability analysis) is the anchor: on the constraints it can
express (rotor speeds, voltages without the back-EMF term) our raw parametrisation matches its
duration on the same grid, and the final plan (smoothed, checked between samples) is within
1 % of it. With the back-EMF term (which toppra cannot express: it is c sqrt(x)) the plan's
voltages drive the simulator's coupled ball-and-rotor model along the plan.
"""

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint

from sphere_control.motor import voltage_terms
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_control.speed_law import coefficients, Limits, solve, time_optimal
from sphere_sim.dynamics import rest_state
from sphere_sim.inputs import SplineVoltages
from sphere_sim.integrators import integrate_adaptive, Model

U = np.linspace(0, 2 * np.pi, 200)
EIGHT = np.stack([0.5 * np.sin(U), 0.25 * np.sin(2 * U)], 1)
S_PATH = np.array([[0.0, 0.0], [0.4, 0.25], [0.8, -0.25], [1.2, 0.0]])


class _Voltages(toppra.constraint.LinearConstraint):
    """|a u + b x| <= U per motor, from our coefficients (toppra's canonical linear form)."""

    def __init__(self, co, limit):
        super().__init__()
        self.co, self.limit = co, limit

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        co = self.co
        a = np.stack([np.interp(gridpoints, co.p, co.a[:, i]) for i in range(3)], 1)
        b = np.stack([np.interp(gridpoints, co.p, co.b[:, i]) for i in range(3)], 1)
        f = np.array([np.vstack([np.eye(3), -np.eye(3)])] * len(gridpoints))
        g = np.full((len(gridpoints), 6), self.limit)
        return a, b, np.zeros_like(a), f, g, None, None


class _RotorSpeeds(toppra.constraint.LinearConstraint):
    """x <= (w_max / max_k |w_hat_k|)^2: the rotor speed limit as a bound on x = s'^2."""

    def __init__(self, co, limit):
        super().__init__()
        self.co, self.limit = co, limit

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        w = np.interp(gridpoints, self.co.p, np.abs(self.co.w_hat).max(axis=1))
        bound = np.stack([np.zeros_like(gridpoints), (self.limit / w) ** 2], 1)
        return None, None, None, None, None, None, bound


def toppra_duration(co, robot):
    end = co.p[-1]
    path = toppra.SplineInterpolator([0.0, end / 2, end], [[0.0], [end / 2], [end]])
    problem = toppra.algorithm.TOPPRA([_RotorSpeeds(co, robot.rotor_speed_limit),
                                       _Voltages(co, robot.voltage_limit)], path,
                                      gridpoints=co.p, solver_wrapper='seidel')
    _, sd, _ = problem.compute_parameterization(0.0, 0.0)
    return float(np.sum(2 * np.diff(co.p) / (sd[:-1] + sd[1:])))


@pytest.mark.parametrize('points', [EIGHT, S_PATH[:2]], ids=['figure eight', 'straight'])
def test_raw_parametrisation_matches_toppra_and_the_plan_is_within_one_percent(
        sphere_robot, points):
    robot = sphere_robot.replace(c_v=0.0)          # no back-EMF: what toppra can express
    phase = plan_waypoints(points, robot, options=PlanOptions(profile='cycloidal')).phases[0]
    co = coefficients(robot, phase, 'exact')
    ours = solve(co, Limits(robot.rotor_speed_limit, robot.voltage_limit)).duration
    theirs = toppra_duration(co, robot)
    assert ours == pytest.approx(theirs, rel=1e-5)     # (toppra solves LPs to ~1e-6)
    plan = plan_waypoints(points, robot)
    assert plan.duration <= 1.01 * theirs, (plan.duration, theirs)


def test_time_optimal_plan_keeps_the_limits_with_continuous_voltages(sphere_robot):
    plan = plan_waypoints(EIGHT, sphere_robot)
    t = np.linspace(0, plan.duration, 200001)
    tab = plan.sample(t)
    volt_load = np.abs(tab.voltage).max() / sphere_robot.voltage_limit
    speed_load = np.abs(tab.rotor_speed).max() / sphere_robot.rotor_speed_limit
    assert max(volt_load, speed_load) <= 1.0 + 1e-9
    assert max(volt_load, speed_load) > 0.99          # and it uses them
    # no jumps: at this sampling a voltage step of a few per cent of the limit would show
    jump = np.abs(np.diff(tab.voltage, axis=0)).max() / sphere_robot.voltage_limit
    assert jump < 5e-3, jump
    assert np.abs(tab.voltage[[0, -1]]).max() < 1e-9       # from rest to rest


def test_faster_than_the_fixed_shape_on_the_figure_eight(sphere_robot):
    fixed = plan_waypoints(EIGHT, sphere_robot, options=PlanOptions(profile='cycloidal'))
    fast = plan_waypoints(EIGHT, sphere_robot)
    assert fast.duration < 0.6 * fixed.duration


def test_plan_voltages_drive_the_coupled_model_along_the_plan(sphere_robot):
    """With the back-EMF term: the voltages alone move the simulated ball along the plan."""
    plan = plan_waypoints(S_PATH, sphere_robot)
    t = np.linspace(0, plan.duration, 20001)
    tab = plan.sample(t)
    y0 = rest_state(tab.position[0, 0], tab.position[0, 1], tuple(tab.quat[0]))
    model = Model(sphere_robot, mode='voltage', voltages=SplineVoltages(t, tab.voltage))
    traj = integrate_adaptive(model, y0, t[::200], rtol=1e-9, atol=1e-11)
    err = np.abs(traj.y[:, 0:2] - tab.position[::200]).max()
    assert err < 1e-4 * plan.path_length, err
    a, b = voltage_terms(sphere_robot, tab.momentum, tab.dmomentum, tab.domega, 'exact')
    assert np.abs(a + b - tab.voltage).max() < 1e-12


def test_time_optimal_phase_is_rest_to_rest(sphere_robot):
    phase = plan_waypoints(S_PATH[:2], sphere_robot,
                           options=PlanOptions(profile='cycloidal')).phases[0]
    timed, note = time_optimal(sphere_robot, phase, 'exact')
    assert note == ''
    p, dp, ddp = timed.profile.law(np.array([0.0, timed.duration]), timed.duration,
                                   phase.path.end)
    np.testing.assert_allclose(p, [0.0, phase.path.end], atol=1e-12)
    np.testing.assert_allclose(dp, 0.0, atol=1e-12)
    np.testing.assert_allclose(ddp, 0.0, atol=1e-12)


@pytest.mark.parametrize('a, b, c', [(1e-15, 40.0, -1.0), (-1e-15, 40.0, -24.0),
                                     (2.0, -3.0, 1.0), (0.0, 5.0, -2.0), (1e-20, -4.0, 1.0),
                                     (1.0, 0.0, -4.0), (1.0, 2.0, 5.0), (-1.0, 1e8, -1e-8)])
def test_the_smallest_positive_root_keeps_its_digits(a, b, c):
    """The root by the cancellation-free form against exact rational arithmetic.

    Where |a c| << b^2 the textbook formula loses the small root's digits; here it is exact to
    round-off in every case, and inf where no positive root exists.
    """
    from fractions import Fraction
    from sphere_control.numerics import smallest_positive_root, smallest_positive_roots
    fa, fb, fc = Fraction(a), Fraction(b), Fraction(c)
    roots = []
    if fa == 0:
        roots = [-fc / fb]
    else:
        disc = fb * fb - 4 * fa * fc
        if disc >= 0:
            # sqrt of the exact discriminant to 40 digits by Newton's method on Fractions
            s = Fraction(np.sqrt(float(disc)))
            for _ in range(8):
                s = (s + disc / s) / 2
            roots = [(-fb + s) / (2 * fa), (-fb - s) / (2 * fa)]
    positive = [r for r in roots if r > 0]
    got = smallest_positive_root(a, b, c)
    assert smallest_positive_roots([a], [b], [c])[0] == got
    if not positive:
        assert got == np.inf
    else:
        want = float(min(positive))
        assert got == pytest.approx(want, rel=4e-16), (got, want)


def test_the_smoothed_law_sums_runs_of_times_as_the_jumps_one_by_one():
    """_smoothed against the plain sum over every jump, far (polynomial) or near (Phi).

    Jumps as dense as a short phase's (hundreds within the window), times sorted (one Taylor
    expansion per run) and shuffled (one by one), before, inside and after the jumps.
    """
    from sphere_control.speed_law import _DDPHI, _DPHI, _MU2, _PHI, _smoothed
    rng = np.random.default_rng(11)
    h = 0.005
    jt = np.sort(rng.uniform(0.0, 0.05, 900))
    jump = rng.normal(0.0, 50.0, jt.size)
    s0, s1, s2 = (np.concatenate([[0.0], np.cumsum(jump * jt ** k)]) for k in range(3))

    def plain(x):
        z = (x[:, None] - jt[None, :]) / h
        far, near = z >= 1.0, np.abs(z) < 1.0
        out = []
        for f_far, poly, scale in (
                (lambda z: (z * z + _MU2) / 2, _PHI, h * h), (lambda z: z, _DPHI, h),
                (lambda z: np.ones_like(z), _DDPHI, 1.0)):
            terms = np.where(far, f_far(z), 0.0) + np.where(near, poly(np.clip(z, -1, 1)), 0.0)
            out.append(scale * (terms * jump).sum(axis=1))
        return out
    for x in (np.linspace(-0.01, 0.06, 2000), rng.permutation(np.linspace(-0.01, 0.06, 300))):
        got = _smoothed(x, jt, jump, s0, s1, s2, h, _MU2, _PHI.coef, _DPHI.coef, _DDPHI.coef)
        for g, w in zip(got, plain(x)):
            np.testing.assert_allclose(g, w, rtol=1e-11, atol=1e-11 * np.abs(w).max())
