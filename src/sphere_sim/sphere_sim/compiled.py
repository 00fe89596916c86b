"""Compiled integrators of the ball-and-rotor dynamics (numba, no Python in the inner loop).

The same equations as :mod:`sphere_sim.dynamics`, (2.6) in its corrected form and (2.7) of
Borisov, Kilin, Mamaev (2012), written a second time as scalar code that numba compiles to
machine code, so that a whole run is one call:

- :func:`integrate_compiled`: adaptive Dormand-Prince 5(4) (explicit, FSAL, local
  extrapolation, error norm of Hairer-Norsett-Wanner), stepping exactly onto every output time
  and every knot of the input (the input is a polynomial between knots, so each step sees a
  smooth right-hand side); pushes and other jumps split the run as in
  :func:`sphere_sim.integrators.integrate_adaptive`.
- :func:`fixed_step_compiled`: classic RK4 with a constant step (real-time and benchmarks).

Inputs supported: prescribed rotor speeds from a :class:`~sphere_sim.inputs.HermiteSpeeds`
(the cubic Hermite interpolant is evaluated in the kernel) and motor voltages from a
:class:`~sphere_sim.inputs.SplineVoltages` (its piecewise cubic coefficients). Other inputs
(callables, servo setpoints) use the scipy path. The tests check this module against the
numpy/scipy implementation and against the paper's closed forms.

State layout as in :mod:`sphere_sim.dynamics` (15 entries). The quaternion enters the right-hand
side normalised; outputs are normalised.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import SimulationError
from sphere_sim.inputs import HermiteSpeeds, SplineVoltages
from sphere_sim.integrators import check_request, integrate_segments, Jump, Model
from sphere_sim.integrators import Trajectory

Vec = NDArray[np.float64]

MODE_SPEED = 0
MODE_VOLTAGE = 1

# Parameter vector layout (see _pack): I (diag, 3), D, R, N (rows, 9), i, c_u, c_v + b,
# c_roll, c_spin.
_P_SIZE = 19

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


def _pack(model: Model) -> Vec:
    r = model.robot
    f = model.floor
    p = np.empty(_P_SIZE)
    p[0:3] = r.inertia
    p[3] = r.D
    p[4] = r.radius
    p[5:14] = np.asarray(r.N, dtype=float).ravel()
    p[14] = r.rotor_inertia
    p[15] = r.c_u
    p[16] = r.c_v + f.bearing_friction
    p[17] = f.rolling_resistance
    p[18] = f.spin_resistance
    return p


@njit(cache=True)
def _solve_sym3(a, b, out):
    """out = a^-1 b for a symmetric 3x3 matrix (adjugate; A(gamma) is well conditioned)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det
    out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det
    out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det


@njit(cache=True)
def _input(t, mode, tk, va, vb, w, dw):
    """Rotor speeds and derivatives (speed mode) or voltages in w (voltage mode) at time t."""
    n = tk.shape[0]
    # times within round-off of an end knot are the knot itself (a fixed step that lands on
    # the end must see the spline there, not the hold after it)
    eps = 1e-12 * max(1.0, abs(tk[n - 1]))
    if mode == MODE_SPEED:
        if t > tk[n - 1] + eps:
            for j in range(3):
                w[j] = va[n - 1, j]
                dw[j] = 0.0
            return
        if t < tk[0] - eps:
            for j in range(3):
                w[j] = va[0, j]
                dw[j] = 0.0
            return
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
        h10 = s3 - 2 * s2 + s
        h01 = -2 * s3 + 3 * s2
        h11 = s3 - s2
        g00 = (6 * s2 - 6 * s) / h
        g10 = 3 * s2 - 4 * s + 1
        g11 = 3 * s2 - 2 * s
        for j in range(3):
            p0 = va[k, j]
            p1 = va[k + 1, j]
            m0 = vb[k, j]
            m1 = vb[k + 1, j]
            w[j] = h00 * p0 + h10 * h * m0 + h01 * p1 + h11 * h * m1
            dw[j] = g00 * (p0 - p1) + g10 * m0 + g11 * m1
        return
    # voltage: piecewise cubic, vb holds coefficients (4 * (n - 1), 3), row 4 k + m for power 3-m
    if t > tk[n - 1] + eps:
        for j in range(3):
            w[j] = va[n - 1, j]
        return
    k = np.searchsorted(tk, t, side='right') - 1
    if k > n - 2:
        k = n - 2
    if k < 0:
        k = 0
    x = t - tk[k]
    for j in range(3):
        w[j] = ((vb[4 * k, j] * x + vb[4 * k + 1, j]) * x + vb[4 * k + 2, j]) * x \
            + vb[4 * k + 3, j]


@njit(cache=True)
def _rhs(t, y, p, mode, tk, va, vb, out):
    """dy/dt of the 15-entry state: (2.6) (or its voltage form) and (2.7)."""
    qw, qx, qy, qz = y[2], y[3], y[4], y[5]
    qn = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w0, x0, y0, z0 = qw / qn, qx / qn, qy / qn, qz / qn
    # rows of Rq (body -> fixed): alpha, beta, gamma
    r00 = 1 - 2 * (y0 * y0 + z0 * z0)
    r01 = 2 * (x0 * y0 - w0 * z0)
    r02 = 2 * (x0 * z0 + w0 * y0)
    r10 = 2 * (x0 * y0 + w0 * z0)
    r11 = 1 - 2 * (x0 * x0 + z0 * z0)
    r12 = 2 * (y0 * z0 - w0 * x0)
    g0 = 2 * (x0 * z0 - w0 * y0)
    g1 = 2 * (y0 * z0 + w0 * x0)
    g2 = 1 - 2 * (x0 * x0 + y0 * y0)
    o0, o1, o2 = y[6], y[7], y[8]
    i1, i2, i3, d, rad, ri = p[0], p[1], p[2], p[3], p[4], p[14]
    wr = np.empty(3)
    dwr = np.empty(3)
    _input(t, mode, tk, va, vb, wr, dwr)
    if mode == MODE_VOLTAGE:
        for j in range(3):
            dwr[j] = p[15] * wr[j] - p[16] * y[12 + j]   # motor torque c_u u - (c_v + b) w
            wr[j] = y[12 + j]
    # K = i N^T w (N rows are the axes); torque term N^T tau for the voltage form
    k0 = ri * (p[5] * wr[0] + p[8] * wr[1] + p[11] * wr[2])
    k1 = ri * (p[6] * wr[0] + p[9] * wr[1] + p[12] * wr[2])
    k2 = ri * (p[7] * wr[0] + p[10] * wr[1] + p[13] * wr[2])
    scale = ri if mode == MODE_SPEED else 1.0
    dk0 = scale * (p[5] * dwr[0] + p[8] * dwr[1] + p[11] * dwr[2])
    dk1 = scale * (p[6] * dwr[0] + p[9] * dwr[1] + p[12] * dwr[2])
    dk2 = scale * (p[7] * dwr[0] + p[10] * dwr[1] + p[13] * dwr[2])
    m0 = i1 * o0 + k0
    m1 = i2 * o1 + k1
    m2 = i3 * o2 + k2
    spin = o0 * g0 + o1 * g1 + o2 * g2
    c_roll, c_spin = p[17], p[18]
    b = np.empty(3)
    b[0] = m1 * o2 - m2 * o1 - dk0 - c_roll * (o0 - spin * g0) - c_spin * spin * g0
    b[1] = m2 * o0 - m0 * o2 - dk1 - c_roll * (o1 - spin * g1) - c_spin * spin * g1
    b[2] = m0 * o1 - m1 * o0 - dk2 - c_roll * (o2 - spin * g2) - c_spin * spin * g2
    a = np.empty((3, 3))
    a[0, 0] = i1 + d * (1 - g0 * g0)
    a[1, 1] = i2 + d * (1 - g1 * g1)
    a[2, 2] = i3 + d * (1 - g2 * g2)
    a[0, 1] = a[1, 0] = -d * g0 * g1
    a[0, 2] = a[2, 0] = -d * g0 * g2
    a[1, 2] = a[2, 1] = -d * g1 * g2
    if mode == MODE_VOLTAGE:   # A - i N^T N
        for r in range(3):
            for c in range(3):
                a[r, c] -= ri * (p[5 + r] * p[5 + c] + p[8 + r] * p[8 + c]
                                 + p[11 + r] * p[11 + c])
    dom = np.empty(3)
    _solve_sym3(a, b, dom)
    # (2.7): contact point and quaternion
    of0 = r00 * o0 + r01 * o1 + r02 * o2
    of1 = r10 * o0 + r11 * o1 + r12 * o2
    out[0] = rad * of1
    out[1] = -rad * of0
    out[2] = 0.5 * (-qx * o0 - qy * o1 - qz * o2)
    out[3] = 0.5 * (qw * o0 + qy * o2 - qz * o1)
    out[4] = 0.5 * (qw * o1 + qz * o0 - qx * o2)
    out[5] = 0.5 * (qw * o2 + qx * o1 - qy * o0)
    out[6] = dom[0]
    out[7] = dom[1]
    out[8] = dom[2]
    for j in range(3):
        out[9 + j] = wr[j]
    if mode == MODE_SPEED:
        for j in range(3):
            out[12 + j] = dwr[j]
    else:
        for j in range(3):
            out[12 + j] = dwr[j] / ri - (p[5 + 3 * j] * dom[0] + p[6 + 3 * j] * dom[1]
                                         + p[7 + 3 * j] * dom[2])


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
    """The input as arrays for the kernel."""
    if model.mode == 'speed' and isinstance(model.speeds, HermiteSpeeds):
        s = model.speeds
        return MODE_SPEED, s.knots, s.values, s.slopes
    if model.mode == 'voltage' and isinstance(model.voltages, SplineVoltages):
        v = model.voltages
        coeffs = np.ascontiguousarray(v.coefficients.transpose(1, 0, 2).reshape(-1, 3))
        return MODE_VOLTAGE, v.knots, v.values, coeffs
    raise SimulationError('the compiled integrator takes HermiteSpeeds (speed input) or '
                          'SplineVoltages (voltage input); use integrate_adaptive otherwise')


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
    p = _pack(model)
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
    """The state after ``n_steps`` RK4 steps of size h from y0 at t0."""
    if not h > 0 or n_steps < 0:
        raise SimulationError('need a positive step and a non-negative number of steps')
    mode, tk, va, vb = _tables(model)
    return _rk4(np.asarray(y0, dtype=float), float(t0), float(h), int(n_steps), _pack(model),
                mode, tk, va, vb)
