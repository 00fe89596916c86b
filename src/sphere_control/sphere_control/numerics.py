"""Small numerical pieces the planner uses in more than one place (pure; numba).

- :data:`TINY`: a coefficient whose magnitude is below it is treated as zero (it would overflow
  a division), the one such threshold of the planner.
- :func:`smallest_positive_root` (compiled, callable from compiled code) and
  :func:`smallest_positive_roots` (element-wise): the smallest x > 0 with a x^2 + b x + c = 0,
  by the cancellation-free form q = -(b + sign(b) sqrt(b^2 - 4 a c)) / 2, x = q / a and
  x = c / q. The textbook (-b +- sqrt(b^2 - 4 a c)) / 2a loses every digit of the small root
  when |a c| << b^2: a plan cruising at its rotor-speed limit has a ~ 1e-15 next to b ~ 40,
  where it reported a voltage bound 20 % too tight.
"""

from __future__ import annotations

import math

from numba import njit, vectorize
import numpy as np
from numpy.typing import ArrayLike, NDArray

Vec = NDArray[np.float64]

#: Magnitudes below this count as zero where a quantity divides [same unit as the quantity].
TINY = 1e-300


@njit(cache=True)
def smallest_positive_root(a: float, b: float, c: float) -> float:
    """Return the smallest x > 0 with a x^2 + b x + c = 0, or inf when there is none.

    a = 0 (or below :data:`TINY`) is the linear equation b x + c = 0.
    """
    if abs(a) < TINY:
        if abs(b) < TINY:
            return math.inf
        x = -c / b
        return x if x > 0 else math.inf
    disc = b * b - 4.0 * a * c
    if disc < 0:
        return math.inf
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    best = math.inf
    r1 = q / a
    if r1 > 0:
        best = r1
    if q != 0:
        r2 = c / q
        if 0 < r2 < best:
            best = r2
    return best


@vectorize(['float64(float64, float64, float64)'], cache=True)
def _roots(a: float, b: float, c: float) -> float:
    return smallest_positive_root(a, b, c)


def smallest_positive_roots(a: ArrayLike, b: ArrayLike, c: ArrayLike) -> Vec:
    """Return :func:`smallest_positive_root` element-wise (arrays broadcast)."""
    return np.asarray(_roots(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                             np.asarray(c, dtype=float)), dtype=float)
