"""Compiled integrators of the ball-and-rotor dynamics (numba, no Python in the inner loop).

They integrate :func:`sphere_sim.dynamics.rhs_kernel`, the one statement of (2.6) in its
corrected form and (2.7), with the input evaluated in the kernel too, so that a whole run is
one call:

- :func:`integrate_compiled`: adaptive Dormand-Prince 5(4) (explicit, FSAL, local
  extrapolation, error norm of Hairer-Norsett-Wanner), stepping exactly onto every output time
  and every knot of the input (the input is a polynomial between knots, so each step sees a
  smooth right-hand side); pushes and other jumps split the run as in
  :func:`sphere_sim.integrators.integrate_adaptive`.
- :func:`fixed_step_compiled`: classic RK4 with a constant step (real-time and benchmarks).

Inputs supported: prescribed rotor speeds or servo setpoints from a
:class:`~sphere_sim.inputs.HermiteSpeeds` (the cubic Hermite interpolant is evaluated in the
kernel) and motor voltages from a :class:`~sphere_sim.inputs.SplineVoltages` (its piecewise
cubic coefficients). Other inputs (callables) use the scipy path. The tests check these
integrators against scipy's and against the paper's closed forms.

State layout as in :mod:`sphere_sim.dynamics` (15 entries). The quaternion enters the right-hand
side normalised; outputs are normalised.
"""

from __future__ import annotations

from typing import Sequence

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import SimulationError
from sphere_sim.dynamics import MODE_SERVO, MODE_SPEED, MODE_VOLTAGE, rhs_core
from sphere_sim.inputs import HermiteSpeeds, KNOT_ROUNDOFF, SplineVoltages
from sphere_sim.integrators import check_request, integrate_segments, Jump, Model
from sphere_sim.integrators import Trajectory

Vec = NDArray[np.float64]

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Norsett, Wanner, Table 5.2).
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.zeros((7, 7))
_A[1, 0] = 1 / 5
_A[2, :2] = (3 / 40, 9 / 40)
_A[3, :3] = (44 / 45, -56 / 15, 32 / 9)
_A[4, :4] = (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729)
_A[5, :5] = (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656)
_A[6, :6] = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
# error weights: fifth-order weights (= last row of A) minus the embedded fourth-order ones
_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@njit(cache=True, inline='always')
def _input(t, mode, tk, va, vb):
    """Return the input at time t as six scalars.

    Rotor speeds and derivatives (speed mode), setpoints (servo) or voltages (voltage mode; the
    last three are zero).
    """
    n = tk.shape[0]
    # times within round-off of an end knot are the knot itself (a fixed step that lands on
    # the end must see the spline there, not the hold after it)
    eps = KNOT_ROUNDOFF * max(1.0, abs(tk[n - 1]))
    if mode != MODE_VOLTAGE:
        if t > tk[n - 1] + eps:
            return va[n - 1, 0], va[n - 1, 1], va[n - 1, 2], 0.0, 0.0, 0.0
        if t < tk[0] - eps:
            return va[0, 0], va[0, 1], va[0, 2], 0.0, 0.0, 0.0
        k = np.searchsorted(tk, t, side='right') - 1
        if k > n - 2:
            k = n - 2
        if k < 0:
            k = 0
        h = tk[k + 1] - tk[k]
        s = (t - tk[k]) / h
        s2 = s * s
        s3 = s2 * s
        h00 = 2 * s3 - 3 * s2 + 1
        h10 = (s3 - 2 * s2 + s) * h
        h01 = -2 * s3 + 3 * s2
        h11 = (s3 - s2) * h
        g00 = (6 * s2 - 6 * s) / h
        g10 = 3 * s2 - 4 * s + 1
        g11 = 3 * s2 - 2 * s
        w0 = h00 * va[k, 0] + h10 * vb[k, 0] + h01 * va[k + 1, 0] + h11 * vb[k + 1, 0]
        w1 = h00 * va[k, 1] + h10 * vb[k, 1] + h01 * va[k + 1, 1] + h11 * vb[k + 1, 1]
        w2 = h00 * va[k, 2] + h10 * vb[k, 2] + h01 * va[k + 1, 2] + h11 * vb[k + 1, 2]
        d0 = g00 * (va[k, 0] - va[k + 1, 0]) + g10 * vb[k, 0] + g11 * vb[k + 1, 0]
        d1 = g00 * (va[k, 1] - va[k + 1, 1]) + g10 * vb[k, 1] + g11 * vb[k + 1, 1]
        d2 = g00 * (va[k, 2] - va[k + 1, 2]) + g10 * vb[k, 2] + g11 * vb[k + 1, 2]
        return w0, w1, w2, d0, d1, d2
    # voltage: piecewise cubic, vb holds coefficients (4 * (n - 1), 3), row 4 k + m for power 3-m
    if t > tk[n - 1] + eps:
        return va[n - 1, 0], va[n - 1, 1], va[n - 1, 2], 0.0, 0.0, 0.0
    k = np.searchsorted(tk, t, side='right') - 1
    if k > n - 2:
        k = n - 2
    if k < 0:
        k = 0
    x = t - tk[k]
    u0 = ((vb[4 * k, 0] * x + vb[4 * k + 1, 0]) * x + vb[4 * k + 2, 0]) * x + vb[4 * k + 3, 0]
    u1 = ((vb[4 * k, 1] * x + vb[4 * k + 1, 1]) * x + vb[4 * k + 2, 1]) * x + vb[4 * k + 3, 1]
    u2 = ((vb[4 * k, 2] * x + vb[4 * k + 1, 2]) * x + vb[4 * k + 2, 2]) * x + vb[4 * k + 3, 2]
    return u0, u1, u2, 0.0, 0.0, 0.0


@njit(cache=True, inline='always')
def _rhs(t, y, p, mode, tk, va, vb, out):
    """dy/dt at time t: the input from its tables, then the dynamics' kernel."""
    u0, u1, u2, v0, v1, v2 = _input(t, mode, tk, va, vb)
    rhs_core(y, p, mode, u0, u1, u2, v0, v1, v2, out)


@njit(cache=True)
def _dp5(y0, t_out, rtol, atol, h_max, p, mode, tk, va, vb, out):
    """Dormand-Prince 5(4) from y0 at t_out[0]; states at every t_out into out.

    Returns (number of right-hand-side evaluations, status): status 0 success, 1 step size
    underflow, 2 non-finite state.
    """
    ns = y0.shape[0]
    ks = np.zeros((7, ns))
    y = y0.copy()
    ynew = np.empty(ns)
    ytmp = np.empty(ns)
    t = t_out[0]
    for j in range(ns):
        out[0, j] = y[j]
    _rhs(t, y, p, mode, tk, va, vb, ks[0])
    nfev = 1
    span = t_out[t_out.shape[0] - 1] - t
    h = min(h_max, 1e-3 * max(span, 1e-9))
    err_old = 1e-4
    for idx in range(1, t_out.shape[0]):
        target = t_out[idx]
        while t < target:
            if target - t <= 1e-14 * max(abs(t), 1.0):
                t = target          # coincident times (an output on a knot, to round-off)
                break
            last = t + 1.01 * h >= target
            h_try = target - t if last else h
            if h_try <= 1e-14 * max(abs(t), 1.0):
                return nfev, 1
            for s in range(1, 7):
                for j in range(ns):
                    acc = 0.0
                    for m in range(s):
                        acc += _A[s, m] * ks[m, j]
                    ytmp[j] = y[j] + h_try * acc
                _rhs(t + _C[s] * h_try, ytmp, p, mode, tk, va, vb, ks[s])
            nfev += 6
            for j in range(ns):
                ynew[j] = ytmp[j]   # stage 7 is evaluated at the fifth-order solution (FSAL)
            err = 0.0
            count = 0
            for j in range(ns):
                if j >= 9 and j < 12:
                    continue        # rotor angles: bookkeeping, not part of the dynamics
                e = 0.0
                for m in range(7):
                    e += _E[m] * ks[m, j]
                sc = atol + rtol * max(abs(y[j]), abs(ynew[j]))
                err += (h_try * e / sc) ** 2
                count += 1
            err = np.sqrt(err / count)
            if not np.isfinite(err):
                return nfev, 2
            if err <= 1.0:
                t = target if last else t + h_try
                for j in range(ns):
                    y[j] = ynew[j]
                    ks[0, j] = ks[6, j]
                # PI step-size control (Gustafsson), as in Hairer's DOPRI5
                fac = 0.9 * err ** (-0.7 / 5) * err_old ** (0.4 / 5) if err > 0 else 10.0
                fac = min(10.0, max(0.2, fac))
                err_old = max(err, 1e-4)
                if not last:
                    h = min(h_max, h_try * fac)
            else:
                h = h_try * max(0.2, 0.9 * err ** (-0.2))
        for j in range(ns):
            out[idx, j] = y[j]
    return nfev, 0


@njit(cache=True)
def _rk4(y0, t0, h, n_steps, p, mode, tk, va, vb):
    """n_steps classic RK4 steps of size h; returns the final state (quaternion normalised)."""
    ns = y0.shape[0]
    y = y0.copy()
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    tmp = np.empty(ns)
    t = t0
    for step in range(n_steps):
        _rhs(t, y, p, mode, tk, va, vb, k1)
        for j in range(ns):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        _rhs(t + 0.5 * h, tmp, p, mode, tk, va, vb, k2)
        for j in range(ns):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        _rhs(t + 0.5 * h, tmp, p, mode, tk, va, vb, k3)
        for j in range(ns):
            tmp[j] = y[j] + h * k3[j]
        _rhs(t + h, tmp, p, mode, tk, va, vb, k4)
        for j in range(ns):
            y[j] += h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j])
        qn = np.sqrt(y[2] ** 2 + y[3] ** 2 + y[4] ** 2 + y[5] ** 2)
        for j in range(2, 6):
            y[j] /= qn
        t = t0 + (step + 1) * h
    return y


def _tables(model: Model) -> tuple[int, Vec, Vec, Vec]:
    """Return the input as arrays for the kernel."""
    if model.mode == 'speed' and isinstance(model.speeds, HermiteSpeeds):
        s = model.speeds
        return MODE_SPEED, s.knots, s.values, s.slopes
    if model.mode == 'servo' and isinstance(model.setpoints, HermiteSpeeds):
        s = model.setpoints
        return MODE_SERVO, s.knots, s.values, s.slopes
    if model.mode == 'voltage' and isinstance(model.voltages, SplineVoltages):
        v = model.voltages
        coeffs = np.ascontiguousarray(v.coefficients.transpose(1, 0, 2).reshape(-1, 3))
        return MODE_VOLTAGE, v.knots, v.values, coeffs
    raise SimulationError('the compiled integrator takes HermiteSpeeds (speed or servo input) '
                          'or SplineVoltages (voltage input); use integrate_adaptive otherwise')


def supports(model: Model) -> bool:
    """Whether :func:`integrate_compiled` can run this model."""
    try:
        _tables(model)
    except SimulationError:
        return False
    return True


def integrate_compiled(model: Model, y0: ArrayLike, t_eval: ArrayLike, rtol: float = 1e-10,
                       atol: float = 1e-12, jumps: Sequence[Jump] = (),
                       max_step: float = np.inf) -> Trajectory:
    """Adaptive Dormand-Prince 5(4) from y0 at t_eval[0], states at every t_eval.

    Same contract as :func:`sphere_sim.integrators.integrate_adaptive`.

    :raises SimulationError: on bad arguments, a step-size underflow or a non-finite state.
    """
    t_eval = check_request(t_eval, rtol, atol)
    if not max_step > 0:
        raise SimulationError('max_step must be positive')
    mode, tk, va, vb = _tables(model)
    p = model.params
    h_max = float(min(max_step, 1e300))

    def solve(y: Vec, start: float, stop: float, times: Vec) -> tuple[Vec, int]:
        # the input is a polynomial between knots: step onto them, so that every step sees a
        # smooth right-hand side (high order is kept; crossing kinks would cost accuracy)
        inner = tk[(tk > start) & (tk < stop)]
        grid = np.unique(np.concatenate([[start], times, inner]))
        states = np.empty((grid.size, y.size))
        count, status = _dp5(y, grid, float(rtol), float(atol), h_max, p, mode, tk, va, vb,
                             states)
        if status:
            what = 'step size underflow' if status == 1 else 'non-finite state'
            raise SimulationError(f'integration failed between t = {start:.6g} s and '
                                  f'{stop:.6g} s: {what}')
        return states[np.searchsorted(grid, times)], int(count)

    return integrate_segments(solve, y0, t_eval, jumps)


def fixed_step_compiled(model: Model, y0: ArrayLike, t0: float, h: float,
                        n_steps: int) -> Vec:
    """Return the state after ``n_steps`` RK4 steps of size h from y0 at t0."""
    if not h > 0 or n_steps < 0:
        raise SimulationError('need a positive step and a non-negative number of steps')
    mode, tk, va, vb = _tables(model)
    return _rk4(np.asarray(y0, dtype=float), float(t0), float(h), int(n_steps), model.params,
                mode, tk, va, vb)
