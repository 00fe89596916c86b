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
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

Vec = NDArray[np.float64]

#: The searched time constants [s], TAU_FLOOR (an ideal rotor at any command rate) to TAU_MAX,
#: and delays, 0 to DELAY_MAX in steps of DELAY_STEP; the setpoint movement needed, in units
#: of the residual noise (see the module docstring).
TAU_FLOOR, TAU_MAX = 1e-4, 0.3
DELAY_MAX, DELAY_STEP = 0.1, 0.002
MIN_EXCITATION = 20.0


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
    drive = np.zeros((len(t) - 1, w.shape[1]))
    np.add.at(drive, k, gain[:, None] * u)
    return np.exp(-np.diff(t) / tau)[:, None] * w[:-1] + drive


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
    # (the pieces depend on the delay only: split once per delay of the grid)
    rss = np.array([[float(np.sum((_predict(pieces, w, t, tau) - w[1:]) ** 2)) for tau in taus]
                    for pieces in (_pieces(cmd_t, cmd_u, t, d) for d in delays)])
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
