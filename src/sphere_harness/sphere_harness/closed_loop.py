"""Open and closed loop on the same scenarios, without ROS (used by tests, bench and demo).

The simulator (sphere_sim.realtime, RK4 at 1 kHz, ideal speed streaming) is the judge; the
planner's robot is config/sphere.yaml. Every command period (100 Hz) the planner node's own
logic (:class:`sphere_control.execution.Execution`) reads a measurement of the simulated state
(with odometry noise when asked) and streams rotor speeds: open loop the plan's, closed loop the
tracker's (planned with 20 % of the limits in reserve). The run lasts ``settle`` seconds past
the plan (closed loop: the tracker holds the goal), then the final state is read.

Scenarios (issue 7):

1. ``ideal``: the simulator's robot is the planner's;
2. ``model``: inertia and mass 10 % larger, rotor axes 2 degrees off (config/truth_heavier.yaml);
3. ``resistance``: viscous rolling resistance c_roll = 0.02 N m s (a rolling-resistance
   coefficient of about 0.006 at 0.2 m/s for this 3 kg, 0.15 m ball on a hard floor) and spin
   resistance 0.002 N m s;
4. ``push``: a push mid-path whose impulse would change the centre speed by 20 %;
5. ``noise``: odometry noise 2 mm, 0.5 degree, 0.01 rad/s (rotor encoders 0.1 rad/s), seed 7,
   together with 2-4.

The path: an S through four waypoints (1.2 m across, 1.58 m long, three rolls with spins at
the two corners), with its final orientation required.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sphere_common.params_file import load_table_values
from sphere_common.robot import robot_from_flat
from sphere_common.rotations import angle_between, quat_multiply, rotvec_to_quat
from sphere_control.correction import loop_path, MAX_CORRECTIONS
from sphere_control.correction import orientation_error, orientation_reached
from sphere_control.execution import Execution, Feedback, prepare
from sphere_control.feedback import Gains, measured_motion, Measurement
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_harness.robots import CONFIG, load_robot
from sphere_log.series import cross_track
from sphere_sim.dynamics import Floor, kinematics
from sphere_sim.realtime import RealTimeSim, SimSettings
from sphere_sim.sim_params import SIM_TABLE

SCENARIOS = ('ideal', 'model', 'resistance', 'push', 'noise')
#: A 1.2 m path: an S through four waypoints, smooth.
PATH = np.array([[0.0, 0.0], [0.4, 0.25], [0.8, -0.25], [1.2, 0.0]])
NOISE = {'position': 0.002, 'angle': np.radians(0.5), 'twist': 0.01, 'rotor': 0.1}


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


def run(scenario: str, mode: str, required_orientation: bool = True, settle: float = 3.0,
        dt: float = 0.01, seed: int = 7, qf=None, rotors: str = 'ideal',
        corrections: bool = True, compensate: bool = False) -> Outcome:
    """One scenario in one mode, through the planner node's own execution logic.

    :param qf: the required final orientation; None: the free plan's own (a reachable one).
    :param rotors: the simulated rotor model: ``ideal`` (speeds followed at once),
        ``servo20`` / ``servo50`` (first-order servo of 20 / 50 ms) or ``voltage`` (the
        simulator driven by the commanded motor voltages, rotor dynamics and back-EMF).
    :param corrections: closed loop with a required orientation: plan corrective loops as the
        planner node does (:mod:`sphere_control.correction`).
    :param compensate: servo rotors: the planner knows their time constant (parameter
        ``feedback.rotor_time_constant``) and pre-compensates its commands.
    """
    planner, truth = true_robot(scenario)
    if required_orientation and qf is None:
        free = plan_waypoints(PATH, planner)
        qf = free.sample(np.array([free.duration])).quat[0]
    qf = np.asarray(qf, dtype=float) if required_orientation else None
    follow = 'servo' if rotors.startswith('servo') else 'ideal'
    tau = float(rotors[5:]) * 1e-3 if rotors.startswith('servo') else 0.02
    gains = Gains(rotor_time_constant=tau if compensate and follow == 'servo' else 0.0)
    feedback = Feedback(gains, dt, settle) if mode == 'closed_loop' else None
    execution = Execution()
    plan = execution.start(PATH, PATH[0], np.array([1.0, 0.0, 0.0, 0.0]), qf, planner,
                           PlanOptions(), 0.0, feedback)
    pushes: tuple = ()
    if scenario in ('push', 'noise'):
        # centre speed change dv = J / (m + I_mean / R^2) for a rolling ball; 20 % of the
        # speed at mid-path, sideways to the motion
        t_push = 0.5 * plan.duration
        tab = plan.sample(np.array([t_push - 1e-3, t_push]))
        v = (tab.position[1] - tab.position[0]) / 1e-3
        m_eff = truth.mass + np.mean(truth.inertia) / truth.radius ** 2
        side = np.array([-v[1], v[0]]) / np.linalg.norm(v)
        j = 0.2 * np.linalg.norm(v) * m_eff * side
        pushes = (t_push, float(j[0]), float(j[1]))
    sim = RealTimeSim(truth, floor(scenario), SimSettings(
        input_mode='voltage' if rotors == 'voltage' else 'speed', stream_follow=follow,
        servo_time_constant=tau, physics_rate_hz=1000.0, command_timeout=0.0,
        pushes=pushes))
    rng = np.random.default_rng(seed)
    noisy = scenario == 'noise'
    path = plan.sample(plan.times(0.002)).position
    t, peak, worst, loops, slowed, min_rate = 0.0, 0.0, 0.0, 0, 0, 1.0
    end = plan.duration + settle
    # past ``end`` as long as the closed loop has not decided (it averages the pose at rest)
    while t < end - 1e-9 or (feedback is not None and execution.state == 'executing'
                             and t < end + 10.0):
        y = sim.y
        xy, q, om, w_meas = y[0:2].copy(), y[2:6] / np.linalg.norm(y[2:6]), y[6:9].copy(), \
            y[12:15].copy()
        if noisy:
            xy += rng.normal(0.0, NOISE['position'], 2)
            q = quat_multiply(rotvec_to_quat(rng.normal(0.0, NOISE['angle'], 3)), q)
            om += rng.normal(0.0, NOISE['twist'], 3)
            w_meas += rng.normal(0.0, NOISE['rotor'], 3)
        speed = float(np.linalg.norm(kinematics(truth, y)[0]))     # |v|, not noised here
        motion = measured_motion(speed, float(np.linalg.norm(om)), 0.0,
                                 NOISE['twist'] if noisy else 0.0)
        before = execution.state
        command = execution.command(t, Measurement(
            t, xy, q, om, w_meas, motion, NOISE['position'] if noisy else 0.0,
            NOISE['angle'] if noisy else 0.0))
        if command is not None:
            w = command[0]
            if rotors == 'voltage':
                sim.command_voltages(command[1])
            else:
                sim.command_speeds(w)
            peak = max(peak, float(np.abs(w).max()))
        sim.advance(dt)
        t += dt
        if loops == 0:      # the path's cross-track (a corrective loop leaves it on purpose)
            worst = max(worst, float(cross_track(sim.y[None, 0:2], path)[0]))
        tracker = execution.tracker
        if tracker is not None:
            slowed = max(slowed, tracker.slowed) if loops == 0 else slowed
            min_rate = min(min_rate, tracker.min_rate)
        if tracker is not None and execution.state == 'executing':
            # the plan's own clock runs slower while the rotors are at their limit
            end = max(end, (tracker.ended_at if tracker.ended_at is not None else t) + settle)
        rest = execution.rest_pose()
        # judged once, when the goal is reached (as the goal executor does)
        if corrections and feedback is not None and qf is not None and rest is not None \
                and before == 'executing' and execution.state == 'succeeded' \
                and loops < MAX_CORRECTIONS \
                and not orientation_reached(orientation_error(rest[1], qf),
                                            execution.rest_uncertainty,
                                            feedback.orientation_tolerance):
            # as the goal executor does: a corrective loop from the pose averaged at rest
            ends = execution.plan.sample(np.array([execution.plan.duration - 0.05,
                                                   execution.plan.duration]))
            points = loop_path(PATH[-1], ends.position[1] - ends.position[0], planner.radius)
            loops += 1
            fix, point = prepare(points, rest[0], rest[1], qf, planner, PlanOptions(), feedback)
            execution.begin(fix, point, t, feedback)
            end = t + fix.duration + settle
    q_end = sim.y[2:6] / np.linalg.norm(sim.y[2:6])
    q_goal = plan.sample(np.array([plan.duration])).quat[0]
    if qf is not None:
        q_goal = qf
    return Outcome(scenario, mode, float(np.hypot(*(sim.y[0:2] - PATH[-1]))),
                   angle_between(q_goal, q_end), worst, peak, execution.saturated,
                   plan.duration, loops, t, slowed, min_rate)
