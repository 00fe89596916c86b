"""Laws of motion along a phase and the shortest duration that respects the limits.

A phase runs a parameter p (tau for a roll, the heading angle for a spin) from 0 to p_end
through a fixed-shape profile sigma(u), u = (t - t0) / T in [0, 1], sigma(0) = 0,
sigma(1) = 1, sigma'(0) = sigma'(1) = 0 (condition (4.10): at rest at both ends):

- ``sin2``: sigma = sin^2(pi u / 2), the paper's (5.4) and (5.11); sigma'' != 0 at the ends,
  so rotor accelerations, and voltages, jump there.
- ``cycloidal``: sigma = u - sin(2 pi u) / (2 pi); sigma' and sigma'' vanish at both ends, so
  rotor speeds and motor voltages both start and end at zero without a jump (the default).

Scaling time by T divides rotor speeds by T and accelerations by T^2, so every limit gives a
closed-form lower bound on T (:func:`min_duration`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sphere_control.numerics import smallest_positive_roots

Vec = NDArray[np.float64]

PROFILES = ('topp', 'cycloidal', 'sin2')

#: Relative margin added to each minimum duration, so limits also hold between the samples
#: that the minimum was computed on.
DURATION_MARGIN = 1e-3


@dataclass(frozen=True)
class Profile:
    """A normalised law of motion sigma(u) on [0, 1].

    :param name: one of :data:`PROFILES`.
    """

    name: str = 'cycloidal'

    def __post_init__(self) -> None:
        if self.name not in PROFILES or self.name == 'topp':
            raise ValueError(f'unknown profile {self.name!r}; use one of {PROFILES[1:]} (topp is '
                             'sphere_control.speed_law)')

    def __call__(self, u: Vec) -> tuple[Vec, Vec, Vec]:
        """sigma, sigma', sigma'' at u (clipped to [0, 1])."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if self.name == 'sin2':
            return (np.sin(0.5 * np.pi * u) ** 2, 0.5 * np.pi * np.sin(np.pi * u),
                    0.5 * np.pi ** 2 * np.cos(np.pi * u))
        two_pi = 2 * np.pi
        return (u - np.sin(two_pi * u) / two_pi, 1 - np.cos(two_pi * u),
                two_pi * np.sin(two_pi * u))

    def law(self, t: Vec, duration: float, p_end: float) -> tuple[Vec, Vec, Vec]:
        """p(t), p'(t), p''(t) for a phase of ``duration`` starting at t = 0."""
        sig, dsig, ddsig = self(np.asarray(t, dtype=float) / duration)
        return p_end * sig, p_end * dsig / duration, p_end * ddsig / duration ** 2


def first_crossing(a: Vec, b: Vec, limit: float) -> float:
    """Largest x such that |a x^2 + b x| <= limit for all x in [0, x] and every element.

    Used with x = 1 / T: a quantity that is a / T^2 + b / T at unit-duration coefficients a, b.
    The roots of a x^2 + b x -+ limit = 0 by
    :func:`sphere_control.numerics.smallest_positive_roots` (cancellation-free).
    """
    a = np.ravel(np.asarray(a, dtype=float))
    b = np.ravel(np.asarray(b, dtype=float))
    roots = [smallest_positive_roots(a, b, -sign * limit) for sign in (1.0, -1.0)]
    return float(min(r.min(initial=np.inf) for r in roots))


@dataclass(frozen=True)
class DurationBound:
    """The shortest duration of a phase and the limit that sets it.

    :param duration: shortest feasible duration [s] (margin included).
    :param limit: name of the binding limit.
    """

    duration: float
    limit: str


def min_duration(rotor_speed: Vec, volt_a: Vec, volt_b: Vec, ball_speed: Vec,
                 rotor_limit: float, volt_limit: float, speed_limit: float) -> DurationBound:
    """Shortest duration from unit-duration samples of a phase.

    :param rotor_speed: rotor speeds at T = 1 [rad/s] (scale as 1 / T).
    :param volt_a: voltage terms that scale as 1 / T^2 [V].
    :param volt_b: voltage terms that scale as 1 / T [V].
    :param ball_speed: ball centre speed at T = 1 [m/s] (scales as 1 / T).
    :param rotor_limit: [rad/s]; :param volt_limit: [V]; :param speed_limit: [m/s], 0 = none.
    """
    bounds = [(float(np.max(np.abs(rotor_speed), initial=0.0)) / rotor_limit,
               'rotor speed limit')]
    x = first_crossing(volt_a, volt_b, volt_limit)
    bounds.append((0.0 if not np.isfinite(x) else 1.0 / x, 'voltage limit'))
    if speed_limit > 0:
        bounds.append((float(np.max(np.abs(ball_speed), initial=0.0)) / speed_limit,
                       'ball speed limit'))
    duration, limit = max(bounds, key=lambda item: item[0])
    return DurationBound(duration * (1.0 + DURATION_MARGIN), limit)
