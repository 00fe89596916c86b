"""One generated scenario (:mod:`sphere_harness.scenarios`) through the planner's goal executor.

The pure counterpart of a run over ROS: the simulator (:class:`sphere_sim.realtime.RealTimeSim`,
RK4 at 1 kHz, the scenario's true robot, floor, servo, command delay and push) is the judge;
its odometry and joint states reach the planner as the nodes exchange them
(:class:`sphere_harness.sensing.NodeSensors`: the scenario's publish rate, noise, transport
delays and jitter, stamped with the time they were read, read by the planner node's own
conversion). The planner is the node's own object,
:class:`sphere_control.goal_executor.GoalExecutor`, with the config robot and the config's
closed-loop settings (:func:`sphere_control.planner_params.feedback_from`), ticked at the
command rate; its plans run at once (no simulated planning time). Nothing of the planner's
corrective loop is copied here.

After the goal ends the run goes on for :data:`SETTLE_WATCH` seconds with the ball held, and
how far the true ball moves then is recorded: a ``succeeded`` goal must be settled.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import inspect
import math
import time
from typing import Any, Callable, Mapping

import numpy as np

from sphere_common.param_table import defaults
from sphere_common.polyline import nearest_segments
from sphere_common.robot import RobotParams
from sphere_common.rotations import angle_between
from sphere_control.goal_executor import GoalExecutor, GoalPath, GoalSettings, GoalState, Log
from sphere_control.goal_executor import PlanStarted, SWITCH_LEAD
from sphere_control.planner_params import feedback_from, options_from, PLANNER_TABLE
from sphere_harness.scenarios import Scenario
from sphere_harness.sensing import NodeSensors
from sphere_harness.workers import FakeWorker
from sphere_sim.dynamics import Floor
from sphere_sim.realtime import RealTimeSim, SimSettings

#: Odometry and joint-states rate [Hz] (the simulator's publish_rate_hz default; a scenario
#: may have its own).
PUBLISH_RATE = 50.0
#: How long the ball is watched after the goal ended [s] (the settle rule's window).
SETTLE_WATCH = 2.0
#: Longest simulated time for one goal [s]; a goal still active then ends the run as 'timeout'.
RUN_LIMIT = 240.0
#: The pass mark of a run: within these of the goal's point and orientation [m], [rad].
POSITION_PASS = 0.001
ORIENTATION_PASS = math.radians(0.5)
#: Settled: in SETTLE_WATCH after the end, moved less than this [m] and turned less than this
#: [deg] (the settle rule).
SETTLE_MOTION, SETTLE_ROTATION_DEG = 5e-5, 0.01


def settled(motion: float, rotation_deg: float) -> bool:
    """Say whether a ball that moved ``motion`` [m] and turned ``rotation_deg`` is settled."""
    return motion < SETTLE_MOTION and rotation_deg < SETTLE_ROTATION_DEG


@dataclass
class ScenarioResult:
    """What became of one scenario (SI units; angles in degrees for reading)."""

    seed: int
    index: int
    state: str                      #: the goal's final state ('timeout': still active)
    message: str
    position_error: float           #: true contact point to the goal's last point [m]
    orientation_error_deg: float    #: true orientation to the required one [deg]
    time_to_end: float              #: from the goal sent to its final state [s]
    corrections: int
    settle_motion: float            #: largest displacement in SETTLE_WATCH after the end [m]
    settle_rotation_deg: float      #: largest rotation in that window [deg]
    saturated: int                  #: commands clipped to the rotor speed limit (last plan)
    voltage_saturated: int
    log: tuple[str, ...] = ()       #: the planner's log lines (sim time, text)
    #: the planner's estimate of the rotors' time constant and delay at the end [s] (NaN: none)
    estimated_time_constant: float = math.nan
    estimated_delay: float = math.nan
    #: the planner's estimate of the ball's inertia [kg m^2] and m R^2 at the end (none: ())
    estimated_inertia: tuple[float, ...] = ()
    estimated_m_r2: float = math.nan
    #: |K| the rotors hold at the end (true state) [kg m^2/s]: the momentum the floor took
    rotor_momentum: float = math.nan
    #: where the case's computing went [s of one core]: planning (the plan jobs), the
    #: executor's ticks, the simulation, the estimation jobs, and the whole run
    cpu_planning: float = 0.0
    cpu_ticks: float = 0.0
    cpu_simulation: float = 0.0
    cpu_estimation: float = 0.0
    cpu_total: float = 0.0
    #: goals sent after the first (``resend``), and how many continued the running plan
    updates: int = 0
    continued: int = 0

    @property
    def passed(self) -> bool:
        """Succeeded, within the pass marks and settled."""
        return (self.state == 'succeeded' and self.position_error <= POSITION_PASS
                and self.orientation_error_deg <= math.degrees(ORIENTATION_PASS)
                and self.settled)

    @property
    def settled(self) -> bool:
        return settled(self.settle_motion, self.settle_rotation_deg)

    def row(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop('log')
        d['passed'], d['settled'] = self.passed, self.settled
        return d


def planner_values(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Return the planner's parameter values: its table's defaults, with ``overrides``."""
    values = defaults(PLANNER_TABLE)
    values.update(overrides or {})
    return values


def run_scenario(scenario: Scenario, nominal: RobotParams,
                 planner: Mapping[str, Any] | None = None,
                 trace: list | None = None, known_ball: Any = None,
                 observer: Callable[[str, float, Any], None] | None = None,
                 resend: float = 0.0,
                 new_goal: tuple[float, np.ndarray] | None = None,
                 chain: tuple[float, list[np.ndarray]] | None = None,
                 time_limit: float = RUN_LIMIT, faults: tuple = (),
                 next_goal: np.ndarray | None = None) -> ScenarioResult:
    """Run ``scenario`` (goal sent at t = 0 to a ball at rest at the origin).

    :param nominal: the planner's robot (the config's; the scenario's robot is the truth).
    :param planner: planner parameter overrides (closed loop, required orientation).
    :param trace: if given, gets one row per command period: (t, state/phase, true distance
        to the goal's point [m], true orientation error [rad]).
    :param known_ball: a ball estimate the planner has before the goal (as from earlier
        goals: a :class:`sphere_control.estimation.BallInertia`), or None.
    :param observer: if given, told what the node would publish, as ``(kind, t, value)``:
        ``odom`` (the :class:`sphere_sim.sensors.OdometryReading` read at t),
        ``joint_states`` (rotor speeds), ``command`` ((speeds, voltages) sent at t),
        ``plan`` (a :class:`sphere_control.goal_executor.PlanStarted`), ``status`` (the goal
        record, when its state or phase changes) and ``log`` (a planner log line).
    :param resend: if > 0, the goal is sent again every ``resend`` seconds while it is active,
        as a navigation stack re-sends its path: from the ball's measured position, the poses
        still ahead of it (:func:`path_ahead`); the latest goal is the one judged.
    :param new_goal: ``(after, points)``: another goal (the same orientation) sent ``after``
        seconds after the first, while the ball moves; it is the one judged.
    :param chain: ``(share, [points, ...])``: goals sent one after the other, each when the
        goal before has run ``share`` of its plan's time, from the ball's measured position
        to ``points``; the last is the one judged.
    :param time_limit: sim time after which the run ends as ``timeout`` [s].
    :param faults: rotor faults of the simulator (:class:`sphere_sim.faults.RotorFault`).
    :param next_goal: points of a goal sent when the first one has ended (from the ball's
        measured position), with the scenario's orientation; it is the one judged.
    """
    started = time.perf_counter()
    cpu = dict.fromkeys(('planning', 'ticks', 'simulation', 'estimation'), 0.0)
    values = planner_values(planner)
    feedback = feedback_from(values)
    dt = 1.0 / float(values['command_rate_hz'])
    # (the scenario's orientation is required unless the overrides make it free)
    required = (planner or {}).get('final_orientation', 'path') == 'path'
    settings = GoalSettings(nominal, options_from(values), feedback, 'odom', 10 ** 6, required,
                            1000.0, values['goal_update'], values['goal_update_tolerance'],
                            bool(values['lead_in']))
    truth = scenario.robot
    servo = scenario.servo_time_constant
    sim = RealTimeSim(truth, Floor(scenario.rolling_resistance, scenario.spin_resistance),
                      SimSettings(stream_follow='servo' if servo > 0 else 'ideal',
                                  servo_time_constant=servo if servo > 0 else 0.02,
                                  physics_rate_hz=1000.0, command_timeout=0.5,
                                  pushes=(scenario.push_after, *scenario.push_impulse),
                                  command_delay=scenario.command_delay,
                                  delay_jitter=scenario.delay_jitter,
                                  delay_seed=scenario.index + 1,
                                  rotor_faults=tuple(faults)))
    sensors = NodeSensors(truth, scenario.publish_rate, dt,
                          np.random.default_rng(scenario.index + 1),
                          (scenario.odom_noise_position, scenario.odom_noise_angle, 0.0),
                          scenario.odom_delay, scenario.joint_states_delay,
                          scenario.delay_jitter)
    worker = FakeWorker()
    goals = GoalExecutor(worker, lambda: settings)
    if hasattr(goals, 'switch_lead'):   # (plans take no sim time here: a fixed takeover lead)
        goals.switch_lead = SWITCH_LEAD
    if known_ball is not None:
        goals.ball_estimate = known_ball
    stamped = 'stamp' in inspect.signature(goals.on_rotor_speeds).parameters
    estimating = hasattr(goals, 'estimation_job') and bool(values.get('rotor_estimation', True))
    qf = np.array(scenario.orientation, dtype=float)
    goal = np.array(chain[1][-1][-1] if chain is not None else scenario.path[-1]
                    if new_goal is None else new_goal[1][-1], dtype=float)
    if next_goal is not None:
        goal = np.asarray(next_goal, dtype=float)[-1]
    first = None
    record = None
    sent, updates, continued = 0.0, 0, 0
    k, t, ended = 0, 0.0, None
    watch: list[np.ndarray] = []
    log: list[str] = []
    status = None
    while True:
        reading = sensors.read(k, t, sim.y)
        if reading is not None and observer is not None:
            observer('odom', t, reading)
            observer('joint_states', t, sim.y[12:15].copy())
        for measurement in sensors.odometry(t):
            goals.on_odometry(measurement)
        for stamp, w in sensors.joint_states(t):
            if stamped:
                goals.on_rotor_speeds(w, stamp)
            else:           # a planner from before the stamps were paired (benchmarks)
                goals.on_rotor_speeds(w)
        if record is None and goals.odom is not None:
            record = goals.on_goal(GoalPath('odom', scenario.path_array, qf), t)
            sent = t
        elif resend > 0 and record is not None and record.active and t >= sent + resend \
                and goals.odom is not None:
            previous = record
            ahead = path_ahead(scenario.path_array, goals.odom.xy)
            record = goals.on_goal(GoalPath('odom', ahead, qf), t)
            sent = t
            updates += 1
            continued += 'continued' in previous.message
        elif new_goal is not None and updates == 0 and record is not None \
                and t >= sent + new_goal[0]:
            record = goals.on_goal(GoalPath('odom', np.asarray(new_goal[1], dtype=float), qf), t)
            updates += 1
        elif next_goal is not None and first is None and record is not None \
                and not record.active and goals.odom is not None:
            first = record
            points = np.vstack([goals.odom.xy, np.asarray(next_goal, dtype=float)])
            record = goals.on_goal(GoalPath('odom', points, qf), t)
            updates += 1
        elif chain is not None and record is not None and updates < len(chain[1]) \
                and record.state == GoalState.EXECUTING and goals.odom is not None \
                and goals.progress(record, t) >= chain[0]:
            points = np.vstack([goals.odom.xy, np.asarray(chain[1][updates], dtype=float)])
            record = goals.on_goal(GoalPath('odom', points, qf), t)
            updates += 1
        if worker.jobs:
            clock = time.perf_counter()
            done = worker.run()
            cpu['planning'] += time.perf_counter() - clock
            goals.on_plan_ready(*done, t, t)
        job = goals.estimation_job(t) if estimating else None
        if job is not None:       # (run at once: no simulated time passes, as for plans)
            # (a planner from before the ball's estimate: rotors only, raising when it cannot)
            take = getattr(goals, 'on_estimates', None) or goals.on_rotor_estimate
            clock = time.perf_counter()
            try:
                estimates = job()
            except ValueError as exc:       # not identifiable
                estimates = exc
            cpu['estimation'] += time.perf_counter() - clock
            take(estimates)
        for event in goals.events():
            if isinstance(event, Log):
                log.append(f'{t:8.2f} {event.text}')
                if observer is not None:
                    observer('log', t, event.text)
            elif isinstance(event, PlanStarted) and observer is not None:
                observer('plan', t, event)
        clock = time.perf_counter()
        command = goals.tick(t, t, float(values['odom_timeout']))
        cpu['ticks'] += time.perf_counter() - clock
        if command is not None:
            sim.command_speeds(command[0])
            if observer is not None:
                observer('command', t, command[:2])
        if observer is not None and record is not None \
                and (record.state, record.phase) != status:
            status = (record.state, record.phase)
            observer('status', t, record)
        clock = time.perf_counter()
        sim.advance(dt)
        cpu['simulation'] += time.perf_counter() - clock
        if trace is not None and record is not None:
            trace.append((t, f'{record.state.value}/{record.phase.value}',
                          float(np.hypot(*(sim.y[0:2] - goal))),
                          angle_between(qf, sim.y[2:6] / np.linalg.norm(sim.y[2:6]))))
        k += 1
        t = k * dt
        if record is not None and ended is None and not record.active \
                and (next_goal is None or first is not None):
            ended = t
        if ended is not None:
            watch.append(sim.y[0:6].copy())
            if t >= ended + SETTLE_WATCH - 1e-9:
                break
        if t > time_limit:
            break
    y = sim.y
    q_end = y[2:6] / np.linalg.norm(y[2:6])
    states = np.array(watch) if watch else y[None, 0:6]
    q0 = states[0, 2:6] / np.linalg.norm(states[0, 2:6])
    moved = float(np.max(np.linalg.norm(states[:, 0:2] - states[0, 0:2], axis=1)))
    turned = max(angle_between(q0, s[2:6] / np.linalg.norm(s[2:6])) for s in states)
    sat, vsat = goals.saturation()
    est = getattr(goals, 'rotor_estimate', None)
    ball = getattr(goals, 'ball_estimate', None)
    state = record.state.value if record is not None and ended is not None else 'timeout'
    return ScenarioResult(scenario.seed, scenario.index, state,
                          record.message if record is not None else 'no goal sent',
                          float(np.hypot(*(y[0:2] - goal))),
                          math.degrees(angle_between(qf, q_end)),
                          ended if ended is not None else t,
                          record.corrections if record is not None else 0,
                          moved, math.degrees(turned), sat, vsat, tuple(log),
                          *((est.time_constant, est.delay) if est is not None
                            else (math.nan, math.nan)),
                          *((tuple(float(v) for v in ball.inertia), ball.d) if ball is not None
                            else ((), math.nan)),
                          float(np.linalg.norm(truth.momentum(y[12:15]))),
                          *(cpu[k] for k in ('planning', 'ticks', 'simulation', 'estimation')),
                          time.perf_counter() - started, updates, continued)


def path_ahead(path: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Return ``xy`` and the poses of ``path`` after the segment nearest to it.

    What a navigation stack re-sends: its path from where the robot is now.
    """
    nearest = int(nearest_segments(xy, path)[0][0])
    return np.vstack([xy, path[nearest + 1:]])


def summarise(results: list[ScenarioResult]) -> dict[str, Any]:
    """Success rate, medians and 95th percentiles of the errors, time and loops."""
    def pct(values, q):
        return float(np.percentile(values, q)) if len(values) else math.nan
    pos = [r.position_error for r in results]
    ang = [r.orientation_error_deg for r in results]
    done = [r.time_to_end for r in results if r.passed]
    loops = [r.corrections for r in results]
    return {'scenarios': len(results), 'passed': sum(r.passed for r in results),
            'succeeded': sum(r.state == 'succeeded' for r in results),
            'succeeded_unsettled': sum(r.state == 'succeeded' and not r.settled
                                       for r in results),
            'position_error_median_mm': 1e3 * pct(pos, 50),
            'position_error_p95_mm': 1e3 * pct(pos, 95),
            'orientation_error_median_deg': pct(ang, 50),
            'orientation_error_p95_deg': pct(ang, 95),
            'time_to_success_median_s': pct(done, 50),
            'time_to_success_p95_s': pct(done, 95),
            'corrective_loops_median': pct(loops, 50),
            'corrective_loops_max': max(loops) if loops else 0}
