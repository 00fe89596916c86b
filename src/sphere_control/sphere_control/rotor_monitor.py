"""Is each rotor doing what it is told? Detection of a failed rotor (pure).

A healthy rotor follows its speed setpoints u_k (the commands the planner sent, held between
sends) through a transport delay d and a first-order lag tau (the model of
:mod:`sphere_control.estimation`):

    d omega_k / dt = (u_k(t - d) - omega_k) / tau.

Over the last :data:`WINDOW` seconds, from the speed joint_states reported at the window's
start, the monitor predicts the speed at its end for every response a healthy rotor may have:
tau from the ideal rotor (:data:`TAU_FLOOR`) to ``tau_max``, d from 0 to ``delay_max`` (a grid
of :data:`GRID` x :data:`GRID`; the lag and delay estimated or stated, with a margin). The rotor
is *off* at that sample when the measured change lies outside the predictions' envelope by
more than ``threshold`` (rad/s) and by more than :data:`SHARE` of the largest predicted change:
stuck or holding while told to move, free-running (no torque) while told to move, moving
while told to hold (a jam that stops it), or lagging beyond every response allowed. It is
declared **failed** when it has been off at every sample for :data:`CONFIRM` seconds (at least
:data:`CONFIRM_SAMPLES` samples), so one odd sample is not a failure.

The bound: a failure is declared at most WINDOW + CONFIRM + one joint-state period after the
first sample at which the rotor's speed differs from every healthy response by the threshold
(for a rotor stuck while its commands ramp at r rad/s^2, once r times the time since the fault
exceeds the threshold plus the envelope's width); with the defaults and joint states at 50 Hz,
0.1 + 0.06 + 0.02 = 0.18 s. A rotor that fails while its commands stand still (a rotor stuck at
the speed it is told to hold) cannot be told from a healthy one until its commands move: the
bound counts from then.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]

#: Length of the prediction window [s].
WINDOW = 0.1
#: How long a rotor must be off at every sample to be declared failed [s], and at least how
#: many samples that must be.
CONFIRM = 0.06
CONFIRM_SAMPLES = 3
#: The smallest time constant tried (an ideal rotor) [s].
TAU_FLOOR = 1e-4
#: Grid points per parameter (tau, delay) of the envelope.
GRID = 4
#: An off sample misses the envelope by more than this share of the largest predicted change.
SHARE = 0.25
#: Default bounds of a healthy rotor's lag and delay [s], before the planner has estimated them
TAU_MAX = 0.1
DELAY_MAX = 0.25
#: Default threshold [rad/s]: a healthy rotor's unexplained speed change stays below it (the
#: encoders' noise, the response's error within a window).
THRESHOLD = 10.0


@dataclass(frozen=True)
class RotorFailure:
    """A rotor declared failed.

    :param rotor: 0-based index. :param since: the first sample [s] of the run of off samples.
    :param declared: the sample [s] at which it was declared. :param speed: its measured speed
        then [rad/s]; :param expected: the speed a healthy rotor would have (the envelope's
        middle) [rad/s]; :param why: what it did instead, in words.
    """

    rotor: int
    since: float
    declared: float
    speed: float
    expected: float
    why: str

    def describe(self) -> str:
        """One sentence for the log, /diagnostics and the goal's status."""
        return (f'rotor {self.rotor + 1} failed: {self.why} (measured {self.speed:.1f} rad/s '
                f'where a healthy rotor would be at {self.expected:.1f} rad/s; off since '
                f't = {self.since:.3f} s, declared at {self.declared:.3f} s)')


def _responses(w0: Vec, cmd_t: Vec, cmd_w: Vec, t0: float, t1: float, taus: Vec,
               delays: Vec, held: Vec) -> Vec:
    """Speeds at t1 of first-order rotors at w0 at t0 driven by delayed held setpoints.

    One row per (tau, delay), tau outer, delay inner. ``held``: the setpoint in force before
    the first command of ``cmd_t`` (after the delay). Setpoint u_k is in force from
    cmd_t[k] + d to cmd_t[k + 1] + d; clipped to [t0, t1] that is [a_k, b_k] (empty for most),
    and the lag integrates in closed form:

        omega(t1) = omega0 exp(-(t1 - t0) / tau)
                    + sum_k u_k (exp(-(t1 - b_k) / tau) - exp(-(t1 - a_k) / tau)),

    for every tau and delay at once.
    """
    inv = 1.0 / np.asarray(taus, dtype=float)[:, None, None]           # (taus, 1, 1)
    n = cmd_t.size
    edges = np.empty((len(delays), n + 2))                              # t0, a_k.., t1
    edges[:, 0], edges[:, -1] = t0, t1
    np.clip(cmd_t[None, :] + np.asarray(delays, dtype=float)[:, None], t0, t1,
            out=edges[:, 1:-1])
    decay = np.exp((edges - t1)[None] * inv)                            # (taus, delays, n+2)
    setpoints = np.vstack([held[None], cmd_w])                          # (n + 1, 3)
    out = decay[..., :1] * w0 + np.diff(decay, axis=2) @ setpoints      # (taus, delays, 3)
    return out.reshape(-1, w0.size)


class RotorMonitor:
    """Watch the rotors' measured speeds against their commands (module docstring).

    :param threshold: speed change no healthy rotor leaves unexplained [rad/s].
    :param tau_max: the longest lag a healthy rotor may have [s]; :param delay_max: the
        longest delay [s].
    """

    def __init__(self, threshold: float = THRESHOLD, tau_max: float = TAU_MAX,
                 delay_max: float = DELAY_MAX) -> None:
        self.threshold = float(threshold)
        self.tau_max = float(tau_max)
        self.delay_max = float(delay_max)
        #: per rotor: the time the current run of off samples began (or None), and its length
        self._since: list[float | None] = [None, None, None]
        self._count = [0, 0, 0]
        self.failure: RotorFailure | None = None
        self._grid_key: tuple[float, float] | None = None
        self._grid_values: tuple[Vec, Vec] = (np.zeros(0), np.zeros(0))

    def _grid(self) -> tuple[Vec, Vec]:
        """Return the lags and delays of the envelope (kept until the bounds change)."""
        key = (self.tau_max, self.delay_max)
        if self._grid_key != key:
            self._grid_key = key
            self._grid_values = (
                np.geomspace(TAU_FLOOR, max(self.tau_max, TAU_FLOOR * 1.0001), GRID),
                np.linspace(0.0, self.delay_max, GRID))
        return self._grid_values

    def set_response(self, tau: float, delay: float) -> None:
        """Allow healthy rotors up to these lag and delay (an estimate, with its margin)."""
        self.tau_max, self.delay_max = float(tau), float(delay)

    def reset(self) -> None:
        """Forget the off samples and a declared failure (its settings stay)."""
        self._since, self._count = [None, None, None], [0, 0, 0]
        self.failure = None

    def check(self, sent: Sequence[tuple[float, Vec]], seen: Sequence[tuple[float, Vec]]
              ) -> RotorFailure | None:
        """Judge the latest joint state; return a failure when one is declared now.

        :param sent: (send time, speed setpoints) of the commands, oldest first.
        :param seen: (stamp, measured speeds) of the joint states, oldest first.
        """
        if self.failure is not None or len(seen) < 2 or not sent:
            return None
        t1, w1 = seen[-1]
        t_start = t1 - WINDOW
        # the window starts at the first joint state at or after t1 - WINDOW
        k0 = None
        for k in range(len(seen) - 2, -1, -1):
            if seen[k][0] < t_start - 1e-9:
                break
            k0 = k
        if k0 is None:
            return None
        t0, w0 = seen[k0]
        if t1 - t0 < 0.5 * WINDOW:
            return None
        cmd_t = np.array([s[0] for s in sent])
        if cmd_t[0] > t0 - self.delay_max:       # not enough command history yet
            return None
        cmd_w = np.array([s[1] for s in sent], dtype=float)
        w0 = np.asarray(w0, dtype=float)
        w1 = np.asarray(w1, dtype=float)
        held = cmd_w[0]
        predictions = _responses(w0, cmd_t, cmd_w, t0, t1, *self._grid(), held)
        low, high = predictions.min(axis=0), predictions.max(axis=0)
        change = np.abs(predictions - w0).max(axis=0)
        miss = np.maximum(low - w1, w1 - high)
        off = (miss > self.threshold) & (miss > SHARE * change)
        for k in range(3):
            if not off[k]:
                self._since[k], self._count[k] = None, 0
                continue
            if self._since[k] is None:
                self._since[k] = float(t1)
            self._count[k] += 1
            since = self._since[k]
            assert since is not None
            if self._count[k] >= CONFIRM_SAMPLES and t1 - since >= CONFIRM - 1e-9:
                expected = 0.5 * (low[k] + high[k])
                self.failure = RotorFailure(k, since, float(t1), float(w1[k]),
                                            float(expected), self._why(w0[k], w1[k], low[k],
                                                                       high[k]))
                return self.failure
        return None

    def _why(self, w0: float, w1: float, low: float, high: float) -> str:
        moved = w1 - w0
        expected = 0.5 * (low + high) - w0
        if abs(moved) < 0.1 * self.threshold:
            return 'its speed does not change while it is commanded to'
        if abs(expected) < self.threshold:
            return 'its speed changes while it is commanded to hold it'
        if moved * expected < 0:
            return 'its speed moves away from the commanded one'
        return 'it follows its commands more slowly than any healthy response allowed'
