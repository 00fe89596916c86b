"""Open and closed loop on the same scenarios, without ROS (used by tests, bench and demo).

The simulator (sphere_sim.realtime, RK4 at 1 kHz, ideal speed streaming) is the judge; the
planner's robot is config/sphere.yaml. Every command period (100 Hz) the planner node's own goal
executor (:class:`sphere_control.goal_executor.GoalExecutor`) reads the odometry and joint states
the simulator node would have published (100 Hz, with odometry noise when asked:
:class:`sphere_harness.sensing.NodeSensors`) and streams rotor speeds: open loop the plan's,
closed loop the tracker's (planned with 20 % of the limits in reserve), with its corrective
loops. The run lasts ``settle`` seconds past the goal's end (closed loop: the ball is held),
then the final state is read.

Scenarios (issue 7):

1. ``ideal``: the simulator's robot is the planner's;
2. ``model``: inertia and mass 10 % larger, rotor axes 2 degrees off (config/truth_heavier.yaml);
3. ``resistance``: viscous rolling resistance c_roll = 0.02 N m s (a rolling-resistance
   coefficient of about 0.006 at 0.2 m/s for this 3 kg, 0.15 m ball on a hard floor) and spin
   resistance 0.002 N m s;
4. ``push``: a push mid-path whose impulse would change the centre speed by 20 %;
5. ``noise``: odometry noise 2 mm, 0.5 degree, 0.01 rad/s (the rotor encoders noiseless, as the
   simulator node publishes them), seed 7,
   together with 2-4.

The path: an S through four waypoints (1.2 m across, 1.58 m long, three rolls with spins at
the two corners), with its final orientation required.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphere_common.params_file import load_table_values
from sphere_common.robot import robot_from_flat
from sphere_common.rotations import angle_between
from sphere_control.correction import ORIENTATION_TOLERANCE
from sphere_control.execution import Feedback
from sphere_control.feedback import Gains
from sphere_control.goal_executor import GoalExecutor, GoalPath, GoalSettings, PlanStarted
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_harness.robots import CONFIG, load_robot
from sphere_harness.sensing import NodeSensors
from sphere_harness.workers import FakeWorker
from sphere_log.series import cross_track
from sphere_sim.dynamics import Floor
from sphere_sim.realtime import RealTimeSim, SimSettings
from sphere_sim.sim_params import SIM_TABLE

SCENARIOS = ('ideal', 'model', 'resistance', 'push', 'noise')
#: A 1.2 m path: an S through four waypoints, smooth.
PATH = np.array([[0.0, 0.0], [0.4, 0.25], [0.8, -0.25], [1.2, 0.0]])
NOISE = {'position': 0.002, 'angle': np.radians(0.5), 'twist': 0.01}
#: Odometry and joint-states rate [Hz]: the simulator node's publish_rate_hz at the command
#: rate (its default is 50 Hz; the generated scenarios of scenario_run draw theirs).
PUBLISH_RATE = 100.0
#: Longest simulated run [s]: a goal still active then is a failure of the harness's run.
RUN_LIMIT = 300.0


@dataclass
class Outcome:
    scenario: str
    mode: str
    final_position_error: float
    final_orientation_error: float
    max_cross_track: float
    peak_rotor_speed: float
    saturated_ticks: int
    duration: float
    corrections: int = 0
    total_time: float = 0.0
    #: closed-loop commands with the plan slowed down (path-velocity control), slowest rate
    slowed_ticks: int = 0
    min_rate: float = 1.0


def true_robot(scenario: str):
    planner = load_robot('sphere')
    if scenario in ('model', 'noise'):
        values = load_table_values(CONFIG / 'sphere.yaml', 'sphere_sim', SIM_TABLE)
        values.update(load_table_values(CONFIG / 'truth_heavier.yaml', 'sphere_sim', SIM_TABLE))
        return planner, robot_from_flat(values)
    return planner, planner


def floor(scenario: str) -> Floor:
    if scenario in ('resistance', 'noise'):
        return Floor(rolling_resistance=0.02, spin_resistance=0.002)
    return Floor()


def _push(truth, run) -> tuple[float, float, float]:
    """Return a push (t, J_x, J_y) at mid-plan, sideways, of 20 % of the speed there.

    Centre speed change dv = J / (m + I_mean / R^2) for a rolling ball.
    """
    plan = run.plan
    t_push = 0.5 * plan.duration
    tab = plan.sample(np.array([t_push - 1e-3, t_push]))
    v = (tab.position[1] - tab.position[0]) / 1e-3
    m_eff = truth.mass + np.mean(truth.inertia) / truth.radius ** 2
    side = np.array([-v[1], v[0]]) / np.linalg.norm(v)
    j = 0.2 * np.linalg.norm(v) * m_eff * side
    return run.t0 + t_push, float(j[0]), float(j[1])


def run(scenario: str, mode: str, required_orientation: bool = True, settle: float = 3.0,
        dt: float = 0.01, seed: int = 7, qf=None, rotors: str = 'ideal',
        corrections: bool = True, compensate: bool = False) -> Outcome:
    """One scenario in one mode, through the planner node's own goal executor.

    :class:`sphere_control.goal_executor.GoalExecutor` (the object the node uses: planning,
    tracking, corrective loops, holding, the success rule) with a worker that plans at once
    (planning takes no simulated time) commands the simulator every ``dt``; the run goes on
    ``settle`` seconds after the goal ended (closed loop: the ball is held), then the final
    state is read.

    :param qf: the required final orientation; None: the free plan's own (a reachable one).
    :param rotors: the simulated rotor model: ``ideal`` (speeds followed at once),
        ``servo20`` / ``servo50`` (first-order servo of 20 / 50 ms) or ``voltage`` (the
        simulator driven by the commanded motor voltages, rotor dynamics and back-EMF).
    :param corrections: closed loop with a required orientation: corrective loops as the
        planner node plans them (:mod:`sphere_control.correction`); False: none (any final
        orientation counts as reached).
    :param compensate: servo rotors: the planner knows their time constant (parameter
        ``feedback.rotor_time_constant``) and pre-compensates its commands.
    """
    planner, truth = true_robot(scenario)
    if required_orientation and qf is None:
        free = plan_waypoints(PATH, planner)
        qf = free.sample(np.array([free.duration])).quat[0]
    qf = np.asarray(qf, dtype=float) if required_orientation else np.array([1.0, 0, 0, 0])
    follow = 'servo' if rotors.startswith('servo') else 'ideal'
    tau = float(rotors[5:]) * 1e-3 if rotors.startswith('servo') else 0.02
    gains = Gains(rotor_time_constant=tau if compensate and follow == 'servo' else 0.0)
    feedback = None
    if mode == 'closed_loop':
        feedback = Feedback(gains, dt, settle, orientation_tolerance=(
            ORIENTATION_TOLERANCE if corrections else np.pi))
    worker = FakeWorker()
    goals = GoalExecutor(worker, lambda: GoalSettings(
        planner, PlanOptions(), feedback, 'odom', 10 ** 6, required_orientation, 1.0 / dt))
    sim = RealTimeSim(truth, floor(scenario), SimSettings(
        input_mode='voltage' if rotors == 'voltage' else 'speed', stream_follow=follow,
        servo_time_constant=tau, physics_rate_hz=1000.0, command_timeout=0.0))
    noisy = scenario == 'noise'
    sensors = NodeSensors(truth, PUBLISH_RATE, dt, np.random.default_rng(seed), tuple(
        NOISE[k] if noisy else 0.0 for k in ('position', 'angle', 'twist')))
    t, peak, worst, slowed, min_rate, ended = 0.0, 0.0, 0.0, 0, 1.0, None
    record, first, path = None, None, None
    k = 0
    while ended is None or t < ended + settle - 1e-9:
        sensors.read(k, t, sim.y)
        for measurement in sensors.odometry(t):
            goals.on_odometry(measurement)
        for stamp, w_meas in sensors.joint_states(t):
            goals.on_rotor_speeds(w_meas, stamp)
        if record is None:
            record = goals.on_goal(GoalPath('odom', PATH, qf), t)
        if worker.jobs:
            goals.on_plan_ready(*worker.run(), t, t)
        for event in goals.events():
            if isinstance(event, PlanStarted) and first is None:
                first = event.run
                path = first.plan.sample(first.plan.times(0.002)).position
                if scenario in ('push', 'noise'):
                    sim.pending_pushes = [_push(truth, first)]
        command = goals.tick(t, t, 0.0)
        if command is not None:
            w = command[0]
            if rotors == 'voltage':
                sim.command_voltages(command[1])
            else:
                sim.command_speeds(w)
            peak = max(peak, float(np.abs(w).max()))
        sim.advance(dt)
        k += 1
        t = k * dt
        if record.corrections == 0 and path is not None:
            # the path's cross-track (a corrective loop leaves it on purpose)
            worst = max(worst, float(cross_track(sim.y[None, 0:2], path)[0]))
            tracker = goals.execution.tracker
            if tracker is not None:
                slowed, min_rate = max(slowed, tracker.slowed), min(min_rate, tracker.min_rate)
        if ended is None and not record.active:
            ended = t
        if t > RUN_LIMIT:
            raise RuntimeError(f'{scenario}/{mode}: the goal did not end in {RUN_LIMIT:g} s '
                               f'({record.state}: {record.message})')
    if first is None:
        raise RuntimeError(f'{scenario}/{mode}: goal {record.state}: {record.message}')
    q_end = sim.y[2:6] / np.linalg.norm(sim.y[2:6])
    q_goal = qf if required_orientation else first.plan.sample(
        np.array([first.plan.duration])).quat[0]
    return Outcome(scenario, mode, float(np.hypot(*(sim.y[0:2] - PATH[-1]))),
                   angle_between(q_goal, q_end), worst, peak, goals.saturation()[0],
                   first.duration, record.corrections, ended, slowed, min_rate)
