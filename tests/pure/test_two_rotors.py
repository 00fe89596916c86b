"""A failed rotor: the simulator's faults, the planner's detection and two-rotor planning.

Every physics claim is checked by the simulator's integrator of (2.6)+(2.7) with the fault in
its kernel (the dead rotor's speed held at zero, whatever it is told): it receives only the
live rotors' planned speeds and knows nothing of the plan's curves. Goals are drawn from
seeded generators (held-out: no case here was tuned).
"""

import math

import numpy as np
import pytest

from sphere_common.errors import PlanningError, SimulationError
from sphere_common.rotations import quat_multiply, quat_to_matrix, rotvec_to_quat
from sphere_control.planning import PlanOptions, time_phases
from sphere_control.rotor_monitor import DELAY_MAX, RotorMonitor, TAU_MAX, THRESHOLD
from sphere_control.timing import Profile
from sphere_control.two_rotor import live_plane, local_pose_phases, plan_two_rotor
from sphere_control.two_rotor import still_momentum
from sphere_harness.robots import load_robot
from sphere_harness.scenario_run import run_scenario
from sphere_harness.scenarios import generate, Ranges
from sphere_sim.compiled import integrate_compiled
from sphere_sim.dynamics import FAULT_STUCK, Floor, momentum_fixed, rest_state
from sphere_sim.faults import parse_fault, parse_faults, RotorFault
from sphere_sim.inputs import CallableSpeeds, HermiteSpeeds
from sphere_sim.integrators import integrate_adaptive, Model
from sphere_sim.realtime import RealTimeSim, SimSettings
from tests.pure.simhelp import quat_distance

ROBOT = load_robot('sphere')
#: the scenario ranges with nothing perturbed (the planner's robot is the truth)
NOMINAL = Ranges(inertia=0, mass=0, axis_angle=0, servo=0, command_delay=0, odom_delay=0,
                 joint_states_delay=0, jitter=0, rolling_resistance=0, spin_resistance=0,
                 noise_position=0, noise_angle=0, push=(0.0, 0.0))


def _unit_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _simulate(plan, dead, xy0, q0, samples=3001):
    """Integrate the full dynamics with rotor ``dead`` stuck at zero, the others as planned.

    The compiled Dormand-Prince of the simulator, driven by the plan's rotor speeds and their
    derivatives at 40,000 instants joined by cubic Hermite interpolation (what the dead rotor
    is told does not matter: the kernel holds it); states at ``samples`` instants.
    """
    t = np.linspace(0.0, plan.duration, samples)
    tab = plan.sample(t)
    knots = np.linspace(0.0, plan.duration, 40001)
    dense = plan.sample(knots)
    w = dense.rotor_speed.copy()
    dw = np.array([ROBOT.rotor_speeds(k) for k in dense.dmomentum])
    w[:, dead], dw[:, dead] = 7.0, 3.0
    faults = tuple((FAULT_STUCK, 0.0) if k == dead else (0, 0.0) for k in range(3))
    model = Model(ROBOT, mode='speed', speeds=HermiteSpeeds(knots, w, dw), faults=faults)
    y0 = rest_state(xy0[0], xy0[1], tuple(q0))
    traj = integrate_compiled(model, y0, t, rtol=1e-12, atol=1e-14)
    return tab, traj


@pytest.mark.parametrize('dead', [0, 1, 2])
def test_position_plans_of_two_rotors_are_followed_by_the_dynamics(dead):
    """Roll to the turning circle, spin, roll to the goal: the integrator ends there, at rest.

    K stays in the live plane, the dead rotor's planned speed is zero, and the full dynamics
    with it stuck follow the plan to 1e-7 m.
    """
    rng = np.random.default_rng(280 + dead)
    live = live_plane(ROBOT, dead)
    for _ in range(3):
        q0 = _unit_quat(rng)
        xy0 = rng.uniform(-1.0, 1.0, 2)
        goal = xy0 + rng.uniform(-1.5, 1.5, 2)
        plan = plan_two_rotor(goal, ROBOT, dead, xy0, q0)
        tab, traj = _simulate(plan, dead, xy0, q0)
        assert np.abs(tab.momentum @ live.e).max() < 1e-12
        assert np.abs(tab.rotor_speed[:, dead]).max() < 1e-9
        assert np.abs(traj.y[:, 0:2] - tab.position).max() < 1e-7
        assert np.linalg.norm(traj.y[-1, 0:2] - goal) < 1e-7
        assert np.abs(traj.y[-1, 6:9]).max() < 1e-6
        assert np.abs(momentum_fixed(ROBOT, traj.y[-1])).max() < 1e-9


@pytest.mark.parametrize('dead', [0, 1, 2])
def test_full_pose_plans_of_two_rotors_reach_position_and_orientation(dead):
    """A required orientation (uniform on SO(3)) is reached to 1e-6 m and 1e-4 degree.

    By the turning roll, the rolls of pi R on the turning circle and the spins, in the full
    dynamics with the dead rotor stuck.
    """
    rng = np.random.default_rng(2800 + dead)
    for _ in range(2):
        q0, qf = _unit_quat(rng), _unit_quat(rng)
        xy0 = rng.uniform(-1.0, 1.0, 2)
        goal = xy0 + rng.uniform(-1.2, 1.2, 2)
        plan = plan_two_rotor(goal, ROBOT, dead, xy0, q0, qf=qf)
        assert plan.required_orientation
        tab, traj = _simulate(plan, dead, xy0, q0, samples=4001)
        assert np.linalg.norm(tab.position[-1] - goal) < 1e-12
        assert math.degrees(quat_distance(tab.quat[-1:], qf[None])[0]) < 1e-9
        assert np.linalg.norm(traj.y[-1, 0:2] - goal) < 1e-6
        q_end = traj.y[-1:, 2:6] / np.linalg.norm(traj.y[-1, 2:6])
        assert math.degrees(quat_distance(q_end, qf[None])[0]) < 1e-4
        assert np.abs(traj.y[-1, 6:9]).max() < 1e-6


def _off_circle(rng, live, margin=0.25):
    """Draw a uniform orientation whose gamma is ``margin`` |I e| or more off the circle."""
    while True:
        q = _unit_quat(rng)
        if abs(quat_to_matrix(q)[2] @ live.u) >= margin * np.linalg.norm(live.u):
            return q


@pytest.mark.parametrize('dead', [0, 1, 2])
def test_small_corrections_of_two_rotors_are_short_and_followed_by_the_dynamics(dead):
    """A correction of millimetres is one short turning roll; a full pose, a small loop.

    Position (free orientation): one turning roll of about the distance, the plan chosen.
    Full pose (a few millimetres and degrees): three turning rolls (a loop of the shell,
    found for most such corrections, not all: docs/two_rotors.md), shorter than the pi R
    rolls of the whole maneuver. Both end at the goal in the full dynamics with the dead rotor
    stuck (1e-7 m; 1e-6 m and 1e-4 degree).
    """
    rng = np.random.default_rng(2900 + dead)
    live = live_plane(ROBOT, dead)
    loops = 0
    for _ in range(3):
        q0 = _off_circle(rng, live)
        xy0 = rng.uniform(-1.0, 1.0, 2)
        step = rng.normal(size=2)
        goal = xy0 + step / np.linalg.norm(step) * rng.uniform(0.001, 0.005)
        plan = plan_two_rotor(goal, ROBOT, dead, xy0, q0)
        assert len(plan.phases) == 1 and plan.path_length < 0.01
        tab, traj = _simulate(plan, dead, xy0, q0)
        assert np.linalg.norm(traj.y[-1, 0:2] - goal) < 1e-7
        assert np.abs(traj.y[-1, 6:9]).max() < 1e-6

        turn = rng.normal(size=3)
        turn *= math.radians(rng.uniform(0.3, 3.0)) / np.linalg.norm(turn)
        qf = quat_multiply(rotvec_to_quat(turn), q0)
        phases = local_pose_phases(goal, quat_to_matrix(qf), live, ROBOT, xy0,
                                   quat_to_matrix(q0), Profile('cycloidal'))
        if phases is None:
            continue
        loops += 1
        assert len(phases) <= 3
        plan = time_phases(phases, ROBOT, PlanOptions(), required_orientation=True)
        assert plan.path_length < 2.0 * np.pi * ROBOT.radius
        tab, traj = _simulate(plan, dead, xy0, q0, samples=4001)
        assert np.linalg.norm(traj.y[-1, 0:2] - goal) < 1e-6
        q_end = traj.y[-1:, 2:6] / np.linalg.norm(traj.y[-1, 2:6])
        assert math.degrees(quat_distance(q_end, qf[None])[0]) < 1e-4
        assert np.abs(traj.y[-1, 6:9]).max() < 1e-6
    assert loops >= 1


def test_the_turning_circle_is_where_two_rotors_can_spin_in_place():
    """Spinning in place needs K = -mu I gamma in the live plane: only on (gamma, I e) = 0."""
    live = live_plane(ROBOT, 1)
    gamma = np.cross(live.u, [0.3, -0.2, 0.9])
    gamma /= np.linalg.norm(gamma)
    assert live.on_turning_circle(gamma)
    k = -np.asarray(ROBOT.I) @ gamma
    assert abs(k @ live.e) < 1e-15
    off = gamma + 0.1 * live.u / np.linalg.norm(live.u)
    off /= np.linalg.norm(off)
    assert abs((np.asarray(ROBOT.I) @ off) @ live.e) > 1e-4


def test_still_momentum_keeps_the_ball_from_rolling():
    """With a rotor stuck at a speed and M = 0 the ball cannot stop: it spins in place.

    The live rotors' momentum makes Omega lie along gamma, which the simulator keeps.
    """
    dead = 2
    rng = np.random.default_rng(7)
    q = _unit_quat(rng)
    y = rest_state(0.0, 0.0, tuple(q))
    gamma = quat_to_matrix(q)[2]
    k_live, sigma = still_momentum(ROBOT, dead, gamma, np.zeros(3), 120.0)
    assert abs(k_live @ live_plane(ROBOT, dead).e) < 1e-15 and abs(sigma) > 1e-3
    w = np.linalg.lstsq(ROBOT.rotor_inertia * np.asarray(ROBOT.N).T, k_live, rcond=None)[0]
    w[dead] = 120.0
    k = ROBOT.momentum(w)
    a = ROBOT.I + ROBOT.D * (np.eye(3) - np.outer(gamma, gamma))
    y[6:9] = np.linalg.solve(a, -k)             # M = 0
    y[12:15] = w
    np.testing.assert_allclose(y[6:9], sigma * gamma, atol=1e-12)
    held = Model(ROBOT, mode='speed', speeds=CallableSpeeds(lambda t: (w, np.zeros(3))))
    traj = integrate_adaptive(held, y, np.linspace(0.0, 2.0, 5), rtol=1e-12, atol=1e-14)
    assert np.abs(traj.y[:, 0:2]).max() < 1e-12         # it spins, it does not roll


def test_simulator_faults_conserve_the_momentum_and_hold_or_free_the_rotor():
    """Stuck, holding and free-running rotors, in each input mode: M is conserved.

    The faults are internal: the momentum about the contact point stays zero; a stuck rotor
    keeps its speed, a free one its axial momentum i (omega + (n, Omega)) (no friction).
    """
    cases = [('speed', 'ideal', '2 stuck 0.5'), ('speed', 'servo', '1 hold 0.5'),
             ('voltage', 'ideal', '3 free 0.5 0'), ('speed', 'ideal', '3 free 0.5 0')]
    for mode, follow, text in cases:
        fault = parse_fault(text)
        sim = RealTimeSim(ROBOT, Floor(), SimSettings(input_mode=mode, stream_follow=follow,
                                                      rotor_faults=(fault,)))
        after = []
        for k in range(150):
            t = 0.01 * k
            cmd = np.array([100 * np.sin(3 * t), 80 * np.cos(2 * t), 60 * np.sin(t)])
            if mode == 'speed':
                sim.command_speeds(cmd)
            else:
                sim.command_voltages(0.05 * cmd)
            sim.advance(0.01)
            if sim.t > 0.55:
                after.append(sim.y.copy())
        assert sim.applied_faults and sim.applied_faults[0][1] == fault, text
        r = fault.rotor
        for y in after:
            assert np.abs(momentum_fixed(ROBOT, y)).max() < 1e-9, text
        speeds = np.array([y[12 + r] for y in after])
        axial = np.array([ROBOT.rotor_inertia * (y[12 + r] + ROBOT.N[r] @ y[6:9])
                          for y in after])
        if fault.kind == 'stuck':
            assert np.abs(speeds).max() == 0.0, text
        elif fault.kind == 'hold':
            assert np.ptp(speeds) == 0.0 and abs(speeds[0]) > 1.0, text
        else:
            assert np.ptp(axial) < 1e-12 and np.ptp(speeds) > 0.1, text


def test_simulator_faults_parse_check_and_change_at_run_time():
    faults = parse_faults(['2 stuck 3.0', '1 free 2.5 1e-5', ''])
    assert [f.rotor for f in faults] == [0, 1] and faults[0].kind == 'free'
    assert faults[1].value == 0.0
    for bad in ('4 stuck 1', '1 broken 1', '1 stuck -1', '1 stuck', '1 stuck 1 nan'):
        with pytest.raises(SimulationError):
            parse_fault(bad)
    with pytest.raises(SimulationError):
        parse_faults(['1 stuck 1', '1 free 2'])
    sim = RealTimeSim(ROBOT, Floor(), SimSettings())
    sim.command_speeds(np.array([50.0, 40.0, 30.0]))
    sim.advance(0.2)
    settings = SimSettings(rotor_faults=parse_faults(['3 stuck 0']))
    sim.update(settings)                   # its onset has passed: it begins at the next step
    sim.advance(0.01)
    assert sim.faulty == [2] and sim.y[14] == 0.0
    sim.command_speeds(np.array([60.0, 50.0, 40.0]))
    sim.advance(0.05)
    assert sim.y[14] == 0.0 and sim.y[12] == 60.0
    sim.update(SimSettings())              # repaired
    sim.command_speeds(np.array([60.0, 50.0, 40.0]))
    sim.advance(0.01)
    assert sim.faulty == [] and sim.y[14] == 40.0


def test_two_rotor_planning_errors_are_clear():
    with pytest.raises(PlanningError, match='where the ball is'):
        plan_two_rotor([0.0, 0.0], ROBOT, 0)
    with pytest.raises(PlanningError, match='dead rotor'):
        live_plane(ROBOT, 3)


@pytest.mark.parametrize('kind', ['stuck', 'hold', 'free'])
def test_a_failed_rotor_is_declared_within_the_bound(kind):
    """A fault mid-goal is declared within 0.2 s of becoming visible, the goal aborted.

    Generated robots with servo lag, delays and noise; the right rotor; the ball brought to
    rest.

    Visible: a jam to zero at once (the speed drops); a rotor that holds its speed or runs free
    once its commands have moved 2 x the threshold from where they were at the fault and the
    slowest healthy response allowed (lag TAU_MAX behind DELAY_MAX) would have followed them
    (before that no measurement can tell it from a healthy rotor: the bound of the docs).
    """
    for index in range(3):
        scenario = generate(ROBOT, 4401, index, Ranges(push=(0.0, 0.0)))
        onset = 1.2
        dead = (index + ['stuck', 'hold', 'free'].index(kind)) % 3
        logs, commands = [], []

        def observe(what, t, value):
            if what == 'log' and 'failed:' in value:
                logs.append(value)
            elif what == 'command':
                commands.append((t, float(value[0][dead])))
        result = run_scenario(scenario, ROBOT, {'final_orientation': 'free'},
                              faults=(RotorFault(dead, kind, onset, math.nan),),
                              observer=observe, time_limit=12.0)
        assert logs, (kind, index, result.log)
        assert f'rotor {dead + 1} failed' in logs[0]
        declared = float(logs[0].split('declared at ')[1].split(' s')[0])
        visible = onset
        if kind != 'stuck':
            at_onset = [w for t, w in commands if t <= onset][-1]
            visible = next(t for t, w in commands
                           if t > onset and abs(w - at_onset) >= 2 * THRESHOLD) \
                + TAU_MAX + DELAY_MAX
        assert onset < declared <= visible + 0.2, (visible, logs[0])
        assert result.state == 'aborted' and 'rotor' in result.message, result.message


def test_no_false_alarm_over_100_healthy_goals():
    """No rotor is declared failed over 100 healthy goals.

    Generated robots (inertia, axes, servo lag 0-50 ms, command delay 0-20 ms, odometry and
    joint states delayed with jitter, odometry noise, floor resistance, a push).
    """
    ranges = Ranges(length=(0.5, 1.2))
    for index in range(100):
        scenario = generate(ROBOT, 2813, index, ranges)
        result = run_scenario(scenario, ROBOT, {'final_orientation': 'free'})
        assert not [line for line in result.log if 'failed:' in line], (index, result.log)


@pytest.mark.parametrize('dead', [0, 1, 2])
def test_after_a_rotor_fails_mid_goal_the_next_goal_is_reached_with_two(dead):
    """A rotor fails mid-goal: the next goal is reached with two, within 1 mm and 0.5 degree.

    The planner's robot is the truth; the fault is detected and the goal aborted; the next goal
    is a held-out point with a required orientation uniform on SO(3).
    """
    scenario = generate(ROBOT, 909, dead, NOMINAL)
    rng = np.random.default_rng(3030 + dead)
    result = run_scenario(scenario, ROBOT, None,
                          faults=(RotorFault(dead, 'stuck', 1.0 + 0.3 * dead, 0.0),),
                          next_goal=rng.uniform(-1.2, 1.2, (1, 2)))
    assert any(f'rotor {dead + 1} failed' in line for line in result.log), result.log
    assert result.state == 'succeeded', (result.message, result.log)
    assert result.position_error < 1e-3 and result.orientation_error_deg < 0.5
    assert result.settled


def test_the_monitor_is_quiet_on_a_rotor_that_follows_within_its_response():
    """A first-order rotor of 40 ms behind 30 ms (within the defaults) is not declared."""
    monitor = RotorMonitor()
    tau, delay, dt = 0.04, 0.03, 0.01
    sent, seen, w = [], [], np.zeros(3)
    t = 0.0
    for k in range(400):
        t = k * dt
        u = np.array([300 * np.sin(2 * t), 200 * np.sign(np.sin(5 * t)), 50.0])
        sent.append((t, u))
        past = [s for s in sent if s[0] <= t - delay]
        target = past[-1][1] if past else np.zeros(3)
        w = target + (w - target) * math.exp(-dt / tau)
        seen.append((t + dt, w.copy()))
        assert monitor.check(sent, seen) is None, t
