"""Time-optimal speed along a phase (time-optimal path parametrisation), with smooth voltages.

A phase moves a parameter p (tau for a roll, the heading angle for a spin) from 0 to P. Along
the phase every planned quantity is fixed by (p, p', p''), and the limited ones are simple in
them (M = 0 throughout, so K = -A(gamma) Omega is linear in p'):

- rotor speeds w = w_hat(p) p' (|w_k| <= the rotor speed limit);
- motor voltages u = a(p) p'' + b(p) p'^2 + c(p) p' (|u_k| <= the voltage limit): a and b from
  K' and Omega', c the back-EMF term (c_v / i) K of the exact or the paper's motor law
  (:func:`sphere_control.motor.voltage_terms`);
- ball speed v = v_hat(p) p' (optional limit).

With x = p'^2 and u = p'' (so dx/dp = 2 u) these are constraints on (x, u) at every p, linear
but for the back-EMF term c sqrt(x). :func:`solve` discretises p on a grid (x_{i+1} = x_i +
2 dp u_i, constraints at grid point i, the collocation scheme of TOPP-RA), computes the largest
x from which the phase can still stop at its end (backward pass; closed form per grid point:
a quadratic in sqrt(x) per motor) and then accelerates as hard as allowed under it (forward
pass). The result is the time-optimal p(t) on the grid: bang-bang in p'', so the voltages jump
at the switches and at both ends.

Continuous voltages (:func:`smooth_law`, :class:`TimedLaw`): p(t) is averaged over a window of
W = SMOOTH_FRACTION (0.5 %) of the duration, at least SMOOTH_MIN (10 ms), with the C1 quartic
kernel (1 - u^2)^2, computed exactly (the grid solution is piecewise quadratic, so the
convolution is a sum of kernel polynomials), so p'' is continuous (C2) and starts and ends
at 0: a voltage changes by at most about 2 U_max per W. The motion still starts at rest at
p = 0 and ends at rest at p = P exactly; it takes W longer.
The grid and the smoothing let a limit be exceeded here and there by a few per cent; those
places are derated and the law computed again (:func:`time_optimal`), and the planner finally
scales its time so that every limit holds between the samples too
(:func:`sphere_control.maneuver.phase_bound`, the same closed form as for the fixed shapes).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from numba import njit
import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter1d

from sphere_common.robot import RobotParams
from sphere_control.curves.plane import SubPath
from sphere_control.maneuver import BallPiece
from sphere_control.motor import voltage_terms
from sphere_control.numerics import smallest_positive_root, smallest_positive_roots, TINY

Vec = NDArray[np.float64]

#: Grid intervals of the phase-plane computation.
GRID = 1000
#: Width of the smoothing window: this fraction of the time-optimal duration ...
SMOOTH_FRACTION = 0.005
#: ... but at least this [s]: ten samples of a 1 kHz command stream (shorter, a 1 kHz
#: sampling of a short phase, a corner's spin, no longer resolves its voltage changes).
SMOOTH_MIN = 0.01
#: Samples per phase at which the limits are checked while derating (a load changes on the
#: scale of the smoothing window, tens of samples).
LOAD_SAMPLES = 2000
#: The smoothing kernel is (1 - u^2)^KERNEL_POWER.
KERNEL_POWER = 2
#: A start speed may exceed the largest feasible one by this share of p'^2 [-] (1 % of the
#: speed: a plan that takes over a rolling ball starts where the running plan's smoothed law
#: has it, which may be that far over the new path's grid limits; the closed loop plans with
#: a reserve of the real limits, and its path-velocity control slows what is left over).
START_TOLERANCE = 0.02


class InfeasibleStart(ValueError):
    """A phase that starts moving cannot keep its limits from that speed (see :func:`solve`)."""


#: Rounds of local derating (see :func:`time_optimal`) and the load they aim at.
DERATE_ROUNDS = 4
DERATE_TOL = 2e-4


@dataclass(frozen=True)
class Coefficients:
    """The limited quantities along a phase as functions of (p, p', p'') on a grid.

    Rotor speeds w = w_hat p', voltages u = a p'' + b p'^2 + c p', ball speed v = v_hat p'.
    """

    p: Vec        #: (n,) grid of the parameter, 0 to P
    w_hat: Vec    #: (n, 3)
    a: Vec        #: (n, 3)
    b: Vec        #: (n, 3)
    c: Vec        #: (n, 3)
    v_hat: Vec    #: (n,)


class _Once:
    """A curve (plane path or ball curve) that remembers its last jet."""

    def __init__(self, curve) -> None:
        self.curve, self.end, self._key, self._jet = curve, curve.end, None, None

    def jet(self, tau):
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        key = tau.tobytes()
        if key != self._key:
            self._key, self._jet = key, self.curve.jet(tau)
        return self._jet


class _Probe:
    """A law that returns the grid as p and chosen constants as p', p'' (to read coefficients)."""

    def __init__(self, p: Vec, dp: float, ddp: float) -> None:
        self.p, self.dp, self.ddp = p, dp, ddp

    def law(self, t: Vec, duration: float, p_end: float) -> tuple[Vec, Vec, Vec]:
        n = self.p.size
        return self.p, np.full(n, self.dp), np.full(n, self.ddp)


def phase_end(phase) -> float:
    """Return the end P of a phase's parameter: tau's for a roll, the (signed) angle of a spin."""
    path = getattr(phase, 'path', None)
    return float(path.end) if path is not None else float(phase.angle)


def coefficients(robot: RobotParams, phase, motor_law: str, grid: int = GRID) -> Coefficients:
    """Return the coefficients of ``phase`` on ``grid`` + 1 points of q in [0, |P|].

    q = |p| runs forward (p = sign(P) q). They are read from the phase's own state at
    (q' = 1, q'' = 0) and (q' = 0, q'' = 1): every planned quantity is linear in q'' and in
    (q'^2, q') separately, so this is exact.
    """
    end = phase_end(phase)
    sign = 1.0 if end >= 0 else -1.0
    p = np.linspace(0.0, abs(end), grid + 1)
    if getattr(phase, 'path', None) is not None:     # both probes evaluate the same points
        phase = replace(phase, path=_Once(phase.path), ball=_Once(phase.ball))
    s1 = replace(phase, profile=_Probe(sign * p, sign, 0.0)).state(robot, p)
    s2 = replace(phase, profile=_Probe(sign * p, 0.0, sign)).state(robot, p)
    b, c = voltage_terms(robot, s1.momentum, s1.dmomentum, s1.domega, motor_law)
    a, _ = voltage_terms(robot, s2.momentum, s2.dmomentum, s2.domega, motor_law)
    return Coefficients(p, robot.rotor_speeds(s1.momentum), a, b, c, np.abs(s1.speed))


@dataclass(frozen=True)
class Limits:
    """The limits of a phase: rotor speed [rad/s], voltage [V], ball speed [m/s] (0: none)."""

    rotor_speed: float
    voltage: float
    ball_speed: float = 0.0
    back_emf: bool = True


def velocity_limit(co: Coefficients, lim: Limits) -> Vec:
    """Return the largest p' at every grid point (the maximum velocity curve).

    The limits may be arrays (one value per grid point).
    """
    wmax = np.abs(co.w_hat).max(axis=1)
    with np.errstate(divide='ignore', invalid='ignore'):
        y = np.where(wmax > 0, lim.rotor_speed / wmax, np.inf)
        if np.any(np.asarray(lim.ball_speed) > 0):
            y = np.minimum(y, np.where((co.v_hat > 0) & (np.asarray(lim.ball_speed) > 0),
                                       lim.ball_speed / co.v_hat, np.inf))
    # voltages: the p'' interval must be non-empty, and a motor with a = 0 bounds p' alone
    a, b = co.a, co.b
    c = co.c if lim.back_emf else 0.0 * co.c
    big = np.abs(a) >= TINY
    for k in range(3):
        for m in range(3):
            if k == m:
                continue
            # lower bound of motor k <= upper bound of motor m, a quadratic in y:
            # -U/|a_k| - (b_k y^2 + c_k y)/a_k <= U/|a_m| - (b_m y^2 + c_m y)/a_m
            ak, am = a[:, k], a[:, m]
            ok = big[:, k] & big[:, m]
            with np.errstate(divide='ignore', invalid='ignore'):
                alpha = -b[:, k] / ak + b[:, m] / am
                beta = -c[:, k] / ak + c[:, m] / am
                gamma = -lim.voltage * (1.0 / np.abs(ak) + 1.0 / np.abs(am))
            root = smallest_positive_roots(np.where(ok, alpha, 0.0),
                                           np.where(ok, beta, 0.0), np.where(ok, gamma, -1.0))
            y = np.minimum(y, np.where(ok, root, np.inf))
        # a motor with a = 0: |b y^2 + c y| <= U
        zero = ~big[:, k]
        if np.any(zero):
            for sign in (1.0, -1.0):
                root = smallest_positive_roots(sign * b[:, k], sign * c[:, k],
                                               -np.broadcast_to(lim.voltage, b.shape[:1]))
                y = np.minimum(y, np.where(zero, root, np.inf))
    return y


@dataclass(frozen=True)
class Parametrisation:
    """The time-optimal parametrisation on the grid: p, p' = sqrt(x), p'' per interval, t."""

    p: Vec
    dp: Vec
    ddp: Vec      #: (n - 1,) constant on each interval
    t: Vec

    @property
    def duration(self) -> float:
        return float(self.t[-1])


@njit(cache=True)
def _passes(dpi: Vec, a: Vec, b: Vec, c: Vec, volt: Vec, ymax: Vec, x0: float
            ) -> tuple[Vec, float]:
    """Return x = p'^2 on the grid and the largest feasible x at the start.

    The backward pass, then the forward pass from x[0] = x0 (module doc).
    """
    n = ymax.size
    kx = np.zeros(n)
    # backward: the largest x at i from which x + 2 dp lo(x) <= k[i+1] (it can still stop)
    for i in range(n - 2, -1, -1):
        h = 2.0 * dpi[i]
        y = ymax[i]
        for m in range(3):
            am = a[i, m]
            if abs(am) < TINY:
                continue
            root = smallest_positive_root(1.0 - h * b[i, m] / am, -h * c[i, m] / am,
                                          -(kx[i + 1] + h * volt[i] / abs(am)))
            if root < y:
                y = root
        kx[i] = y * y
    # forward: as fast as the voltages allow, under the backward bound
    x = np.zeros(n)
    x[0] = x0
    for i in range(n - 1):
        y = np.sqrt(x[i])
        hi = np.inf
        for m in range(3):
            am = a[i, m]
            if abs(am) < TINY:
                continue
            rest = b[i, m] * x[i] + c[i, m] * y
            u = (volt[i] - rest) / am if am > 0 else (-volt[i] - rest) / am
            if u < hi:
                hi = u
        x[i + 1] = max(0.0, min(kx[i + 1], x[i] + 2.0 * dpi[i] * hi))
    return x, kx[0]


def solve(co: Coefficients, lim: Limits, derate: Vec | None = None,
          start_speed: float = 0.0) -> Parametrisation:
    """Return the time-optimal parametrisation to rest on the coefficients' grid.

    :param derate: optional factors (<= 1) per grid point on every limit (see
        :func:`time_optimal`).
    :param start_speed: p' at the start (0: from rest).
    :raises InfeasibleStart: when the phase cannot stop at its end from ``start_speed`` (or
        the start speed is itself beyond a limit).
    """
    p = co.p
    scale = np.ones(p.size) if derate is None else np.asarray(derate, dtype=float)
    ymax = velocity_limit(co, replace(lim, rotor_speed=lim.rotor_speed * scale,
                                      voltage=lim.voltage * scale,
                                      ball_speed=lim.ball_speed * scale))
    if start_speed == 0.0:
        ymax[0] = 0.0
    ymax[-1] = 0.0
    c = co.c if lim.back_emf else np.zeros_like(co.c)
    x0 = float(start_speed) ** 2
    xa, start_max = _passes(np.diff(p), np.ascontiguousarray(co.a), np.ascontiguousarray(co.b),
                            np.ascontiguousarray(c), lim.voltage * scale, ymax, x0)
    if x0 > start_max * (1.0 + START_TOLERANCE):
        raise InfeasibleStart(f'from {start_speed:.3g} (parameter per second) the phase '
                              f'cannot keep its limits and stop at its end (at most '
                              f'{np.sqrt(start_max):.3g})')
    y = np.sqrt(xa)
    ddp = np.diff(xa) / (2.0 * np.diff(p))
    with np.errstate(divide='ignore'):
        dt = np.where(y[:-1] + y[1:] > 0, 2.0 * np.diff(p) / (y[:-1] + y[1:]), np.inf)
    if not np.all(np.isfinite(dt)):
        raise ValueError('the phase cannot move under its limits')
    return Parametrisation(p, y, ddp, np.concatenate([[0.0], np.cumsum(dt)]))


def _kernel_polynomials() -> tuple[Polynomial, Polynomial, Polynomial, float]:
    """Return Phi, Phi', Phi'' on [-1, 1] and the kernel's second moment mu2.

    The kernel is g(u) = (1 - u^2)^KERNEL_POWER / N on [-1, 1] (integral 1; with power 2 it
    is C1 with compact support).
    Phi(xi) = int_{-1}^{xi} g(u) (xi - u)^2 / 2 du is the response of the ramp (x)_+^2 / 2 (one
    jump of p'' by 1) to the smoothing, in units of the half-width; beyond xi = 1 it is
    (xi^2 + mu2) / 2 and before xi = -1 zero.
    """
    g = Polynomial([1.0, 0.0, -1.0]) ** KERNEL_POWER
    g = g / (g.integ()(1.0) - g.integ()(-1.0))
    u = Polynomial([0.0, 1.0])
    cdf = [(g * u ** k).integ(lbnd=-1.0) for k in range(3)]      # G_k = int_{-1}^xi u^k g
    phi = 0.5 * u * u * cdf[0] - u * cdf[1] + 0.5 * cdf[2]
    mu2 = float(cdf[2](1.0))
    return phi, phi.deriv(), phi.deriv(2), mu2


_PHI, _DPHI, _DDPHI, _MU2 = _kernel_polynomials()


#: :func:`_smoothed` sums the jumps that lie within the kernel's reach of every time of a run
#: of sorted times no longer than BLOCK_SHARE h through one Taylor expansion (the run's own),
#: when there are at least BLOCK_MIN_JUMPS of them: a short phase has hundreds of jumps within
#: h of each time (its grid is as fine as a long one's, its window is SMOOTH_MIN).
BLOCK_SHARE = 0.25
BLOCK_MIN_JUMPS = 12


@njit(cache=True)
def _horner(c: Vec, z: float) -> float:
    f = 0.0
    for i in range(c.size - 1, -1, -1):
        f = f * z + c[i]
    return f


@njit(cache=True)
def _smoothed(x: Vec, jt: Vec, jump: Vec, s0: Vec, s1: Vec, s2: Vec, h: float, mu2: float,
              phi: Vec, dphi: Vec, ddphi: Vec) -> tuple[Vec, Vec, Vec]:
    """Return p, p', p'' of the smoothed law at grid-solution times x (see :class:`TimedLaw`).

    The jumps more than h behind x through the prefix sums s0, s1, s2; those within h by the
    kernel polynomials (coefficients lowest first, Horner). Over a run of sorted times x0 ..
    x1 (x1 - x0 <= BLOCK_SHARE h) the jumps within h of all of them, t_c in (x1 - h, x0 + h),
    are summed once: Phi((x - t_c) / h) = Phi(z_c + xi) with z_c = (x0 - t_c) / h and xi =
    (x - x0) / h is a polynomial in xi whose coefficients are Phi's Taylor coefficients at
    z_c (an exact identity: Phi is a polynomial), so sum_c jump_c Phi(z_c + xi) =
    sum_j M_j xi^j with M_j = sum_c jump_c Phi^(j)(z_c) / j!; Phi' and Phi'' are the same
    moments differentiated in xi. The jumps near the run's ends go one by one as before.
    """
    n = x.size
    p, dp, ddp = np.empty(n), np.empty(n), np.empty(n)
    m = jt.size
    deg = phi.size - 1
    shifted = np.empty(phi.size)
    moments = np.zeros(phi.size)
    i = 0
    while i < n:
        # the run of sorted times from x[i] within BLOCK_SHARE h
        x0 = x[i]
        end = i + 1
        while end < n and x[end] >= x[end - 1] and x[end] - x0 <= BLOCK_SHARE * h:
            end += 1
        x1 = x[end - 1]
        lo = np.searchsorted(jt, x1 - h, side='right')     # within h of every time of the run
        hi = np.searchsorted(jt, x0 + h, side='left')
        block = end - i > 1 and hi - lo >= BLOCK_MIN_JUMPS
        if block:
            moments[:] = 0.0
            for k in range(lo, hi):
                z = (x0 - jt[k]) / h
                shifted[:] = phi            # Taylor shift of Phi to z (repeated Horner)
                for r in range(deg):
                    for c in range(deg - 1, r - 1, -1):
                        shifted[c] += z * shifted[c + 1]
                for c in range(deg + 1):
                    moments[c] += jump[k] * shifted[c]
        else:
            lo, hi = m, m
        for q in range(i, end):
            xi_ = x[q]
            far = np.searchsorted(jt, xi_ - h, side='right')
            a0, a1, a2 = s0[far], s1[far], s2[far]
            vp = 0.5 * (xi_ * xi_ * a0 - 2.0 * xi_ * a1 + a2 + h * h * mu2 * a0)
            vd = xi_ * a0 - a1
            vdd = a0
            if block:
                u = (xi_ - x0) / h
                f = g = e = 0.0
                for c in range(deg, -1, -1):
                    f = f * u + moments[c]
                for c in range(deg, 0, -1):
                    g = g * u + c * moments[c]
                for c in range(deg, 1, -1):
                    e = e * u + c * (c - 1) * moments[c]
                vp += h * h * f
                vd += h * g
                vdd += e
            k = far
            while k < m and jt[k] < xi_ + h:
                if k == lo:             # (the run's common jumps, summed above)
                    k = hi
                    continue
                z = (xi_ - jt[k]) / h
                vp += h * h * jump[k] * _horner(phi, z)
                vd += h * jump[k] * _horner(dphi, z)
                vdd += jump[k] * _horner(ddphi, z)
                k += 1
            p[q], dp[q], ddp[q] = vp, vd, vdd
        i = end
    return p, dp, ddp


class TimedLaw:
    """The time-optimal law smoothed by an exact convolution: p(t) in closed form, C6.

    The grid solution's p'' is constant on each cell, so p_raw(t) = sum_c da_c (t - t_c)_+^2 / 2
    over the jumps da_c of p'' at the cell starts t_c (and at its end). Its convolution with the
    kernel g of half-width h is then, exactly, sum_c da_c h^2 Phi((t - t_c) / h)
    (:func:`_kernel_polynomials`): a jump more than h behind t contributes its plain polynomial
    (summed through prefix sums of da, da t_c and da t_c^2), a jump within h the kernel
    polynomial. No knots and no interpolation: p, p', p'' are exact at every t and p is C4 (g
    is C1), so the rotor speeds w = w_hat(p) p' are C3 where the phase's curve is smooth, and
    a simulator fed with the plan's 1 kHz samples follows it to about 1e-9 of the path length
    (an earlier version resampled the law at 2,000 knots with quintic Hermite pieces, whose
    structure at the knot spacing limited that to 1e-7). The smoothed motion runs over
    [-h, T + h] of the grid solution's time, shifted to start at 0. :meth:`law` has the
    signature of :meth:`sphere_control.timing.Profile.law`, so a phase uses it in place of a
    fixed-shape profile; a duration other than its own scales time.
    """

    name = 'topp'

    def __init__(self, sol: Parametrisation, width: float, samples: int = LOAD_SAMPLES,
                 offset: float = 0.0) -> None:
        h = 0.5 * width
        #: a law from a moving start (sol.dp[0] > 0): the grid solution is extended back at
        #: that speed, and ``offset`` (= start speed x h) added to p, so that p(0) = 0,
        #: p'(0) = the start speed and p''(0) = 0 (the module doc)
        self.start_speed = float(sol.dp[0])
        self.offset = float(offset)
        a = np.asarray(sol.ddp, dtype=float)
        self.jump_t = np.asarray(sol.t, dtype=float)                  # cell starts and the end
        self.jump = np.diff(np.concatenate([[0.0], a, [0.0]]))
        self._s0 = np.concatenate([[0.0], np.cumsum(self.jump)])
        self._s1 = np.concatenate([[0.0], np.cumsum(self.jump * self.jump_t)])
        self._s2 = np.concatenate([[0.0], np.cumsum(self.jump * self.jump_t ** 2)])
        self.h, self.window = h, 2.0 * h
        self.duration = float(sol.duration + 2.0 * h)
        self.p_end = float(sol.p[-1]) + self.offset
        #: sample times over the phase where the planner checks the limits
        self.t = np.linspace(0.0, self.duration, samples)
        self._last: tuple[Vec, tuple[Vec, Vec, Vec]] | None = None

    def _eval(self, t: Vec) -> tuple[Vec, Vec, Vec]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        # the last evaluation again (:func:`loads` reads p at the times the phase's state was
        # just evaluated at; it lets the entry go): one entry, replaced whole (the plan and
        # the tracker threads share laws)
        last = self._last
        if last is not None and last[0].shape == t.shape and np.array_equal(last[0], t):
            return last[1]
        inside = (t > 0.0) & (t < self.duration)
        x = np.clip(t, 0.0, self.duration) - self.h          # grid-solution time
        p, dp, ddp = _smoothed(x, self.jump_t, self.jump, self._s0, self._s1, self._s2,
                               self.h, _MU2, _PHI.coef, _DPHI.coef, _DDPHI.coef)
        v0 = self.start_speed
        if v0:
            p, dp = p + v0 * x + self.offset, dp + v0
        # exact rest after the motion (and before it, or the start speed at its start)
        p = np.where(inside, p, np.where(t >= self.duration, self.p_end, 0.0))
        out = (p, np.where(inside, dp, np.where(t >= self.duration, 0.0, v0)),
               np.where(inside, ddp, 0.0))
        for a in out:
            a.flags.writeable = False       # (shared by the callers of the cached entry)
        self._last = (t.copy(), out)
        return out

    def law(self, t: Vec, duration: float, p_end: float) -> tuple[Vec, Vec, Vec]:
        """Return p(t), p'(t), p''(t) for a phase of ``duration`` (time scaled from its own).

        A law from a moving start is scaled too (by the limit checks' unit-duration phases);
        a plan keeps its own duration (:func:`sphere_control.maneuver.schedule`).
        """
        k = self.duration / duration
        p, dp, ddp = self._eval(np.asarray(t, dtype=float) * k)
        scale = p_end / self.p_end
        return p * scale, dp * k * scale, ddp * k * k * scale


def smooth_law(sol: Parametrisation, width: float | None = None, offset: float = 0.0,
               samples: int = LOAD_SAMPLES) -> TimedLaw:
    """Return the time-optimal law with p' averaged over the smoothing window (module doc)."""
    if width is None:
        width = max(SMOOTH_MIN, SMOOTH_FRACTION * sol.duration)
    return TimedLaw(sol, width, samples, offset=offset)


def loads(robot: RobotParams, phase, motor_law: str, law: TimedLaw) -> tuple[Vec, Vec]:
    """Return p at the law's sample times and the largest load there.

    The load is the largest ratio of a limited quantity (rotor speed, voltage, ball speed) to
    its limit, with the phase timed by ``law``.
    """
    t = law.t
    timed = replace(phase, profile=law, duration=law.duration)
    st = timed.state(robot, t)
    a, b = voltage_terms(robot, st.momentum, st.dmomentum, st.domega, motor_law)
    load = np.abs(a + b).max(axis=1) / robot.voltage_limit
    load = np.maximum(load, np.abs(robot.rotor_speeds(st.momentum)).max(axis=1)
                      / robot.rotor_speed_limit)
    if robot.speed_limit > 0:
        load = np.maximum(load, st.speed / robot.speed_limit)
    p = np.abs(law._eval(t)[0])         # (the state's evaluation, cached)
    law._last = None                    # (a law kept in a plan keeps no samples)
    return p, load


def time_optimal(robot: RobotParams, phase, motor_law: str, grid: int = GRID,
                 start_speed: float = 0.0, samples: int = LOAD_SAMPLES,
                 rounds: int = DERATE_ROUNDS) -> tuple[Any, str]:
    """Return ``phase`` with the smoothed time-optimal law under the robot's limits, and a note.

    Smoothing and the grid let the limits be exceeded slightly here and there (by up to a few
    per cent where the coefficients change fast); rather than slowing the whole phase, the
    limits are derated locally where that happens (by the excess, spread over the smoothing
    window) and the law is computed again, up to :data:`DERATE_ROUNDS` times. The phase's
    duration is the law's own; :func:`sphere_control.maneuver.schedule` then scales time by
    what is left (a few parts in 10^4). The note is '' or, when the rounds run out with the
    limits still exceeded by more than DERATE_TOL, says by how much (the whole phase is then
    slowed by the schedule's scaling).

    :param start_speed: a roll from a moving start: the path parameter's rate at t = 0 (the
        speed [m/s] on an arc-length path). The smoothing window is then fixed by the phase's
        time-optimal duration first, and the grid solution starts the window's half-width h
        into the path (at v0 h: :class:`TimedLaw` extends it back at v0), so that the law
        starts at p = 0 with p' = v0 and p'' = 0; the derating never lowers that start.
    :param grid, samples, rounds: the phase-plane grid's intervals, the samples the limits
        are checked at while derating and the derating rounds at most (fewer: a quicker,
        slightly slower law, e.g. a lead-in's).
    :raises InfeasibleStart: from a start speed the limits cannot stop the phase from.
    """
    lim = Limits(robot.rotor_speed_limit, robot.voltage_limit, robot.speed_limit)
    width, offset, grid_phase = None, 0.0, phase
    if start_speed > 0.0:
        end = phase_end(phase)
        rough = solve(coefficients(robot, phase, motor_law, max(8, grid // 4)), lim,
                      start_speed=start_speed)
        width = max(SMOOTH_MIN, SMOOTH_FRACTION * rough.duration)
        offset = 0.5 * width * start_speed
        if offset >= 0.5 * end:
            raise InfeasibleStart(f'a {end:.3g} long roll is too short to start at '
                                  f'{start_speed:.3g} per second')
        grid_phase = replace(phase, path=SubPath(phase.path, offset, end - offset),
                             ball=BallPiece(phase.ball, offset, end - offset))
    co = coefficients(robot, grid_phase, motor_law, grid)
    derate = np.ones(co.p.size)
    law = smooth_law(solve(co, lim, start_speed=start_speed), width, offset, samples)
    for done in range(rounds + 1):
        p, load = loads(robot, phase, motor_law, law)
        if load.max(initial=0.0) <= 1.0 + DERATE_TOL:
            return replace(phase, profile=law, duration=law.duration), ''
        if done == rounds:
            break
        half = max(1, int(round(law.window / (law.t[1] - law.t[0]))))
        spread = maximum_filter1d(load, size=4 * half + 1, mode='nearest')
        # the largest load in each grid cell (set by the cell's start point), or interpolated
        q = p - offset
        cell = np.interp(co.p, q, spread)
        idx = np.clip(np.searchsorted(co.p, q, side='right') - 1, 0, co.p.size - 1)
        np.maximum.at(cell, idx, spread)
        derate = derate / np.maximum(1.0, cell) * (1.0 - DERATE_TOL)
        law = smooth_law(solve(co, lim, derate, start_speed), width, offset, samples)
    excess = float(load.max()) - 1.0
    return replace(phase, profile=law, duration=law.duration), (
        f'time-optimal law {excess:.2%} beyond the limits after {rounds} local '
        'deratings: the phase is slowed as a whole')


def raw_duration(robot: RobotParams, phase, motor_law: str, grid: int = GRID // 4) -> float:
    """Return the time-optimal duration of ``phase`` on a coarse grid (to compare candidates)."""
    co = coefficients(robot, phase, motor_law, grid)
    return solve(co, Limits(robot.rotor_speed_limit, robot.voltage_limit,
                            robot.speed_limit)).duration
