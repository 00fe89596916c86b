"""Rotations: single and batch paths agree, round trips, and the hard cases of each branch."""

import numpy as np

from sphere_common.rotations import angle_between, matrix_to_quat, quat_multiply
from sphere_common.rotations import quat_to_matrix, quat_to_rotvec, rotvec_to_quat

RNG = np.random.default_rng(41)


def _quats(n):
    q = RNG.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    # each branch of matrix_to_quat: near-identity and half turns about each axis
    special = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                        [1e-9, 1, 1e-9, 0], [0.7, 0.7, 1e-12, 0], [1, 1e-17, 0, 0]], float)
    special /= np.linalg.norm(special, axis=1, keepdims=True)
    return np.vstack([q, special])


def test_single_rotations_are_the_batch_ones_to_round_off():
    """The scalar path of one rotation and the vectorised path of many give the same numbers."""
    qs = _quats(300)
    batch_m = quat_to_matrix(qs)
    batch_q = matrix_to_quat(batch_m)
    prod = quat_multiply(qs, qs[::-1])
    theta = RNG.normal(size=(qs.shape[0], 3)) * np.logspace(-9, 0.5, qs.shape[0])[:, None]
    batch_r = rotvec_to_quat(theta)
    for k, q in enumerate(qs):
        np.testing.assert_array_equal(quat_to_matrix(q), batch_m[k])
        np.testing.assert_allclose(matrix_to_quat(batch_m[k]), batch_q[k], rtol=0, atol=4e-16)
        np.testing.assert_array_equal(quat_multiply(q, qs[::-1][k]), prod[k])
        np.testing.assert_allclose(rotvec_to_quat(theta[k]), batch_r[k], rtol=0, atol=4e-16)


def test_round_trips_of_every_conversion():
    for q in _quats(200):
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-15)
        np.testing.assert_allclose(rotvec_to_quat(quat_to_rotvec(q)) * np.sign(q[0] or 1), q,
                                   atol=1e-15)
        assert angle_between(q, q) < 1e-7
        m = quat_to_matrix(q)
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    # the logarithm is exact down to the smallest angles: 2 asin(s) for s = 1e-300
    tiny = np.array([1.0, 1e-300, 0.0, 0.0])
    assert quat_to_rotvec(tiny)[0] == 2e-300
    # and a rotation vector of angle pi maps to a quaternion with w = 0
    assert abs(rotvec_to_quat(np.array([0.0, 0.0, np.pi]))[0]) < 1e-16
