"""Limits of the produced plans, duration requests, and the motor model against rotor models."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sphere_common.errors import PlanningError
from sphere_control.motor import held_voltages, voltages
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_sim.dynamics import rest_state
from sphere_sim.integrators import integrate_adaptive, Model
from tests.pure.simhelp import ChebyshevSpeeds, simulate_plan

FIG8 = np.stack([0.5 * np.sin(np.linspace(0, 2 * np.pi, 80)),
                 0.25 * np.sin(np.linspace(0, 4 * np.pi, 80))], 1)
SQUARE = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.0, 0.5]])
#: the motor-law tests use an analytic fixed-shape law (tests/pure/test_speed_law.py drives
#: the coupled model with a time-optimal plan's voltages)
SHAPE = 'cycloidal'


@pytest.mark.parametrize('path', [FIG8, SQUARE], ids=['figure8', 'square'])
@pytest.mark.parametrize('law', ['exact', 'paper'])
def test_shortest_plan_respects_limits(sphere_robot, path, law):
    """Check the shortest feasible plan against the speed and voltage limits.

    Every sample respects them, and one of them is nearly binding (the plan is not needlessly
    slow).
    """
    plan = plan_waypoints(path, sphere_robot, options=PlanOptions(motor_law=law))
    tab = plan.sample(np.linspace(0, plan.duration, 40001))
    w_use = np.abs(tab.rotor_speed).max() / sphere_robot.rotor_speed_limit
    u_use = np.abs(tab.voltage).max() / sphere_robot.voltage_limit
    assert w_use <= 1.0 and u_use <= 1.0
    assert max(w_use, u_use) > 0.995


def test_speed_limit_is_respected(sphere_robot):
    """With a ball speed limit the centre never moves faster."""
    robot = sphere_robot.replace(speed_limit=0.1)
    plan = plan_waypoints(FIG8, robot)
    tab = plan.sample(np.linspace(0, plan.duration, 20001))
    assert tab.speed.max() <= 0.1
    assert tab.speed.max() > 0.099


def test_duration_below_minimum_rejected(sphere_robot):
    """A duration below the minimum names the violated limit and the minimum; longer is ok."""
    shortest = plan_waypoints(FIG8, sphere_robot).duration
    with pytest.raises(PlanningError, match=r'violates the (rotor speed|voltage) limit; the '
                                            r'shortest feasible duration is'):
        plan_waypoints(FIG8, sphere_robot, options=PlanOptions(duration=0.9 * shortest))
    slower = plan_waypoints(FIG8, sphere_robot, options=PlanOptions(duration=2 * shortest))
    assert slower.duration == pytest.approx(2 * shortest)
    tab = slower.sample(np.linspace(0, slower.duration, 4001))
    assert np.abs(tab.voltage).max() <= sphere_robot.voltage_limit


def test_paper_voltages_drive_rotor_only_model(sphere_robot):
    """Paper's law: integrating i w' = c_u u - c_v w with its voltages gives back w(t)."""
    robot = sphere_robot
    plan = plan_waypoints(SQUARE[:2], robot, options=PlanOptions(motor_law='paper', profile=SHAPE))

    def rhs(t, w):
        tab = plan.sample(np.array([t]))
        return (robot.c_u * tab.voltage[0] - robot.c_v * w) / robot.rotor_inertia

    t = np.linspace(0, plan.duration, 51)
    sol = solve_ivp(rhs, (0, plan.duration), np.zeros(3), t_eval=t, rtol=1e-10, atol=1e-10)
    assert sol.success
    w_plan = plan.sample(t).rotor_speed
    np.testing.assert_allclose(sol.y.T, w_plan, atol=1e-6 * np.abs(w_plan).max())


def test_exact_voltages_drive_coupled_model(sphere_robot):
    """Drive the coupled ball-and-rotor model by the voltages of the exact law.

    It follows the same trajectory as the speed-driven one (and the plan).
    """
    plan = plan_waypoints(FIG8[:30], sphere_robot, options=PlanOptions(profile=SHAPE))
    t = np.linspace(0, plan.duration, 401)
    tab = plan.sample(t)
    y0 = rest_state(tab.position[0, 0], tab.position[0, 1], tuple(tab.quat[0]))
    volt = ChebyshevVoltages(plan)
    traj = integrate_adaptive(Model(sphere_robot, mode='voltage', voltages=volt), y0, t,
                              rtol=1e-12, atol=1e-14)
    _, by_speed, _ = simulate_plan(plan, samples=401)
    scale = plan.path_length
    assert np.abs(traj.y[:, 0:2] - tab.position).max() < 1e-7 * scale
    assert np.abs(traj.y[:, 0:2] - by_speed.y[:, 0:2]).max() < 1e-7 * scale
    np.testing.assert_allclose(traj.y[:, 12:15], tab.rotor_speed,
                               atol=1e-6 * np.abs(tab.rotor_speed).max())


def test_paper_law_misses_the_coupling(sphere_robot):
    """The paper's voltages neglect i N Omega': on the coupled model they drift measurably."""
    plan = plan_waypoints(FIG8[:30], sphere_robot,
                          options=PlanOptions(motor_law='paper', profile=SHAPE))
    t = np.linspace(0, plan.duration, 201)
    tab = plan.sample(t)
    y0 = rest_state(tab.position[0, 0], tab.position[0, 1], tuple(tab.quat[0]))
    traj = integrate_adaptive(Model(sphere_robot, mode='voltage',
                                    voltages=ChebyshevVoltages(plan)), y0, t, rtol=1e-10)
    assert np.abs(traj.y[:, 0:2] - tab.position).max() > 1e-4 * plan.path_length


def test_rotor_speed_round_trip(sphere_robot):
    """K = i N^T w and w = N^-T K / i are inverse for skewed axes too."""
    axes = ((1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (0.3, 0.3, np.sqrt(0.82)))
    robot = sphere_robot.replace(rotor_axes=axes)
    k = np.random.default_rng(0).normal(size=(10, 3))
    w = robot.rotor_speeds(k)
    np.testing.assert_allclose(robot.rotor_inertia * w @ robot.N, k, atol=1e-14)
    u = voltages(robot, k, 0 * k, 0 * k, 'paper')
    np.testing.assert_allclose(u, robot.c_v * w / robot.c_u, atol=1e-12)


@pytest.mark.parametrize('law', ['exact', 'paper'])
def test_held_voltages_are_either_law_without_an_angular_acceleration(sphere_robot, law):
    """The voltages c_u^-1 (i omega' + c_v omega) are the motor law when Omega' = 0."""
    axes = ((1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (0.3, 0.3, np.sqrt(0.82)))
    robot = sphere_robot.replace(rotor_axes=axes)
    w, dw = np.random.default_rng(1).normal(scale=50.0, size=(2, 3))
    u = voltages(robot, robot.momentum(w)[None], robot.momentum(dw)[None], np.zeros((1, 3)),
                 law)[0]
    np.testing.assert_allclose(held_voltages(robot, w, dw), u, rtol=1e-12, atol=1e-12)


class ChebyshevVoltages:
    """The plan's voltages as a smooth input (same refinement as the speed helper)."""

    def __init__(self, plan):
        self.inner = ChebyshevSpeeds(_VoltageView(plan))

    def __call__(self, t):
        return self.inner(t)[0]


class _VoltageView:
    """A plan whose 'rotor speeds' are its voltages (to reuse the interpolation helper)."""

    def __init__(self, plan):
        self.plan = plan
        self.starts, self.phases, self.duration = plan.starts, plan.phases, plan.duration

    def sample(self, t):
        return _Swap(self.plan.sample(t).voltage)


class _Swap:
    def __init__(self, rotor_speed):
        self.rotor_speed = rotor_speed


def test_first_crossing_is_exact_when_the_quadratic_term_is_tiny():
    """The voltage bound of a time-scaled phase: |a x^2 + b x| <= U up to x, x = 1 / T.

    Against brute force on random coefficients over 17 decades of a; and the case that went
    wrong with the textbook root formula: a plan cruising at its rotor-speed limit has
    a ~ 1e-15 next to b ~ 40, and the bound is U / |b| (it came out 20 % tighter).
    """
    from sphere_control.timing import first_crossing
    rng = np.random.default_rng(1)
    for _ in range(500):
        a = rng.normal(size=3) * 10.0 ** rng.uniform(-15, 2, 3)
        b = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 2, 3)
        x = first_crossing(a, b, 19.2)
        xs = np.linspace(0.0, 1.5 * x if np.isfinite(x) else 1e3, 20001)
        load = np.abs(a[None] * xs[:, None] ** 2 + b[None] * xs[:, None]).max(axis=1)
        over = xs[load > 19.2 * (1 + 1e-9)]
        if np.isfinite(x):
            assert over.size and abs(over.min() - x) <= 2 * xs[1], (a, b, x)
        else:
            assert not over.size
    a, b = np.array([-1.3e-14, 0.0, 1.1e-15]), np.array([-37.98, 0.0, 37.98])
    assert first_crossing(a, b, 19.2) == pytest.approx(19.2 / 37.98, rel=1e-12)
