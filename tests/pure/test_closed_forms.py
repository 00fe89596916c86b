"""The generic law (4.7)/(5.9) against the paper's closed forms (5.5) and (5.10)."""

import numpy as np
import pytest

from sphere_control.planning import plan_example

T = np.linspace(0.0, 1.0, 401)


def test_circle_matches_closed_form_5_5(paper_robot):
    """K(t) of the generic law equals (5.5) for the full circle, rho = 1/2, s_max = pi."""
    tab = plan_example('circle', paper_robot).sample(T)
    i1, i2, i3 = paper_robot.inertia
    d, r, rho, smax = paper_robot.D, paper_robot.radius, 0.5, np.pi
    s = smax * np.sin(np.pi * T / 2) ** 2
    k = -(smax * np.pi / 2) * np.sin(np.pi * T)[:, None] * np.stack(
        [i1 / rho * np.sin(s / r), i2 / rho * np.cos(s / r), (i3 + d) / r + 0 * s], 1)
    np.testing.assert_allclose(tab.momentum, k, rtol=0, atol=1e-9 * np.abs(k).max())


def test_slalom_matches_closed_form_5_10(paper_robot):
    """K(t) of the generic law equals (5.10) for the slalom rho = 2, nu = 1, N = 2."""
    from scipy.special import ellipeinc
    tab = plan_example('slalom', paper_robot).sample(T)
    i1, i2, i3 = paper_robot.inertia
    d, r, rho, nu, n = paper_robot.D, paper_robot.radius, 2.0, 1.0, 2
    tau = 2 * np.pi * n * np.sin(np.pi * T / 2) ** 2
    tau_dot = 2 * np.pi * n * np.pi / 2 * np.sin(np.pi * T)
    s = np.sqrt(nu ** 2 + rho ** 2) * ellipeinc(tau, rho ** 2 / (nu ** 2 + rho ** 2))
    den = nu ** 2 + rho ** 2 * np.cos(tau) ** 2
    f = nu * rho * np.sin(tau) / den
    k = tau_dot[:, None] * np.stack([f * i1 * np.sin(s / r), f * i2 * np.cos(s / r),
                                     -np.sqrt(den) * (i3 + d) / r], 1)
    np.testing.assert_allclose(tab.momentum, k, rtol=0, atol=1e-9 * np.abs(k).max())


@pytest.mark.parametrize('name', ['circle', 'slalom'])
def test_momentum_rate_is_exact_derivative(paper_robot, name):
    """Check dK of the plan against a high-order central difference of K (1e-7 relative)."""
    plan = plan_example(name, paper_robot)
    h = 1e-4
    t = np.linspace(0.05, 0.95, 37)
    k = [plan.sample(t + j * h).momentum for j in (-2, -1, 1, 2)]
    fd = (k[0] - 8 * k[1] + 8 * k[2] - k[3]) / (12 * h)
    dk = plan.sample(t).dmomentum
    np.testing.assert_allclose(dk, fd, rtol=0, atol=1e-7 * np.abs(dk).max())


def test_circle_is_the_paper_path(paper_robot):
    """The circle example traces (5.2): r(s) = (-rho sin(s/rho), rho cos(s/rho))."""
    tab = plan_example('circle', paper_robot).sample(T)
    s = np.pi * np.sin(np.pi * T / 2) ** 2
    expected = np.stack([-0.5 * np.sin(s / 0.5), 0.5 * np.cos(s / 0.5)], 1)
    np.testing.assert_allclose(tab.position, expected, rtol=0, atol=1e-12)
