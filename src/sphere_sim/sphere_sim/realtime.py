"""Real-time stepping of the simulator: inputs, watchdog, pushes, noise (pure, no ROS).

The node calls :meth:`RealTimeSim.advance` with the sim time elapsed since the last call and
feeds it commands; everything that is not message handling lives here.

Inputs (parameter ``input``):

- ``speed``: streamed setpoints, followed ideally (the rotors jump to each setpoint, the momentum
  about the contact point is conserved across the jump) or by a first-order servo; or a whole
  timed plan (rotor speeds with their derivatives) joined by Hermite interpolation.
- ``voltage``: streamed motor voltages, held between updates.

Delay: a streamed command (speeds or voltages) takes effect ``command_delay`` plus a uniform
0..``delay_jitter`` after it is given (order kept, :class:`sphere_sim.delays.DelayLine`), on the
physics step at or after that time; a timed plan starts at once.

Rotor faults (``rotor_faults``, :mod:`sphere_sim.faults`): from its onset a faulty rotor
is stuck, holds its speed or runs free, whatever it is commanded; the onset is an event of the
stepping, as a push is.

Watchdog: when streamed commands are older than ``command_timeout``, the rotor speed setpoint
ramps linearly to zero over ``stop_ramp_time`` (voltages drop to zero), so the ball comes to
rest; a finished timed plan holds its last point (at rest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import SimulationError
from sphere_common.robot import RobotParams
from sphere_sim.compiled import fixed_step_compiled
from sphere_sim.delays import DelayLine
from sphere_sim.dynamics import energy, Floor, kinematics, momentum_fixed, push_jump
from sphere_sim.dynamics import rest_state, rotation, rotor_jump, SERVO_TIME_CONSTANT, slip
from sphere_sim.faults import kernel_faults, RotorFault
from sphere_sim.inputs import HermiteSpeeds, reached, SplineVoltages
from sphere_sim.integrators import FixedStep, Model

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class SimSettings:
    """Settings of a real-time run (see the simulator's parameter table for units)."""

    input_mode: str = 'speed'
    stream_follow: str = 'ideal'
    servo_time_constant: float = SERVO_TIME_CONSTANT
    physics_rate_hz: float = 1000.0
    command_timeout: float = 0.5
    stop_ramp_time: float = 1.0
    initial_x: float = 0.0
    initial_y: float = 0.0
    initial_orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    pushes: tuple[float, ...] = ()
    #: step with the compiled RK4 (sphere_sim.compiled) between events, else with the Python
    #: RK4 (sphere_sim.integrators.FixedStep, the reference): one loop, two steppers
    compiled: bool = True
    #: delay before a streamed command takes effect [s], and the width of its uniform jitter
    command_delay: float = 0.0
    delay_jitter: float = 0.0
    #: seed of the jitter's generator
    delay_seed: int = 0
    #: rotor faults (:class:`sphere_sim.faults.RotorFault`), by onset
    rotor_faults: tuple[RotorFault, ...] = ()


class RealTimeSim:
    """A fixed-step simulation that accepts commands as it goes."""

    def __init__(self, robot: RobotParams, floor: Floor, settings: SimSettings) -> None:
        self.robot, self.floor, self.settings = robot, floor, settings
        #: pushes applied so far, (t, J_x, J_y), for the node to log
        self.applied_pushes: list[tuple[float, float, float]] = []
        #: faults that began so far, for the node to log
        self.applied_faults: list[tuple[float, RotorFault]] = []
        self.reset()

    def update(self, settings: SimSettings | None = None, floor: Floor | None = None) -> None:
        """Change settings or floor while running: the state and time are kept.

        The input kind, the servo and the physics rate must not change (they shape the model; the
        node declares them read-only); new pushes replace the ones still to come (those whose time
        has passed are applied at the next step); new rotor faults replace the list (a rotor no
        longer listed is repaired at once, one whose onset has passed begins at the next step);
        the initial state applies at the next :meth:`reset`.
        """
        old = self.settings
        if settings is not None:
            for name in ('input_mode', 'stream_follow', 'servo_time_constant', 'physics_rate_hz',
                         'compiled', 'command_delay', 'delay_jitter', 'delay_seed'):
                if getattr(settings, name) != getattr(old, name):
                    raise SimulationError(f'{name} cannot change while running')
            self.settings = settings
            if settings.pushes != old.pushes:
                triples = np.asarray(settings.pushes, dtype=float).reshape(-1, 3)
                self.pending_pushes = sorted(map(tuple, triples))
            if settings.rotor_faults != old.rotor_faults:
                keep = {f.rotor: f for f in self.active_faults}
                self.active_faults = [f for f in settings.rotor_faults
                                      if keep.get(f.rotor) == f]
                self.pending_faults = [f for f in settings.rotor_faults
                                       if f not in self.active_faults]
        if floor is not None:
            self.floor = floor
        self.model = self._model()
        self._input_key = None

    def reset(self) -> None:
        """Back to the initial state, at rest, with no command."""
        s = self.settings
        self.t = 0.0
        self.step_start = 0.0
        self.carry = 0.0
        self.y = rest_state(s.initial_x, s.initial_y, s.initial_orientation)
        self.held = np.zeros(3)
        self.last_command = -np.inf
        self.stale = False
        self.stale_since = 0.0
        self.stale_from = np.zeros(3)
        self.trajectory: tuple[float, HermiteSpeeds] | None = None
        triples = np.asarray(s.pushes, dtype=float).reshape(-1, 3)
        self.pending_pushes = sorted(map(tuple, triples))
        #: rotor faults in force, and those still to begin (by onset)
        self.active_faults: list[RotorFault] = []
        self.pending_faults: list[RotorFault] = list(s.rotor_faults)
        self.model = self._model()
        self.h = 1.0 / s.physics_rate_hz
        #: streamed commands on their way: (kind, value)
        self.commands = DelayLine(s.command_delay, s.delay_jitter,
                                  np.random.default_rng(s.delay_seed))

    def _model(self) -> Model:
        s = self.settings
        mode = 'voltage' if s.input_mode == 'voltage' else (
            'servo' if s.stream_follow == 'servo' else 'speed')
        return Model(self.robot, self.floor, mode, speeds=self._speeds,
                     setpoints=self._setpoint, servo_tau=s.servo_time_constant,
                     voltages=self._voltage, faults=self._faults())

    def _faults(self) -> tuple[tuple[int, float], ...]:
        """Return the kernel's (kind, friction) per rotor, or () when every rotor is healthy."""
        if not getattr(self, 'active_faults', None):
            return ()
        return kernel_faults(self.active_faults, self.floor.bearing_friction)

    @property
    def faulty(self) -> list[int]:
        """Indices of the rotors whose fault has begun."""
        return sorted(f.rotor for f in self.active_faults)

    def _keep_faulty(self, w: Vec) -> Vec:
        """``w`` with the faulty rotors' entries replaced by their present speeds."""
        w = np.array(w, dtype=float)
        for k in self.faulty:
            w[k] = self.y[12 + k]
        return w

    # -- inputs -------------------------------------------------------------------------------
    def _ramp(self, t: float) -> tuple[Vec, Vec]:
        end = self.stale_since + self.settings.stop_ramp_time
        # A step that ends at the ramp's end evaluates the ramp at its last stage, a step that
        # starts there must not: the input has a kink, and each step sees one side of it.
        if reached(self.step_start, end) or not reached(end, t):
            return np.zeros(3), np.zeros(3)
        frac = min((t - self.stale_since) / self.settings.stop_ramp_time, 1.0)
        return self.stale_from * (1.0 - frac), -self.stale_from / self.settings.stop_ramp_time

    def _speeds(self, t: float) -> tuple[Vec, Vec]:
        if self.trajectory is not None:
            t0, spline = self.trajectory
            # a step that starts at the plan's end (to round-off) is past it: the input has a
            # kink there, and each step must see one side of it only
            if reached(self.step_start - t0, spline.t_end):
                return spline(spline.t_end + 1.0)
            return spline(t - t0)
        if self.stale:
            return self._ramp(t)
        return self.held, np.zeros(3)

    def _setpoint(self, t: float) -> Vec:
        return self._speeds(t)[0]

    def _voltage(self, t: float) -> Vec:
        return np.zeros(3) if self.stale else self.held

    def command_speeds(self, w: Vec) -> None:
        """Set a streamed rotor-speed setpoint [rad/s], effective now (or after the delay)."""
        self._stream('speed', w)

    def _apply_speeds(self, w: Vec) -> None:
        self.trajectory = None
        self.stale = False
        self.last_command = self.t
        if self.model.mode == 'speed':
            free = tuple(f.rotor for f in self.active_faults if f.kind == 'free')
            self.y = rotor_jump(self.robot, self.y, self._keep_faulty(w), free)
        self.held = np.asarray(w, dtype=float).copy()

    def command_voltages(self, u: Vec) -> None:
        """Set a streamed motor-voltage command [V], held until the next (after the delay)."""
        self._stream('voltage', u)

    def _stream(self, kind: str, value: Vec) -> None:
        """Apply a streamed command now, or queue it for the command delay."""
        self._check_stream(kind)
        value = np.asarray(value, dtype=float).copy()
        if self.commands.active:
            self.commands.push(self.t + self.carry, (kind, value))
        else:
            self._apply(kind, value)

    def _apply(self, kind: str, value: Vec) -> None:
        (self._apply_speeds if kind == 'speed' else self._apply_voltages)(value)

    def _apply_voltages(self, u: Vec) -> None:
        self.stale = False
        self.last_command = self.t
        self.held = np.asarray(u, dtype=float).copy()

    def command_trajectory(self, t: Vec, w: Vec, dw: Vec) -> None:
        """Start a whole timed plan now: rotor speeds and their derivatives at times t."""
        self._check_stream('speed')
        if np.linalg.norm(self._keep_faulty(w[0]) - self.y[12:15]) > \
                1e-6 * max(1.0, np.abs(w).max()):
            raise SimulationError('a trajectory must start at the current rotor speeds '
                                  f'{self.y[12:15].tolist()}, not {w[0].tolist()}')
        self.trajectory = (self.t - float(t[0]), HermiteSpeeds(t, w, dw))
        self.stale = False
        self.held = w[-1].copy()
        self.last_command = self.t + float(t[-1] - t[0])

    def _check_stream(self, kind: str) -> None:
        wanted = 'voltage' if self.settings.input_mode == 'voltage' else 'speed'
        if kind != wanted:
            raise SimulationError(f'{kind} commands are ignored: the simulator input is '
                                  f'{self.settings.input_mode}')

    # -- stepping -----------------------------------------------------------------------------
    def advance(self, duration: float) -> int:
        """Step the physics by ``duration`` seconds of sim time; returns the step count.

        One loop for every input: between events (a command's timeout, the end of the
        watchdog's ramp or of a timed plan, a push) the input is one smooth table, stepped in
        one call of the RK4 (compiled, or the Python reference); the servo is a mode of the
        same right-hand side (its rotor speeds are integrated, the others prescribed).
        """
        self.carry += duration
        steps = int(np.floor(self.carry / self.h + 1e-9))
        self.carry -= steps * self.h
        done = 0
        while done < steps:
            for kind, value in self.commands.pop_due(self.t):
                self._apply(kind, value)
            self._watchdog()
            model, offset, limit = self._segment()
            n = min(steps - done, limit)
            start = self.t
            self.step_start = start + (n - 1) * self.h
            self.y = self._rk4(model, start - offset, n)
            self.t = start + n * self.h
            if self.model.mode == 'speed':
                # prescribed speeds: the rotors are where the input says (the integrated copy
                # would miss a kink of the input inside a step, such as the end of a ramp)
                self.y[12:15] = self._keep_faulty(self._speeds(self.t)[0])
            self._after_step()
            done += n
        return steps

    def _rk4(self, model: Model, t0: float, n: int) -> Vec:
        if self.settings.compiled:
            return fixed_step_compiled(model, self.y, t0, self.h, n)
        stepper = FixedStep(model, self.y, t0, self.h)
        for _ in range(n):
            stepper.step()
        return stepper.y

    def _after_step(self) -> None:
        while self.pending_pushes and self.pending_pushes[0][0] <= self.t:
            _, jx, jy = self.pending_pushes.pop(0)
            self.y = push_jump(self.robot, self.y, np.array([jx, jy]))
            self.applied_pushes.append((self.t, jx, jy))
        if self.pending_faults and self.pending_faults[0].time <= self.t + 1e-12:
            self._begin_faults()
        if not np.all(np.isfinite(self.y)):
            raise SimulationError(f'the state became non-finite at t = {self.t:.6g} s')

    def _begin_faults(self) -> None:
        """Start the faults whose onset has come (a stuck rotor's speed steps, M conserved)."""
        while self.pending_faults and self.pending_faults[0].time <= self.t + 1e-12:
            fault = self.pending_faults.pop(0)
            if fault.kind == 'stuck':
                w = self.y[12:15].copy()
                w[fault.rotor] = fault.value
                self.y = rotor_jump(self.robot, self.y, w)
            self.active_faults = [f for f in self.active_faults if f.rotor != fault.rotor]
            self.active_faults.append(fault)
            self.applied_faults.append((self.t, fault))
        self.model = self._model()
        self._input_key = None

    # -- segments between events --------------------------------------------------------------
    def _steps_to(self, t_event: float) -> int:
        """Return the steps from now until the first step that ends at or after t_event (>= 1)."""
        return max(1, int(np.ceil((t_event - self.t) / self.h - 1e-9)))

    def _segment(self) -> tuple[Model, float, int]:
        """Return the input up to the next event as a compiled-friendly model.

        (model, time offset of the model's clock, largest step count before the next event).
        """
        t = self.t
        limit = 1 << 30
        if self.pending_pushes:
            limit = min(limit, self._steps_to(self.pending_pushes[0][0]))
        if self.pending_faults:
            limit = min(limit, self._steps_to(self.pending_faults[0].time))
        if self.commands.queue:
            limit = min(limit, self._steps_to(self.commands.next_due()))
        timeout = self.settings.command_timeout
        if self.model.mode == 'voltage':
            u = np.zeros(3) if self.stale else self.held
            if timeout > 0 and not self.stale and np.isfinite(self.last_command):
                limit = min(limit, self._steps_to(self.last_command + timeout))
            key = ('u', tuple(u))
            return self._cached(key, lambda: Model(
                self.robot, self.floor, 'voltage', faults=self._faults(),
                voltages=SplineVoltages([0.0, 1.0], [u, u]))), t, limit
        if self.trajectory is not None:
            t0, spline = self.trajectory
            limit = min(limit, self._steps_to(t0 + spline.t_end))
            return self._cached(('plan', id(spline)), lambda: self._table_model(spline)), \
                t0, limit
        if self.stale:
            end = self.stale_since + self.settings.stop_ramp_time
            if not reached(t, end):
                limit = min(limit, self._steps_to(end))
                w0, tr = self.stale_from, self.settings.stop_ramp_time
                key = ('ramp', tuple(w0), self.stale_since, tr)
                return self._cached(key, lambda: self._table_model(HermiteSpeeds(
                    [self.stale_since, end], [w0, np.zeros(3)], [-w0 / tr, -w0 / tr]))), \
                    0.0, limit
            w = np.zeros(3)
        else:
            w = self.held
            if timeout > 0 and np.isfinite(self.last_command):
                limit = min(limit, self._steps_to(self.last_command + timeout))
        key = ('w', tuple(w))
        return self._cached(key, lambda: self._table_model(HermiteSpeeds.held(w))), t, limit

    def _table_model(self, speeds: HermiteSpeeds) -> Model:
        """Return the speed table as prescribed speeds, or as the servo's setpoints."""
        if self.model.mode == 'servo':
            return Model(self.robot, self.floor, 'servo', setpoints=speeds,
                         servo_tau=self.settings.servo_time_constant, faults=self._faults())
        return Model(self.robot, self.floor, 'speed', speeds=speeds, faults=self._faults())

    def _cached(self, key, build):
        """Return the model of the input ``key``, made by ``build`` when the input changed.

        The last one is kept: held speeds stay for many steps, and a model packs the robot's
        parameters when it is made.
        """
        if getattr(self, '_input_key', None) != key:
            self._input_key, self._input = key, build()
        return self._input

    def _watchdog(self) -> None:
        timeout = self.settings.command_timeout
        if self.trajectory is not None:
            t0, spline = self.trajectory
            if reached(self.t - t0, spline.t_end):
                self.trajectory = None
            return
        if timeout > 0 and not self.stale and self.t - self.last_command > timeout \
                and np.isfinite(self.last_command):
            self.stale = True
            self.stale_since = self.t
            self.stale_from = self.y[12:15].copy()

    # -- health -------------------------------------------------------------------------------
    def health(self) -> dict[str, float]:
        """Momentum in fixed axes, energy, no-slip residual and orthonormality drift."""
        dxy, _ = kinematics(self.robot, self.y)
        rq = rotation(self.y[2:6])
        m = momentum_fixed(self.robot, self.y)
        return {'M_x': m[0], 'M_y': m[1], 'M_z': m[2], 'energy': energy(self.robot, self.y),
                'slip': slip(self.robot, self.y, dxy),
                'orthonormality': float(np.abs(rq @ rq.T - np.eye(3)).max()),
                'quaternion_norm_drift': float(abs(np.linalg.norm(self.y[2:6]) - 1.0))}

    def motor_torque(self) -> Vec:
        """Torque each motor applies to its rotor [N m] (rotor axial momentum rate)."""
        if self.model.mode == 'voltage':
            return self.robot.c_u * self.held - self.robot.c_v * self.y[12:15]
        _, dw = self._speeds(self.t)
        dy = self.model.rhs(self.t, self.y)
        return self.robot.rotor_inertia * (np.asarray(dw) + self.robot.N @ dy[6:9])
