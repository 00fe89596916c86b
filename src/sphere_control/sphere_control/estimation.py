"""What the config gets wrong, estimated from what the robot reports (pure).

Rotor response. Each rotor is taken to follow its speed setpoint through a transport delay d
and a first-order lag tau (a speed servo behind a bus):

    d omega_k / dt = (u_k(t - d) - omega_k) / tau,

u_k the setpoint the planner sent at its own send times (held between commands), omega_k the
speed joint_states reports at its stamp (the sample time, not the arrival: a late message is
paired by its stamp). Over a window the estimate minimises the one-step prediction error: from
each measured speed the exact response to the delayed, piecewise-constant setpoints gives the
next one,

    omega(t_{k+1}) = e^{-T_k/tau} omega(t_k) + sum_i u_i (e^{-R_i/tau} - e^{-(R_i + D_i)/tau}),

over the pieces i of the interval T_k = t_{k+1} - t_k on which the delayed setpoint is u_i (D_i
long, ending R_i before t_{k+1}). A grid over (d, tau) finds the basin, Gauss-Newton
(``scipy.optimize.least_squares``) the minimum, and its Jacobian the standard deviations
(sigma^2 (J^T J)^-1 with sigma^2 the residual variance). An ideal rotor (tau -> 0) is the lower
bound of tau, :data:`TAU_FLOOR`. Where the residual is flat in a parameter (an ideal rotor
sampled on the command grid tells its delay only to within a command period) its standard
deviation is the half-width of the grid's values that fit as well, not the curvature's.

Identifiable only when the setpoints move: a window whose setpoints change by less than
:data:`MIN_EXCITATION` times the measurement noise gives no estimate (the reason says so).

Ball inertia, momentum and floor. With the centre of mass at the centre, the momentum about
the contact point M = Rq (A(gamma) Omega + K) (2.6) is constant in fixed axes while nothing
but the floor's reaction acts. Rolling and spin resistance (the torques -c_roll (Omega -
Omega_gamma gamma) - c_spin Omega_gamma gamma of docs/model.md) make it change by
dM/dt = -c_roll (w_x, w_y, 0) - c_spin (0, 0, w_z), w = Rq Omega in fixed axes, so that
M(t) = M_0 - c_roll Phi_h(t) - c_spin Phi_v(t) with Phi the integral of those components of w
from the window's middle (trapezoids over the samples). Each odometry sample (orientation Rq,
Omega in body axes), paired by stamp with the rotor speeds (K = i N^T omega), is then one
linear equation in the principal inertia I, D = m R^2, M_0, c_roll and c_spin:

    diag(Omega) I + D (Omega - gamma (gamma . Omega)) - Rq^T (M_0 - c_roll Phi_h - c_spin Phi_v)
        = -K,

three rows per sample. Linear least squares (the columns scaled) solves them; the standard
deviations are sigma^2 (J^T J)^-1, sigma^2 the residual variance. K carries the config's
rotor axes and rotor inertia: where those are off, so is the estimate (it is of the ball as
the config's rotors see it). A push inside the window
breaks the constant M: its residual then inflates the standard deviations, and the user of
the estimate refuses it. Identifiable only when Omega ranges over :data:`BALL_MIN_EXCITATION`
on some axis and the ball turns enough for gamma to move: otherwise the standard deviations
say how little the window tells.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from numba import njit
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from sphere_common.robot import RobotParams
from sphere_common.rotations import quat_to_matrix
from sphere_control.numerics import TINY

Vec = NDArray[np.float64]

#: The searched time constants [s], TAU_FLOOR (an ideal rotor at any command rate) to TAU_MAX,
#: and delays, 0 to DELAY_MAX in steps of DELAY_STEP; the setpoint movement needed, in units
#: of the residual noise (see the module docstring).
TAU_FLOOR, TAU_MAX = 1e-4, 0.3
DELAY_MAX, DELAY_STEP = 0.1, 0.002
MIN_EXCITATION = 20.0
#: The ball's angular velocity must range over this much [rad/s] (largest less smallest, on
#: some body axis) in a window for its inertia to be estimated; and at least this many samples.
BALL_MIN_EXCITATION = 1.0
BALL_MIN_SAMPLES = 50


@dataclass(frozen=True)
class RotorResponse:
    """An estimate of the rotors' lag and delay with its standard deviations.

    :param time_constant: tau [s]; :param delay: d [s]; their standard deviations [s];
    :param residual: rms one-step prediction error [rad/s]; :param samples: measurements used.
    """

    time_constant: float
    delay: float
    time_constant_sigma: float
    delay_sigma: float
    residual: float
    samples: int

    def differs_from(self, time_constant: float, delay: float, tolerance: float) -> bool:
        """Say whether stated values lie outside this estimate by more than ``tolerance`` [s].

        Beyond three standard deviations and ``tolerance`` in either parameter.
        """
        return any(abs(est - stated) > max(tolerance, 3.0 * sigma) for est, stated, sigma in (
            (self.time_constant, time_constant, self.time_constant_sigma),
            (self.delay, delay, self.delay_sigma)))


class NotIdentifiable(ValueError):
    """The window cannot tell the rotor response (too few samples, no excitation)."""


def _pieces(cmd_t: Vec, cmd_u: Vec, t: Vec, delay: float):
    """Split each measurement interval at the delayed setpoint changes.

    Returns (interval index, piece duration D, time R from the piece's end to the interval's
    end, setpoint (n, 3)) of every piece, for intervals t[k] .. t[k+1].
    """
    switch = cmd_t + delay
    inner = switch[(switch > t[0]) & (switch < t[-1])]
    edges = np.union1d(t, inner)
    start, end = edges[:-1], edges[1:]
    k = np.searchsorted(t, start, side='right') - 1
    # the setpoint in force on the piece: the last one switched in at or before its start
    j = np.searchsorted(switch, start + 1e-12, side='right') - 1
    u = np.where(j[:, None] >= 0, cmd_u[np.clip(j, 0, None)], np.nan)
    return k, end - start, t[k + 1] - end, u


def _predict(pieces, w: Vec, t: Vec, tau: float) -> Vec:
    k, dur, rest, u = pieces
    tau = max(tau, TAU_FLOOR)
    gain = np.exp(-rest / tau) - np.exp(-(rest + dur) / tau)
    # (the pieces' sum per interval; bincount adds in order, as np.add.at, at a fraction of
    # its cost)
    weighted = gain[:, None] * u
    drive = np.column_stack([np.bincount(k, weights=weighted[:, c], minlength=len(t) - 1)
                             for c in range(w.shape[1])])
    return np.exp(-np.diff(t) / tau)[:, None] * w[:-1] + drive


@njit(cache=True, nogil=True)
def _rss_grid(cmd_t: Vec, cmd_u: Vec, t: Vec, w: Vec, delays: Vec, taus: Vec) -> Vec:
    """Return the residual sum of squares of :func:`_predict` for every (delay, tau) (compiled).

    For each delay the intervals are split at the delayed setpoint changes as :func:`_pieces`
    splits them (a change strictly inside an interval starts a piece; a piece's setpoint is
    the last one switched in at or before its start, NaN before the first); for each time
    constant the pieces are then walked from an interval's end backwards, with

        e^{-R_i/tau} - e^{-(R_i + D_i)/tau} = -E_i expm1(-D_i/tau),  E_i = e^{-R_i/tau},

    E_i the product of the later pieces' e^{-D/tau}, and e^{-T_k/tau} the product over all the
    interval's pieces. The interval's own expm1(-T_k/tau) does not depend on the delay: it is
    computed once per time constant, and the first piece's factor is e^{-T_k/tau} over the
    later pieces' product: one exponential per setpoint change inside an interval, per delay
    and time constant.
    """
    n, m, nc = t.size - 1, w.shape[1], cmd_t.size
    out = np.empty((delays.size, taus.size))
    # per time constant: expm1(-T_k/tau) of every interval (delay-independent)
    whole = np.empty((taus.size, n))
    for j in range(taus.size):
        tau = max(taus[j], TAU_FLOOR)
        for i in range(n):
            whole[j, i] = math.expm1(-(t[i + 1] - t[i]) / tau)
    first = np.empty(n + 1, np.int64)       # each interval's first piece
    dur = np.empty(n + nc + 1)
    setpoint = np.empty(n + nc + 1, np.int64)
    drive = np.empty(m)
    for a in range(delays.size):
        d = delays[a]
        count, b, s = 0, 0, 0
        for i in range(n):
            first[i] = count
            lo, hi = t[i], t[i + 1]
            while b < nc and cmd_t[b] + d <= lo:
                b += 1
            start = lo
            while True:
                inner = b < nc and cmd_t[b] + d < hi
                end = cmd_t[b] + d if inner else hi
                while s < nc and cmd_t[s] + d <= start + 1e-12:
                    s += 1
                dur[count], setpoint[count] = end - start, s - 1
                count += 1
                if not inner:
                    break
                b += 1
                start = end
        first[n] = count
        for j in range(taus.size):
            tau = max(taus[j], TAU_FLOOR)
            total = 0.0
            for i in range(n):
                drive[:] = 0.0
                decay = 1.0
                p0 = first[i]
                for p in range(first[i + 1] - 1, p0 - 1, -1):
                    if p0 + 1 == first[i + 1]:
                        em = whole[j, i]        # one piece: the whole interval
                    elif p > p0 or decay < TINY:
                        em = math.expm1(-dur[p] / tau)
                    else:                       # the first piece: what the others leave
                        em = (1.0 + whole[j, i]) / decay - 1.0
                    k = setpoint[p]
                    for c in range(m):
                        drive[c] += -decay * em * cmd_u[k, c] if k >= 0 else math.nan
                    decay *= 1.0 + em
                for c in range(m):
                    r = decay * w[i, c] + drive[c] - w[i + 1, c]
                    total += r * r
            out[a, j] = total
    return out


def estimate_rotor_response(cmd_t: Vec, cmd_u: Vec, meas_t: Vec, meas_w: Vec) -> RotorResponse:
    """Estimate (tau, d) from setpoints sent at ``cmd_t`` and speeds measured at ``meas_t``.

    :param cmd_t: send times of the setpoints (n,), increasing [s].
    :param cmd_u: the setpoints (n, 3) [rad/s].
    :param meas_t: stamps of the measured speeds (m,), increasing [s].
    :param meas_w: measured rotor speeds (m, 3) [rad/s].
    :raises NotIdentifiable: too few samples, or setpoints that hardly move.
    """
    cmd_t, cmd_u = np.asarray(cmd_t, float), np.asarray(cmd_u, float).reshape(len(cmd_t), -1)
    t, w = np.asarray(meas_t, float), np.asarray(meas_w, float).reshape(len(meas_t), -1)
    # measurements before the first setpoint (plus the largest delay) are not explained
    keep = t >= cmd_t[0] + DELAY_MAX if len(cmd_t) else np.zeros(len(t), bool)
    t, w = t[keep], w[keep]
    if len(t) < 10:
        raise NotIdentifiable(f'{len(t)} rotor-speed samples after the first command '
                              f'(10 needed)')

    def residuals(tau: float, delay: float) -> Vec:
        pieces = _pieces(cmd_t, cmd_u, t, delay)
        return (_predict(pieces, w, t, tau) - w[1:]).ravel()

    delays = np.arange(0.0, DELAY_MAX + 1e-12, DELAY_STEP)
    taus = np.concatenate([[TAU_FLOOR], np.geomspace(0.002, TAU_MAX, 30)])
    rss = _rss_grid(np.ascontiguousarray(cmd_t), np.ascontiguousarray(cmd_u),
                    np.ascontiguousarray(t), np.ascontiguousarray(w), delays, taus)
    i, j = np.unravel_index(np.argmin(rss), rss.shape)
    best = (rss[i, j], taus[j], delays[i])
    fit = least_squares(lambda p: residuals(p[0], p[1]), x0=[best[1], best[2]],
                        bounds=([TAU_FLOOR, 0.0], [TAU_MAX, DELAY_MAX]), diff_step=1e-3,
                        x_scale=[0.01, 0.01])
    tau, delay = (float(v) for v in fit.x)
    r = fit.fun
    dof = max(1, r.size - 2)
    noise = math.sqrt(float(r @ r) / dof)
    moved = float(np.abs(np.diff(cmd_u[cmd_t <= t[-1]], axis=0)).sum(axis=0).max()) \
        if np.count_nonzero(cmd_t <= t[-1]) > 1 else 0.0
    if moved < MIN_EXCITATION * max(noise, 1e-9):
        raise NotIdentifiable(f'the setpoints moved {moved:.3g} rad/s against a noise of '
                              f'{noise:.3g} rad/s: no excitation')
    jac = fit.jac
    try:
        cov = noise ** 2 * np.linalg.inv(jac.T @ jac)
        sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sig = np.array([math.inf, math.inf])
    # where the residual is flat (an ideal rotor sampled on the command grid cannot tell a
    # delay within one command period) the curvature says nothing: the profile of the grid
    # does: half the width of the grid values whose fit is within a chi-square change of 4
    # of the minimum (the grid's best at least), plus half a grid step
    within = rss <= max(float(r @ r) * (1.0 + 4.0 / dof), float(rss.min()))
    d_in, t_in = delays[within.any(axis=1)], taus[within.any(axis=0)]
    profile = ((d_in.max() - d_in.min() + DELAY_STEP) / 2,
               max(TAU_FLOOR, (t_in.max() - t_in.min()) / 2))
    sig = [min(float(a), b) if math.isfinite(a) else b for a, b in zip(sig, profile[::-1])]
    return RotorResponse(tau, delay, sig[0], sig[1], noise, int(len(t)))


@dataclass(frozen=True)
class BallInertia:
    """An estimate of the ball's inertia and momentum about the contact point, with sigmas.

    :param inertia: principal central inertia I_1..I_3 [kg m^2]; :param d: D = m R^2 [kg m^2];
    :param momentum: M in fixed axes at the window's middle [kg m^2/s]; :param floor: the
    rolling and spin resistance (c_roll, c_spin) [N m s]; each with its standard deviation
    (``*_sigma``); :param residual: rms equation error [kg m^2/s]; :param samples: odometry
    samples used.
    """

    inertia: Vec
    d: float
    momentum: Vec
    floor: Vec
    inertia_sigma: Vec
    d_sigma: float
    momentum_sigma: Vec
    floor_sigma: Vec
    residual: float
    samples: int

    def precise(self, share: float) -> bool:
        """Say whether every inertia and D are known to within ``share`` of their values."""
        return bool(np.all(self.inertia_sigma <= share * np.abs(self.inertia))
                    and self.d_sigma <= share * abs(self.d))

    def differs_from(self, robot: RobotParams, tolerance: float) -> bool:
        """Say whether ``robot``'s inertia or D lie outside this estimate by more than the share.

        ``tolerance`` is a share of the stated value; beyond three standard deviations too.
        """
        pairs = list(zip(self.inertia, robot.inertia, self.inertia_sigma)) + [
            (self.d, robot.D, self.d_sigma)]
        return any(abs(est - stated) > max(tolerance * abs(stated), 3.0 * sigma)
                   for est, stated, sigma in pairs)


def estimate_ball_inertia(t: Vec, quat: Vec, omega: Vec, rotor_speeds: Vec,
                          robot: RobotParams) -> BallInertia:
    """Estimate I, D and M from odometry samples paired with rotor speeds (module docstring).

    :param t: stamps (n,) [s]; :param quat: orientations (n, 4) (w, x, y, z); :param omega:
        body angular velocities (n, 3) [rad/s]; :param rotor_speeds: (n, 3) [rad/s] at the
        same stamps; :param robot: the config (rotor axes, rotor inertia).
    :raises NotIdentifiable: too few samples, or Omega hardly varies.
    """
    t = np.asarray(t, dtype=float)
    om = np.asarray(omega, dtype=float)
    n = len(t)
    if n < BALL_MIN_SAMPLES:
        raise NotIdentifiable(f'{n} odometry samples, at least {BALL_MIN_SAMPLES} needed')
    ranged = float(np.ptp(om, axis=0).max())
    if ranged < BALL_MIN_EXCITATION:
        raise NotIdentifiable(f'the angular velocity ranged over {ranged:.3g} rad/s, at '
                              f'least {BALL_MIN_EXCITATION:g} needed')
    rq = quat_to_matrix(np.asarray(quat, dtype=float))
    gamma = rq[:, 2, :]
    perp = om - gamma * np.einsum('ij,ij->i', gamma, om)[:, None]
    w = np.einsum('nij,nj->ni', rq, om)                    # Omega in fixed axes
    phi = np.concatenate([np.zeros((1, 3)), np.cumsum(
        0.5 * (w[1:] + w[:-1]) * np.diff(t)[:, None], axis=0)])
    phi -= phi[n // 2]                                      # from the window's middle
    rt = np.transpose(rq, (0, 2, 1))
    horizontal = phi * np.array([1.0, 1.0, 0.0])
    vertical = phi * np.array([0.0, 0.0, 1.0])
    rows = np.zeros((n, 3, 9))
    axis = np.arange(3)
    rows[:, axis, axis] = om
    rows[:, :, 3] = perp
    rows[:, :, 4:7] = -rt
    rows[:, :, 7] = np.einsum('nij,nj->ni', rt, horizontal)
    rows[:, :, 8] = np.einsum('nij,nj->ni', rt, vertical)
    a = rows.reshape(3 * n, 9)
    b = -robot.momentum(np.asarray(rotor_speeds, dtype=float)).reshape(3 * n)
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    a_s = a / scale
    sol, *_ = np.linalg.lstsq(a_s, b, rcond=None)
    theta = sol / scale
    res = b - a @ theta
    var = float(res @ res) / max(1, 3 * n - 9)
    try:
        cov = var * np.linalg.inv(a_s.T @ a_s) / np.outer(scale, scale)
        sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sig = np.full(9, np.inf)
    return BallInertia(theta[0:3].copy(), float(theta[3]), theta[4:7].copy(),
                       theta[7:9].copy(), sig[0:3].copy(), float(sig[3]), sig[4:7].copy(),
                       sig[7:9].copy(), math.sqrt(var), n)
