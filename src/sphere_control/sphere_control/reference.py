"""The plan as the tracker reads it every command: exact samples, interpolated (pure).

The tracker (:class:`sphere_control.feedback.Tracker`) needs the plan's position, orientation,
angular velocity Omega and its rate at a few plan times each command period (the
measurement's time, now, now plus the rotors' lead). One exact evaluation of the plan
(:meth:`sphere_control.maneuver.Plan.sample`: the speed law, the ball curve's Magnus steps,
the law (4.7)) costs about a millisecond whatever the number of times asked for, so a goal of
two thousand commands spent most of its computing in a few thousand one-point evaluations.

:class:`DenseReference` evaluates each phase exactly on a fine grid (:data:`STEP`), a chunk
of :data:`CHUNK` seconds at a time as the plan's clock gets there, and reads between the
grid points by a cubic spline through them (not-a-knot, per chunk, each phase on its own:
the phases join at rest, where Omega' may jump). Between exact samples h apart the spline's
error is of order h^4 f'''' / 384: with h = 0.75 ms, on the planner's plans of generated
paths (tests/pure/test_reference.py measures it), at most 2e-10 m in position, 5e-9 rad in
orientation, 1e-6 of Omega's and 3e-4 of Omega's rate's largest value, far under what the
odometry resolves (0.5 ms gave a tenth of that at a third more cost: the exact samples are
most of the tracker's plan reading; chunks of half a second halve a chunk's fixed cost). The
quaternion's four components are interpolated on one sign (the samples' signs made
continuous) and normalised, with w >= 0 as the exact samples have it.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
import threading

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from sphere_control.maneuver import Plan

Vec = NDArray[np.float64]

#: Grid step of the exact samples [s] and the length of a chunk of them [s].
STEP = 0.00075
CHUNK = 0.5
#: Chunks kept per plan (the clock moves forward; the measurement's time lags it by less
#: than a chunk): at most this many x 4 coefficients x 12 columns x CHUNK / STEP doubles.
KEPT = 4


@dataclass(frozen=True)
class Reference:
    """The tracker's reference at plan times ``t``: one row per time."""

    t: Vec
    position: Vec       #: contact point (n, 2) [m]
    quat: Vec           #: orientation body -> fixed (n, 4), w >= 0
    omega: Vec          #: body angular velocity (n, 3) [rad/s]
    domega: Vec         #: its rate (n, 3) [rad/s^2]


class DenseReference:
    """A plan read through exact samples on a grid and splines between them.

    :param plan: the plan.
    :param step: grid step [s]; :param chunk: seconds of grid built at once.
    """

    def __init__(self, plan: Plan, step: float = STEP, chunk: float = CHUNK) -> None:
        self.plan, self.step, self.chunk = plan, float(step), float(chunk)
        self.starts = [float(v) for v in plan.starts]
        self.durations = [float(p.duration) for p in plan.phases]
        self._chunks: dict[tuple[int, int], tuple[Vec, Vec, float]] = {}
        self._lock = threading.Lock()
        #: the first read is exact (a plan's first command need not wait for a chunk of
        #: grid: ~1 ms against ~7); the chunks are built from the next on
        self._first = True
        #: exact plan evaluations made (chunks built, and short phases read exactly)
        self.evaluations = 0

    def sample(self, t: Vec) -> Reference:
        """Return the reference at plan times ``t`` (clipped to the plan, as Plan.sample)."""
        duration, starts, durations = self.plan.duration, self.starts, self.durations
        last = len(durations) - 1
        times = [min(max(float(x), 0.0), duration) for x in np.atleast_1d(t)]
        out = np.empty((len(times), 12))
        first, self._first = self._first, False
        for i, ti in enumerate(times):
            j = min(max(bisect.bisect_right(starts, ti) - 1, 0), last)
            local = min(max(ti - starts[j], 0.0), durations[j])
            if first:
                self.evaluations += 1
                out[i] = _columns(self.plan.sample_phase(j, np.array([local])))[0]
            else:
                out[i] = self._row(j, local)
        quat = out[:, 2:6]
        quat /= np.sqrt(np.einsum('ij,ij->i', quat, quat))[:, None]
        quat[quat[:, 0] < 0.0] *= -1.0
        return Reference(np.array(times), out[:, 0:2], quat, out[:, 6:9], out[:, 9:12])

    def release(self) -> None:
        """Let the grid go (the plan is over; a later sample builds what it needs again)."""
        with self._lock:
            self._chunks.clear()

    def _row(self, j: int, local: float) -> Vec:
        dur = self.durations[j]
        if dur < 8 * self.step:        # too short for a grid: exact
            self.evaluations += 1
            return _columns(self.plan.sample_phase(j, np.array([local])))[0]
        pieces = max(1, int(dur // self.chunk))
        c = min(int(local / dur * pieces), pieces - 1)
        with self._lock:
            chunk = self._chunks.get((j, c))
            if chunk is None:
                chunk = self._build(j, c, pieces)
        x, coef, h = chunk
        # the spline's piece (its coefficients, highest power first, against the powers of
        # the offset); the grid is uniform, so the piece is found by division
        last = len(x) - 2
        i = min(max(int((local - x[0]) / h), 0), last)
        if local < x[i]:
            i = max(i - 1, 0)
        elif local >= x[i + 1] and i < last:
            i += 1
        d = local - x[i]
        return coef[i] @ (d * d * d, d * d, d, 1.0)

    def _build(self, j: int, c: int, pieces: int) -> tuple[Vec, Vec, float]:
        dur = self.durations[j]
        a, b = dur * c / pieces, dur * (c + 1) / pieces
        n = max(4, int(np.ceil((b - a) / self.step)))
        local = np.linspace(a, b, n + 1)
        table = _columns(self.plan.sample_phase(j, local))
        q = table[:, 2:6]
        flips = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0.0, -1.0, 1.0))
        q[1:] *= flips[:, None]
        # (knots as floats; coefficients (piece, column, power))
        chunk = (local.tolist(), np.ascontiguousarray(
            CubicSpline(local, table, axis=0).c.transpose(1, 2, 0)), (b - a) / n)
        self.evaluations += 1
        self._chunks[(j, c)] = chunk
        while len(self._chunks) > KEPT:
            self._chunks.pop(next(iter(self._chunks)))
        return chunk


def _columns(tab) -> Vec:
    """Position, quaternion, Omega, Omega' of a plan table side by side (n, 12)."""
    return np.hstack([tab.position, tab.quat, tab.omega, tab.domega])
