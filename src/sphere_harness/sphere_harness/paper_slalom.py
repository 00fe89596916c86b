"""The paper's slalom (Sec. 5.2) from its closed form (5.10), for the simulator benchmark.

Computed here from the formulas, independently of the planner: the contact point follows
x = -rho sin(y / nu) with tau(t) = 2 pi n sin^2(pi t / 2) on 0 <= t <= 1, and the gyrostatic
momentum K(t) of (5.10) and its derivative are exact. Rotor speeds omega = N^-T K / i.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ellipeinc

from sphere_common.rotations import matrix_to_quat
from sphere_sim.dynamics import rest_state


def slalom_inputs(robot, n_samples: int, rho: float = 2.0, nu: float = 1.0, n: int = 2):
    """Return t, omega, omega' at n_samples times, the initial state and the exact end point."""
    i1, i2, i3 = robot.inertia
    d, r, ri = robot.D, robot.radius, robot.rotor_inertia
    t = np.linspace(0.0, 1.0, n_samples)
    tau = 2 * np.pi * n * np.sin(np.pi * t / 2) ** 2
    td = 2 * np.pi * n * np.pi / 2 * np.sin(np.pi * t)
    tdd = 2 * np.pi * n * np.pi ** 2 / 2 * np.cos(np.pi * t)
    s = np.sqrt(nu ** 2 + rho ** 2) * ellipeinc(tau, rho ** 2 / (nu ** 2 + rho ** 2))
    den = nu ** 2 + rho ** 2 * np.cos(tau) ** 2
    sd = np.sqrt(den) * td
    f = nu * rho * np.sin(tau) / den
    fd = nu * rho * (np.cos(tau) * den + 2 * rho ** 2 * np.sin(tau) ** 2 * np.cos(tau)) \
        / den ** 2 * td
    dden = -2 * rho ** 2 * np.cos(tau) * np.sin(tau) * td
    sn, cs = np.sin(s / r), np.cos(s / r)
    k = np.stack([td * f * i1 * sn, td * f * i2 * cs, -td * np.sqrt(den) * (i3 + d) / r], 1)
    dk = np.stack([
        i1 * (tdd * f * sn + td * fd * sn + td * f * cs * sd / r),
        i2 * (tdd * f * cs + td * fd * cs - td * f * sn * sd / r),
        -(i3 + d) / r * (tdd * np.sqrt(den) + td * dden / (2 * np.sqrt(den)))], 1)
    n_t = np.asarray(robot.N, dtype=float).T
    w = np.linalg.solve(n_t, k.T).T / ri
    dw = np.linalg.solve(n_t, dk.T).T / ri
    # aligned start: gamma = e2, body e1 along -r_tau(0) = (2, -1) / sqrt(5)
    tp = np.array([-2.0, 1.0, 0.0]) / np.sqrt(5.0)
    rq = np.column_stack([-tp, [0.0, 0.0, 1.0], np.cross(-tp, [0.0, 0.0, 1.0])])
    y0 = rest_state(0.0, 0.0, tuple(matrix_to_quat(rq)))
    y0[12:15] = w[0]
    return t, w, dw, y0, np.array([0.0, 2 * np.pi * n * nu])
