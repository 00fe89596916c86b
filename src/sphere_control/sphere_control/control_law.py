"""The control laws of Borisov, Kilin, Mamaev (2012) at zero momentum M = 0 (pure numpy).

Symbols (all in body axes unless said otherwise; SI units):

- ``I`` (3, 3) central inertia [kg m^2]; ``D = m R^2`` [kg m^2]; ``R`` radius [m].
- ``gamma`` the upward vertical in body axes [1]; the contact point is -R gamma.
- ``tau`` a common parameter of the plane path r(tau) [m] and the ball curve gamma(tau);
  ``tau_dot``, ``tau_ddot`` its first two time derivatives. With tau = s (arc length) the law
  (5.9) is (4.7).
- ``K`` gyrostatic momentum [N m s]; ``Omega`` body angular velocity [rad/s].

Equations:

- (4.7)/(5.9): K = -tau' [ (I + D E)(gamma_tau x gamma) + (k~_p - k~_b) I gamma ],
  k~_p = (x_tau y_tautau - y_tau x_tautau) / |r_tau|^2,
  k~_b = R^2 (gamma, gamma_tau x gamma_tautau) / |r_tau|^2.
- Lemma 1 (corrected): Omega_gamma = (Omega, gamma) = tau' (k~_p - k~_b), and
  Omega = gamma' x gamma + Omega_gamma gamma.
- (4.6), sign corrected: spin in place Omega = mu gamma0 needs K = -mu I gamma0.
- Tangent alignment (Remark after (4.5)): Q tau_p = tau_b, with tau_p the plane tangent in fixed
  axes and tau_b = d(-R gamma)/ds the trace tangent in body axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sphere_common.rotations import cross

Vec = NDArray[np.float64]
#: E, the 3x3 identity (read-only).
EYE3 = np.eye(3)
EYE3.flags.writeable = False
_Z = np.array([0.0, 0.0, 1.0])


def _dot(a: Vec, b: Vec) -> Vec:
    return np.einsum('ni,ni->n', a, b)


@dataclass(frozen=True)
class RollJets:
    """Everything (5.9) needs at n parameter values, from the jets of both curves.

    :param r: (4, n, 2) plane path jet in tau [m].
    :param g: (4, n, 3) ball curve jet in tau [1].
    :param radius: R [m].
    """

    r: Vec
    g: Vec
    radius: float

    @property
    def curvature_gap(self) -> tuple[Vec, Vec]:
        """k~ = k~_p - k~_b and its tau-derivative, shape (n,) each."""
        r1, r2, r3 = self.r[1], self.r[2], self.r[3]
        g0, g1, g2, g3 = self.g
        sig2 = _dot(r1, r1)
        dsig2 = 2 * _dot(r1, r2)
        cp = r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]
        dcp = r1[:, 0] * r3[:, 1] - r1[:, 1] * r3[:, 0]
        rr = self.radius ** 2
        cb = rr * _dot(g0, cross(g1, g2))
        dcb = rr * _dot(g0, cross(g1, g3))
        k = (cp - cb) / sig2
        dk = (dcp - dcb) / sig2 - (cp - cb) * dsig2 / sig2 ** 2
        return k, dk


def roll_momentum(inertia: Vec, d_mass: float, jets: RollJets, tau_dot: Vec,
                  tau_ddot: Vec) -> tuple[Vec, Vec]:
    """Gyrostatic momentum K(t) of the law (4.7)/(5.9) and its exact time derivative.

    :param inertia: I, (3, 3) [kg m^2].
    :param d_mass: D = m R^2 [kg m^2].
    :param jets: curve jets at the current parameter values.
    :param tau_dot: tau' at those instants, shape (n,).
    :param tau_ddot: tau'' at those instants, shape (n,).
    :returns: K and K', each (n, 3) [N m s] and [N m].
    """
    g0, g1, g2, _ = jets.g
    k, dk = jets.curvature_gap
    a = inertia + d_mass * np.eye(3)
    f = cross(g1, g0) @ a.T + k[:, None] * (g0 @ inertia.T)
    df = cross(g2, g0) @ a.T + dk[:, None] * (g0 @ inertia.T) \
        + k[:, None] * (g1 @ inertia.T)
    momentum = -tau_dot[:, None] * f
    rate = -tau_ddot[:, None] * f - (tau_dot ** 2)[:, None] * df
    return momentum, rate


def roll_angular_velocity(jets: RollJets, tau_dot: Vec, tau_ddot: Vec) -> tuple[Vec, Vec]:
    """Body angular velocity Omega = tau' (gamma_tau x gamma + k~ gamma) and Omega'.

    :returns: Omega [rad/s] and Omega' [rad/s^2], each (n, 3).
    """
    g0, g1, g2, _ = jets.g
    k, dk = jets.curvature_gap
    gvec = cross(g1, g0) + k[:, None] * g0
    dgvec = cross(g2, g0) + dk[:, None] * g0 + k[:, None] * g1
    omega = tau_dot[:, None] * gvec
    domega = tau_ddot[:, None] * gvec + (tau_dot ** 2)[:, None] * dgvec
    return omega, domega


def aligned_rotation(r1: Vec, gamma: Vec, gamma1: Vec) -> Vec:
    """Rotation Rq = Q^T (body -> fixed) at which the two curves touch with aligned tangents.

    Q maps the fixed triad (tau_p, z x tau_p, z) to the body triad (tau_b, gamma x tau_b,
    gamma), where tau_p = r_tau / |r_tau| and tau_b = -gamma_tau / |gamma_tau|.

    :param r1: (n, 2) plane tangent r_tau; :param gamma: (n, 3); :param gamma1: (n, 3).
    :returns: (n, 3, 3).
    """
    n = r1.shape[0]
    tp = np.zeros((n, 3))
    tp[:, :2] = r1 / np.linalg.norm(r1, axis=1, keepdims=True)
    tb = -gamma1 / np.linalg.norm(gamma1, axis=1, keepdims=True)
    fixed = np.stack([tp, cross(_Z, tp), np.broadcast_to(_Z, (n, 3))], axis=2)
    body = np.stack([tb, cross(gamma, tb), gamma], axis=2)
    return fixed @ np.swapaxes(body, 1, 2)


def spin_momentum(inertia: Vec, gamma0: Vec, mu: Vec, mu_dot: Vec) -> tuple[Vec, Vec]:
    """(4.6) with the corrected sign: K = -mu I gamma0 for Omega = mu gamma0, and K'.

    :param gamma0: (3,) contact direction during the spin.
    :param mu: spin rate about the vertical [rad/s], (n,); :param mu_dot: its derivative.
    :returns: K, K' each (n, 3).
    """
    ig = inertia @ gamma0
    return -mu[:, None] * ig, -mu_dot[:, None] * ig


def contact_matrix(inertia: Vec, d_mass: float, gamma: Vec) -> Vec:
    """A(gamma) = I + D (E - gamma gamma^T) (2.6), for gamma (3,) or (n, 3)."""
    gamma = np.asarray(gamma, dtype=float)
    outer = gamma[:, None] * gamma[None, :] if gamma.ndim == 1 else \
        np.einsum('...i,...j->...ij', gamma, gamma)
    return inertia + d_mass * (EYE3 - outer)
