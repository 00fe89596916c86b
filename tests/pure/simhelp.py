"""Drive the simulator's integrator with a plan's rotor speeds (test helper).

The simulator gets only what the rotors would receive: rotor speeds sampled from the plan at
Chebyshev points of short intervals (aligned with the phases, refined where the plan is less
smooth) and joined by the interpolating polynomials. The derivative fed with it is the derivative
of the same polynomial, so rotor momentum and its rate are consistent.
"""

import numpy as np
from numpy.polynomial import chebyshev as cheb

from sphere_common.rotations import quat_multiply
from sphere_sim.dynamics import momentum_fixed, rest_state
from sphere_sim.inputs import CallableSpeeds
from sphere_sim.integrators import integrate_adaptive, Model

DEGREE = 14


class ChebyshevSpeeds:
    """Piecewise Chebyshev interpolant of the plan's rotor speeds, refined adaptively.

    Intervals start as the phases cut in 16 (or at the knots of a time-optimal law) and are
    halved until the interpolant agrees with
    the plan at test points between its nodes to ``tol`` (relative to the peak speed).
    """

    def __init__(self, plan, tol=1e-12, max_levels=20):
        x = np.cos(np.pi * (np.arange(DEGREE + 1) + 0.5) / (DEGREE + 1))
        probe = np.linspace(-0.97, 0.97, 9)
        todo = []
        for start, phase in zip(plan.starts, plan.phases):
            knots = getattr(phase.profile, 't', None)
            if knots is not None:   # a time-optimal law: quintic between its knots
                edges = start + np.asarray(knots) * phase.duration / phase.profile.duration
            else:
                edges = np.linspace(start, start + phase.duration, 17)
            todo += list(zip(edges[:-1], edges[1:]))
        peak_w = np.abs(plan.sample(np.linspace(0, plan.duration, 2001)).rotor_speed).max()
        done = []
        for _ in range(max_levels):
            if not todo:
                break
            a, b = np.array(todo).T
            nodes = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * x[None]
            tests = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * probe[None]
            both = plan.sample(np.concatenate([nodes.ravel(), tests.ravel()])).rotor_speed
            w = both[:nodes.size].reshape(a.size, DEGREE + 1, 3)
            exact = both[nodes.size:].reshape(a.size, probe.size, 3)
            todo = []
            for k in range(a.size):
                coef = cheb.chebfit(x, w[k], DEGREE)
                err = np.abs(cheb.chebval(probe, coef).T - exact[k]).max() / peak_w
                if err <= tol or _ == max_levels - 1:
                    done.append((a[k], b[k], coef))
                else:
                    mid = 0.5 * (a[k] + b[k])
                    todo += [(a[k], mid), (mid, b[k])]
        done.sort(key=lambda item: item[0])
        self.edges = np.array([d[0] for d in done] + [done[-1][1]])
        self.coef = [d[2] for d in done]
        self.dcoef = [cheb.chebder(c) for c in self.coef]

    def __call__(self, t):
        k = int(np.clip(np.searchsorted(self.edges, t, side='right') - 1, 0,
                        self.edges.size - 2))
        a, b = self.edges[k], self.edges[k + 1]
        x = (2 * t - a - b) / (b - a)
        return cheb.chebval(x, self.coef[k]), cheb.chebval(x, self.dcoef[k]) * 2 / (b - a)


def simulate_plan(plan, true_robot=None, samples=2001, rtol=1e-13, floor=None):
    """Integrate the full dynamics driven by the plan; return (plan table, trajectory, M)."""
    true_robot = true_robot or plan.robot
    t = np.linspace(0.0, plan.duration, samples)
    tab = plan.sample(t)
    kwargs = {} if floor is None else {'floor': floor}
    model = Model(true_robot, mode='speed', speeds=CallableSpeeds(ChebyshevSpeeds(plan)),
                  **kwargs)
    y0 = rest_state(tab.position[0, 0], tab.position[0, 1], tuple(tab.quat[0]))
    traj = integrate_adaptive(model, y0, t, rtol=rtol, atol=rtol * 1e-2)
    moment = np.array([momentum_fixed(true_robot, y) for y in traj.y])
    return tab, traj, moment


def quat_distance(q1, q2):
    """Rotation angle between orientations given as quaternions (n, 4) [rad]."""
    conj = np.asarray(q1) * np.array([1.0, -1.0, -1.0, -1.0])
    rel = quat_multiply(conj, q2)
    return 2 * np.arctan2(np.linalg.norm(rel[:, 1:], axis=1), np.abs(rel[:, 0]))
