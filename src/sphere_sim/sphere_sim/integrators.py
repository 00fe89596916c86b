"""Integrators of the ball-and-rotor dynamics: adaptive (accuracy) and fixed step (real time).

- :func:`integrate_adaptive`: scipy ``solve_ivp`` (DOP853 by default, tolerances as arguments),
  ``sol.success`` checked; discontinuities (pushes, steps of streamed setpoints) split the run.
- :class:`FixedStep`: classic fourth-order Runge-Kutta with a constant step, for stepping in
  real time inside the node.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from sphere_common.errors import SimulationError
from sphere_common.robot import RobotParams
from sphere_sim.dynamics import Floor, MODE_CODES, pack, push_jump, rhs_kernel, rotor_jump
from sphere_sim.dynamics import SERVO_TIME_CONSTANT, STATE_SIZE
from sphere_sim.inputs import reached

Vec = NDArray[np.float64]
SpeedFn = Callable[[float], tuple[Vec, Vec]]
SetpointFn = Callable[[float], Vec]
VoltageFn = Callable[[float], Vec]


@dataclass(frozen=True)
class Model:
    """The robot, its floor and what drives its rotors.

    :param robot: the true robot (may differ from the planner's).
    :param floor: dissipation.
    :param mode: ``speed`` (speeds prescribed by ``speeds``), ``servo`` (``setpoints``, a
        function of time or a speed table such as :class:`~sphere_sim.inputs.HermiteSpeeds`,
        followed by a first-order servo of time constant ``servo_tau``) or ``voltage``
        (``voltages``).
    """

    robot: RobotParams
    floor: Floor = field(default_factory=Floor)
    mode: str = 'speed'
    speeds: SpeedFn | None = None
    setpoints: SetpointFn | None = None
    servo_tau: float = SERVO_TIME_CONSTANT
    voltages: VoltageFn | None = None
    #: (kind, friction) of each rotor (:func:`sphere_sim.faults.kernel_faults`); empty: healthy
    faults: tuple[tuple[int, float], ...] = ()
    #: the kernel's parameter vector (:func:`sphere_sim.dynamics.pack`), set at creation
    params: Vec = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        needed = {'speed': self.speeds, 'servo': self.setpoints, 'voltage': self.voltages}
        if self.mode not in needed:
            raise SimulationError(f'input mode {self.mode!r} is not speed, servo or voltage')
        if needed[self.mode] is None:
            raise SimulationError(f'input mode {self.mode} needs its input function')
        if not self.servo_tau > 0:
            raise SimulationError('servo_tau must be positive')
        object.__setattr__(self, 'params',
                           pack(self.robot, self.floor, self.servo_tau, self.faults))

    @property
    def code(self) -> int:
        """The kernel's input mode (``sphere_sim.dynamics.MODE_*``)."""
        return MODE_CODES[self.mode]

    def rhs(self, t: float, y: Vec) -> Vec:
        """dy/dt at time t (:func:`sphere_sim.dynamics.rhs_kernel` with this input)."""
        out = np.empty(STATE_SIZE)
        if self.mode == 'speed':
            w, dw = self.speeds(t)  # type: ignore[misc]
            u0, u1 = np.asarray(w, dtype=float), np.asarray(dw, dtype=float)
        elif self.mode == 'servo':
            setpoint = self.setpoints(t)  # type: ignore[misc]
            if isinstance(setpoint, tuple):         # a speed table: its speeds are the setpoints
                setpoint = setpoint[0]
            u0, u1 = np.asarray(setpoint, dtype=float), _ZERO
        else:
            u0, u1 = np.asarray(self.voltages(t), dtype=float), _ZERO  # type: ignore[misc]
        rhs_kernel(np.asarray(y, dtype=float), self.params, self.code, u0, u1, out)
        return out


_ZERO = np.zeros(3)


@dataclass(frozen=True)
class Jump:
    """A discontinuity at time ``t``: the state is replaced by ``apply(y)``."""

    t: float
    apply: Callable[[Vec], Vec]


def push(robot: RobotParams, t: float, impulse: ArrayLike) -> Jump:
    """Return an impulsive horizontal push J [N s] (fixed frame) at the centre at time t."""
    j = np.asarray(impulse, dtype=float)
    return Jump(t, lambda y: push_jump(robot, y, j))


def rotor_step(robot: RobotParams, t: float, new_speeds: ArrayLike) -> Jump:
    """Rotor speeds step to ``new_speeds`` at time t with M conserved (ideal streaming)."""
    w_new = np.asarray(new_speeds, dtype=float)
    return Jump(t, lambda y: rotor_jump(robot, y, w_new))


@dataclass(frozen=True)
class Trajectory:
    """States y (n, 15) at times t (n,), quaternions normalised."""

    t: Vec
    y: Vec
    evaluations: int = 0


def _normalised(y: Vec) -> Vec:
    y = np.array(y, dtype=float)
    y[..., 2:6] /= np.linalg.norm(y[..., 2:6], axis=-1, keepdims=True)
    return y


#: ``solve(y, start, stop, times) -> (states at times, evaluations)``: one jump-free segment,
#: ``times`` increasing, from ``start`` (or the first output) to ``stop``, both included.
SegmentSolver = Callable[[Vec, float, float, Vec], tuple[Vec, int]]


def check_request(t_eval: ArrayLike, rtol: float, atol: float) -> Vec:
    """t_eval as an array; SimulationError unless it increases and the tolerances are > 0."""
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) < 0):
        raise SimulationError('t_eval must be a non-empty increasing array')
    if not (rtol > 0 and atol > 0):
        raise SimulationError('tolerances must be positive')
    return t_eval


def integrate_segments(solve: SegmentSolver, y0: ArrayLike, t_eval: Vec,
                       jumps: Sequence[Jump] = ()) -> Trajectory:
    """Integrate across jumps of the state.

    Split [t_eval[0], t_eval[-1]] at the jumps, solve each segment with ``solve``, apply each jump
    to the state at its time, and report the states at every t_eval.
    """
    y = np.asarray(y0, dtype=float).copy()
    t0, t1 = float(t_eval[0]), float(t_eval[-1])
    cuts = sorted((j for j in jumps if t0 < j.t < t1), key=lambda j: j.t)
    bounds = [t0] + [j.t for j in cuts] + [t1]
    out = np.empty((t_eval.size, y.size))
    nfev = 0
    for k in range(len(bounds) - 1):
        start, stop = bounds[k], bounds[k + 1]
        last = k == len(bounds) - 2
        sel = (t_eval >= start) & ((t_eval <= stop) if last else (t_eval < stop))
        times = np.unique(np.concatenate([t_eval[sel], [stop]]))
        if stop > start:
            states, count = solve(y, start, stop, times)
            nfev += count
        else:
            states = np.repeat(y[None], times.size, axis=0)
        out[sel] = states[np.searchsorted(times, t_eval[sel])]
        y = _normalised(states[-1])
        if not last:
            y = cuts[k].apply(y)
    return Trajectory(t_eval, _normalised(out), nfev)


def integrate_adaptive(model: Model, y0: ArrayLike, t_eval: ArrayLike, rtol: float = 1e-10,
                       atol: float = 1e-12, method: str = 'DOP853',
                       jumps: Sequence[Jump] = ()) -> Trajectory:
    """Integrate from y0 at t_eval[0], reporting the state at every t_eval.

    :raises SimulationError: with the integrator's message if it fails.
    """
    t_eval = check_request(t_eval, rtol, atol)

    def solve(y: Vec, start: float, stop: float, times: Vec) -> tuple[Vec, int]:
        sol = solve_ivp(model.rhs, (start, stop), y, method=method, rtol=rtol, atol=atol,
                        t_eval=times)
        if not sol.success:
            raise SimulationError(f'integration failed at t = {sol.t[-1]:.6g} s: '
                                  f'{sol.message}')
        return sol.y.T, sol.nfev

    return integrate_segments(solve, y0, t_eval, jumps)


class FixedStep:
    """Classic RK4 with step h, carrying its own state (for real-time stepping).

    :param model: the model to integrate.
    :param y0: initial state; :param t0: initial time [s]; :param h: step [s].
    """

    def __init__(self, model: Model, y0: ArrayLike, t0: float, h: float) -> None:
        if not h > 0:
            raise SimulationError('the fixed step must be positive')
        self.model = model
        self.y = np.asarray(y0, dtype=float).copy()
        self.t = float(t0)
        self.h = float(h)

    def step(self) -> Vec:
        """Advance one step and return the new state."""
        f, t, y, h = self.model.rhs, self.t, self.y, self.h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        self.y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.y[2:6] /= np.linalg.norm(self.y[2:6])
        self.t = t + h
        return self.y

    def run(self, t_end: float, jumps: Sequence[Jump] = ()) -> Trajectory:
        """Step to t_end (the last step shortened to land on it), applying jumps on the way."""
        pending = sorted((j for j in jumps if j.t >= self.t), key=lambda j: j.t)
        ts, ys = [self.t], [self.y.copy()]
        while not reached(self.t, t_end):
            h_full = self.h
            target = min(t_end, pending[0].t if pending else np.inf)
            if self.t + self.h > target:
                self.h = target - self.t
            self.step()
            self.h = h_full
            while pending and reached(self.t, pending[0].t):
                self.y = pending.pop(0).apply(self.y)
            ts.append(self.t)
            ys.append(self.y.copy())
        return Trajectory(np.array(ts), np.array(ys))
