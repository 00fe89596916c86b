"""What the rotors receive: prescribed speeds, speed setpoints through a servo, or voltages.

Every input is a function of time only; the simulator integrates the dynamics forward from it.

- :class:`HermiteSpeeds`: a timed plan's rotor speeds and their derivatives, joined by cubic
  Hermite interpolation (C1, exact at the samples), so open-loop tracking is limited by the
  integrator rather than by the sampling.
- :class:`CallableSpeeds`: any function t -> (omega, omega').
- :class:`SplineVoltages`: motor voltages from samples by a cubic spline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from sphere_common.errors import SimulationError

Vec = NDArray[np.float64]

#: Relative round-off within which a time is at an input's knot (or kink): a fixed step that
#: ends on the end of a plan or ramp must see the input there, a step that starts there must
#: see the input after it. The one rule for the compiled kernels and the Python steppers.
KNOT_ROUNDOFF = 1e-12


def reached(t: float, knot: float) -> bool:
    """Whether time ``t`` is at or past ``knot``, to round-off (:data:`KNOT_ROUNDOFF`)."""
    return t >= knot - KNOT_ROUNDOFF * max(1.0, abs(knot))


def _check_samples(t: Vec, values: Vec, what: str) -> None:
    if t.ndim != 1 or t.size < 2 or values.shape != (t.size, 3):
        raise SimulationError(f'{what}: need at least two samples of three values')
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(values))):
        raise SimulationError(f'{what}: samples contain NaN or infinite values')
    if np.any(np.diff(t) <= 0):
        raise SimulationError(f'{what}: sample times must increase strictly')


class HermiteSpeeds:
    """Rotor speeds omega(t) from samples of omega and omega' (cubic Hermite)."""

    def __init__(self, t: ArrayLike, omega: ArrayLike, domega: ArrayLike) -> None:
        t, omega, domega = (np.asarray(a, dtype=float) for a in (t, omega, domega))
        _check_samples(t, omega, 'rotor speeds')
        _check_samples(t, domega, 'rotor accelerations')
        self.t_end = float(t[-1])
        self.t_start = float(t[0])
        self.knots, self.values, self.slopes = t, omega, domega
        # (the spline is built when first evaluated: the compiled stepper reads the knots,
        # values and slopes, and the simulator makes one of these per held command)
        self._spline: CubicHermiteSpline | None = None
        self._last = omega[-1].copy()
        self._first = omega[0].copy()

    @classmethod
    def held(cls, w: ArrayLike) -> 'HermiteSpeeds':
        """Constant speeds ``w`` on [0, 1] (a held command; the one check it needs)."""
        w = np.asarray(w, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise SimulationError('rotor speeds: samples contain NaN or infinite values'
                                  if w.shape == (3,) else 'rotor speeds: need three values')
        self = cls.__new__(cls)
        self.t_start, self.t_end = 0.0, 1.0
        self.knots, self.values, self.slopes = np.array([0.0, 1.0]), np.stack([w, w]), \
            np.zeros((2, 3))
        self._spline = None
        self._last, self._first = w.copy(), w.copy()
        return self

    def __call__(self, t: float) -> tuple[Vec, Vec]:
        # Hold outside the samples, but evaluate the end points themselves on the spline:
        # integrators evaluate the right-hand side exactly at the end of the interval.
        if not reached(self.t_end, t):          # past the end, beyond round-off
            return self._last, np.zeros(3)
        if not reached(t, self.t_start):
            return self._first, np.zeros(3)
        if self._spline is None:
            self._spline = CubicHermiteSpline(self.knots, self.values, self.slopes)
            self._deriv = self._spline.derivative()
        return self._spline(t), self._deriv(t)


@dataclass(frozen=True)
class CallableSpeeds:
    """Rotor speeds from any function t -> (omega, omega')."""

    fn: Callable[[float], tuple[Vec, Vec]]

    def __call__(self, t: float) -> tuple[Vec, Vec]:
        return self.fn(t)


class SplineVoltages:
    """Motor voltages u(t) from samples (cubic spline; held at the last value after the end)."""

    def __init__(self, t: ArrayLike, u: ArrayLike) -> None:
        t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
        _check_samples(t, u, 'voltages')
        self.t_end = float(t[-1])
        self._spline = CubicSpline(t, u)
        self.knots, self.values = t, u
        #: piecewise cubic coefficients (4, n - 1, 3), highest power first (scipy's layout)
        self.coefficients = self._spline.c
        self._last = u[-1].copy()

    def __call__(self, t: float) -> Vec:
        return self._spline(t) if reached(self.t_end, t) else self._last
