"""Ball curves that end in a required orientation: rolling with a spin spread along the path.

Problem (3.2) asks for the contact point *and* the orientation at the end (docs/model.md). Along
a given plane path the ball's rotation obeys dRq/dtau = [w]x Rq with, in fixed axes,

    w(tau) = z x r_tau / R + sigma(tau) z:

the rolling is fixed by the path (no slip), the spin density sigma [rad/m] is free, because
the ball is fully actuated in Omega. sigma = 0 is the rubber ball (k_b = k_p, the free plan's
:class:`~sphere_control.curves.ball.NoSpinTrace`); it ends in some orientation R_free. Here
sigma lives on a window [a, a + l] of the path (the whole path, or its last part):

    sigma(tau) = (1 / l) sum_{j=1..m} c_j ramp(u) sin(j pi u),  u = (tau - a) / l,

with ramp = 1 on the whole path and ramp = sin^2(pi u / 2) on a last part, and is chosen so
that the ball ends in the required orientation R_f, i.e. F(c) = log(R_f Rq(L; c)^T) = 0:
three equations. Inside the path sigma is C-infinity, and where a last-part window starts
(the ball moving) sigma and its first two derivatives vanish; at the path's ends (and at
corners) the ball is at rest. So the trace is C3 where the ball moves and K, K' and the
voltages are continuous; the spin is spread along the roll (Omega_gamma = s' sigma) and no
spin phase is needed at the end. At corners the ball stops and turns by the corner's angle, as
in the free plan.

Solved by Levenberg-Marquardt on F. The sensitivity of the end rotation is exact and cheap: a
change dsigma turns the end rotation by dphi = Rq(L) int gamma(tau) dsigma(tau) dtau (fixed
axes; gamma = Rq^T z, the contact direction in body axes, so a spin at tau is seen from the
end through the rotation that follows it), and dF = -Jr^-1(F) dphi with Jr the right Jacobian
of SO(3). The damping weighs c_j by j (low frequencies first). On a long path the end
orientation depends strongly and non-linearly on spin early on; a window over the last
:data:`WINDOW_RADII` R of the path keeps the problem as well-posed as on a short path (and the
solver integrates only the window). The equations have many solutions; several starts and
both windows give several (:func:`spin_solutions`), and the planner keeps the one whose plan is
shortest under the limits. The solver integrates with a coarse Magnus step first and polishes
with the fine one. When nothing converges (a path barely longer than the minimum R theta),
there is no solution of this form and the caller says so.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import threading

import numpy as np
from numpy.typing import NDArray

from sphere_common.rotations import matrix_to_quat, quat_to_matrix, quat_to_rotvec, rot_z
from sphere_control.curves.ball import NoSpinTrace, SpinTrace
from sphere_control.curves.plane import PlanePath

Vec = NDArray[np.float64]

#: Basis functions ramp(u) sin(j pi u), j = 1..BASIS.
BASIS = 8
#: The solver stops when the end rotation is this close to the required one [rad] ...
END_TOL = 1e-12
#: Levenberg-Marquardt: the first damping lam, its factor after a step (divided after one that
#: reduces the error, multiplied after one that does not), its floor, and the ceiling at which
#: the solver gives up (the step is then too short to matter).
LM_DAMPING = 1e-3
LM_FACTOR = 10.0
LM_DAMPING_MIN = 1e-12
LM_DAMPING_MAX = 1e8
#: ... and gives up after this many iterations.
MAX_ITER = 40
#: Starts of the solver per window (see :func:`spin_solutions`) and their size [rad].
STARTS = 3
START_SIZE = 2.0
#: The short window: the last WINDOW_RADII ball radii of the path.
WINDOW_RADII = 3.0 * np.pi
#: Magnus step of the solver's iterations, in ball radii (the final polish uses the fine one).
COARSE_STEP = 1.0 / 10.0


@dataclass(frozen=True)
class SpinDensity:
    """sigma(tau) = (1 / l) sum_j c_j ramp(u) sin(j pi u), u = (tau - a) / l, on the window.

    :param coefficients: c_1..c_m [rad].
    :param start: a, where the window starts (global path parameter) [m].
    :param length: l, the window's length [m]; sigma is zero outside [a, a + l].
    :param ramp: False on the whole path (ramp = 1), True on a last part (sin^2(pi u / 2)).
    """

    coefficients: tuple[float, ...]
    start: float
    length: float
    ramp: bool = False

    def __call__(self, tau: Vec, order: int = 2) -> Vec:
        """Return (sigma, sigma', sigma'') at global parameters tau, shape (order + 1, n)."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        c = np.asarray(self.coefficients, dtype=float)
        out = np.zeros((order + 1, tau.size))
        if c.size == 0 or not np.any(c):
            return out
        inside = (tau > self.start) & (tau < self.start + self.length)
        if not np.any(inside):
            return out
        u = (tau[inside] - self.start) / self.length
        ell = self.length
        for k, phi in enumerate(BASIS_CACHE.basis(u, c.size, self.ramp, order)):
            out[k, inside] = phi @ c / ell ** (k + 1)
        return out


class BasisCache:
    """Remember :func:`basis` by its nodes: the solver evaluates sigma at the same nodes each step.

    Thread-safe (the plan worker solves while the executor samples plans on its own thread) and
    least-recently-used. Node arrays of fewer than ``min_nodes`` (a command tick's one or two
    samples) or more than ``max_nodes`` are computed, not remembered, so that sampling never
    evicts what the solver reuses.
    """

    def __init__(self, size: int = 64, min_nodes: int = 16, max_nodes: int = 1024) -> None:
        self.size, self.min_nodes, self.max_nodes = size, min_nodes, max_nodes
        self._entries: OrderedDict[tuple, list[Vec]] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def basis(self, u: Vec, m: int, ramp: bool, order: int) -> list[Vec]:
        """Return :func:`basis` ``(u, m, ramp, order)``, from the cache when it is there."""
        if not self.min_nodes <= u.size <= self.max_nodes:
            return basis(u, m, ramp, order)
        key = (u.tobytes(), m, ramp, order)
        with self._lock:
            out = self._entries.get(key)
            if out is not None:
                self._entries.move_to_end(key)
                return out
        out = basis(u, m, ramp, order)     # (outside the lock: another thread may add it too)
        with self._lock:
            self._entries[key] = out
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)
        return out


#: The one cache of the spin basis (at most 64 entries of at most 1,024 nodes: ~12 MB).
BASIS_CACHE = BasisCache()


def basis(u: Vec, m: int, ramp: bool = False, order: int = 2) -> list[Vec]:
    """Return phi_j(u) = ramp(u) sin(j pi u) and its u-derivatives up to ``order``, (n, m) each.

    sin(j pi u) and cos(j pi u) come from the angle-addition recurrence (two trigonometric
    calls for all j).
    """
    x = np.pi * u
    c1, s1 = np.cos(x), np.sin(x)
    sn, cs = np.empty((u.size, m)), np.empty((u.size, m))
    sn[:, 0], cs[:, 0] = s1, c1
    for k in range(1, m):
        sn[:, k] = sn[:, k - 1] * c1 + cs[:, k - 1] * s1
        cs[:, k] = cs[:, k - 1] * c1 - sn[:, k - 1] * s1
    j = np.pi * np.arange(1, m + 1)
    if ramp:    # sin^2(pi u / 2) = (1 - cos(pi u)) / 2
        r = (0.5 * (1 - c1), 0.5 * np.pi * s1, 0.5 * np.pi ** 2 * c1)
    else:
        r = (np.ones_like(u), np.zeros_like(u), np.zeros_like(u))
    out = [r[0][:, None] * sn]
    if order >= 1:
        out.append(r[1][:, None] * sn + r[0][:, None] * (j * cs))
    if order >= 2:
        out.append(r[2][:, None] * sn + 2 * r[1][:, None] * (j * cs)
                   - r[0][:, None] * ((j * j) * sn))
    return out


def corner_turns(pieces: list[PlanePath]) -> list[float]:
    """Return the turn [rad] of the tangent at the start of every piece (0 for the first)."""
    turns = [0.0]
    for before, after in zip(pieces[:-1], pieces[1:]):
        a = before.jet(np.array([before.end]))[1, 0]
        b = after.jet(np.array([0.0]))[1, 0]
        turns.append(float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))
    return turns


class _Roll:
    """The roll along pieces for a given window: the part before the window integrated once."""

    def __init__(self, pieces: list[PlanePath], rq0: Vec, radius: float, start: float,
                 step: float | None) -> None:
        self.radius, self.step = radius, step
        self.turns = corner_turns(pieces)
        self.offsets = np.concatenate([[0.0], np.cumsum([p.end for p in pieces])[:-1]])
        rq = np.asarray(rq0, dtype=float)
        k = 0
        # pieces that end before the window starts do not depend on sigma
        while k < len(pieces) and self.offsets[k] + pieces[k].end <= start:
            rq = rot_z(self.turns[k]) @ rq if self.turns[k] else rq
            rq = NoSpinTrace(pieces[k], rq, radius, step).rotation(
                np.array([pieces[k].end]))[0]
            k += 1
        self.first, self.rq_first, self.pieces = k, rq, pieces

    def traces(self, density: SpinDensity) -> tuple[list[SpinTrace], Vec]:
        """Return the traces from the first piece that meets the window, and the end rotation."""
        out = []
        rq = self.rq_first
        for k in range(self.first, len(self.pieces)):
            turn = self.turns[k]
            rq = rot_z(turn) @ rq if turn else rq
            trace = SpinTrace(self.pieces[k], rq, self.radius, density, self.offsets[k],
                              self.step)
            out.append(trace)
            rq = trace.rotation(np.array([self.pieces[k].end]))[0]
        return out, rq


def spin_traces(pieces: list[PlanePath], rq0: Vec, radius: float, density: SpinDensity
                ) -> tuple[list[SpinTrace], Vec]:
    """Return the traces of rolling every piece with spin ``density``, and the end rotation.

    At a corner the ball turns about the vertical by the corner's angle first (the start
    rotation of the next piece is rot_z(turn) times the previous end rotation).
    """
    return _Roll(pieces, rq0, radius, -np.inf, None).traces(density)


def _log(m: Vec) -> Vec:
    """Return the rotation vector of a rotation matrix (fixed axes)."""
    return quat_to_rotvec(matrix_to_quat(m))


def _jr_inv(phi: Vec) -> Vec:
    """Return the inverse right Jacobian of SO(3) at rotation vector phi."""
    th = float(np.linalg.norm(phi))
    k = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    if th < 1e-6:
        coef = 1.0 / 12.0
    else:
        coef = 1.0 / th ** 2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))
    return np.eye(3) + 0.5 * k + coef * (k @ k)


def _sensitivity(traces: list[SpinTrace], density: SpinDensity, m: int, radius: float) -> Vec:
    """Return G (3, m): int gamma(tau) phi_j(u) / l dtau over the window (body axes).

    By the trapezoidal rule on each trace's own Magnus knots (R / 10 apart in the solver's
    coarse iterations, R / 100 in the polish), where the trace already knows its rotation: G
    only steers the iterations (the residual itself is the exact end rotation), so its
    O(h^2) quadrature error slows them a little at most.
    """
    g = np.zeros((3, m))
    a, ell = density.start, density.length
    for trace in traces:
        tau = trace.knots
        u = (tau + trace.offset - a) / ell
        inside = (u > 0.0) & (u < 1.0)
        if not np.any(inside):
            continue
        h = np.diff(tau)
        w = np.zeros(tau.size)
        w[:-1] += 0.5 * h
        w[1:] += 0.5 * h
        # gamma = Rq^T z: the third row of Rq = R(knot quaternion) Rq0
        gamma = (quat_to_matrix(trace.knot_quats[inside]) @ trace.rq0)[:, 2, :]
        phi = basis(u[inside], m, density.ramp, 0)[0]
        g += gamma.T @ (phi * (w[inside] / ell)[:, None])
    return g


class NoConvergence(Exception):
    """The solver found no spin density reaching the target (with the reason)."""


class CachedPath(PlanePath):
    """A plane path whose jets are remembered per parameter array.

    The rolling part of w depends on the path only, so the solver's iterations (which change
    sigma only) evaluate the path at the same parameters again and again.
    """

    def __init__(self, path: PlanePath, size: int = 16) -> None:
        self.path, self.end, self._memo, self._size = path, path.end, {}, size
        self.by_arc_length = path.by_arc_length
        self.breaks = getattr(path, 'breaks', ())      # (the traces step to them)

    def jet(self, tau):
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        key = tau.tobytes()
        out = self._memo.get(key)
        if out is None:
            if len(self._memo) >= self._size:
                self._memo.pop(next(iter(self._memo)))
            out = self._memo[key] = self.path.jet(tau)
        return out


def _levenberg_marquardt(roll: _Roll, rqf: Vec, c: Vec, start: float, length: float,
                         tol: float) -> Vec:
    """Return coefficients c with the roll ending in rqf (to ``tol``), from the start c.

    Steps minimise |J dc + F|^2 + lam |W dc|^2 (W = diag(j)); lam is divided by LM_FACTOR after a
    step that reduces |F| and multiplied by it after one that does not. At c = 0 on a straight path
    J has rank 2 (a spin cannot change the rolling about the rolling axis to first order),
    which the damping handles: the first steps bend the trace, and then the rank is full.
    """
    m = c.size
    w2 = np.diag(np.arange(1, m + 1, dtype=float) ** 2)
    lam = LM_DAMPING

    def evaluate(c: Vec):
        density = SpinDensity(tuple(c), start, length, start > 0)
        traces, rq_end = roll.traces(density)
        return density, traces, rq_end, _log(rqf @ rq_end.T)

    density, traces, rq_end, f = evaluate(c)
    err = float(np.linalg.norm(f))
    for _ in range(MAX_ITER):
        if err <= tol:
            return c
        jac = -_jr_inv(f) @ rq_end @ _sensitivity(traces, density, m, roll.radius)
        dc = np.linalg.solve(jac.T @ jac + lam * w2, -jac.T @ f)
        trial = evaluate(c + dc)
        trial_err = float(np.linalg.norm(trial[3]))
        if trial_err < err:
            c = c + dc
            density, traces, rq_end, f = trial
            err, lam = trial_err, max(lam / LM_FACTOR, LM_DAMPING_MIN)
        else:
            lam *= LM_FACTOR
            if lam > LM_DAMPING_MAX:
                break
    if err <= tol:
        return c
    raise NoConvergence(f'the end orientation stays {err:.3g} rad off')


def windows(length: float, radius: float) -> list[tuple[float, float]]:
    """Return the windows tried, (start, length): the whole path and, if shorter, its last part."""
    out = [(0.0, length)]
    short = WINDOW_RADII * radius
    if short < 0.8 * length:
        out.append((length - short, short))
    return out


def solve_coarse(pieces: list[PlanePath], rq0: Vec, rqf: Vec, radius: float,
                 window: tuple[float, float] | None = None, start: Vec | None = None,
                 basis_size: int = BASIS) -> SpinDensity:
    """Return a spin density that ends the roll along ``pieces`` in ``rqf``, to 1e-6 rad.

    ``window``: (start, length) of sigma's support, default the whole path; ``start``:
    coefficients to start from (default zero: the rubber ball's roll). Good enough to compare
    candidates by their duration (which a 1e-6 change of sigma does not move); :func:`polish`
    then takes the chosen one to END_TOL with the fine trace.
    """
    total = float(sum(p.end for p in pieces))
    a, ell = window if window is not None else (0.0, total)
    cached = [p if isinstance(p, CachedPath) else CachedPath(p) for p in pieces]
    c = np.zeros(basis_size) if start is None else np.asarray(start, dtype=float)
    coarse = _Roll(cached, rq0, radius, a, COARSE_STEP * radius)
    c = _levenberg_marquardt(coarse, rqf, c, a, ell, 1e-6)
    return SpinDensity(tuple(float(v) for v in c), a, ell, a > 0)


def polish(pieces: list[PlanePath], rq0: Vec, rqf: Vec, radius: float,
           density: SpinDensity) -> SpinDensity:
    """Return ``density`` refined until the fine roll ends in ``rqf`` to END_TOL [rad].

    :raises NoConvergence: when the refinement does not get there.
    """
    a, ell = density.start, density.length
    cached = [p if isinstance(p, CachedPath) else CachedPath(p) for p in pieces]
    fine = _Roll(cached, rq0, radius, a, None)
    c = _levenberg_marquardt(fine, rqf, np.asarray(density.coefficients, dtype=float), a, ell,
                             END_TOL)
    return SpinDensity(tuple(float(v) for v in c), a, ell, a > 0)


def spin_solutions(pieces: list[PlanePath], rq0: Vec, rqf: Vec, radius: float,
                   starts: int = STARTS, polished: bool = True
                   ) -> tuple[list[SpinDensity], str]:
    """Return distinct spin densities found from several starts and windows, and why not more.

    Per window (:func:`windows`) the starts are c = 0 and c = +-START_SIZE e_1, ...; each
    converges to a different density in general (the equations have many solutions), and the
    planner keeps the one whose plan is shortest under the limits. ``polished`` False: the
    densities of :func:`solve_coarse` (the planner polishes only the one it keeps).
    """
    total = float(sum(p.end for p in pieces))
    cached = [CachedPath(p, 64) for p in pieces]
    found: list[SpinDensity] = []
    why: list[str] = []
    seeds = [np.zeros(BASIS)]
    for j in range(BASIS):
        for sign in (1.0, -1.0):
            seeds.append(sign * START_SIZE * np.eye(BASIS)[j])
    for window in windows(total, radius):
        for seed in seeds[:starts]:
            try:
                d = solve_coarse(cached, rq0, rqf, radius, window, seed)
                if polished:
                    d = polish(cached, rq0, rqf, radius, d)
            except NoConvergence as exc:
                why.append(str(exc))
                continue
            c = np.asarray(d.coefficients)
            if all(d.start != e.start or np.linalg.norm(c - np.asarray(e.coefficients)) > 1e-6
                   for e in found):
                found.append(d)
    return found, '; '.join(sorted(set(why)))
