"""Rotations as unit quaternions and matrices (pure numpy, vectorised over leading axes).

A single quaternion, vector or matrix (no leading axes) takes a scalar path with the same
formulas: the closed loop's 100 Hz tick calls these on one rotation at a time, where numpy's
per-call overhead was most of their cost (the batch and single results agree to round-off,
checked by a test).

Convention (docs/model.md, "Frames and conventions"): ``Q = [alpha | beta | gamma]`` maps
fixed components to body components. The quaternion ``q = (w, x, y, z)`` used in files and in
``nav_msgs/Odometry`` is the rotation taking body components to fixed components, so its matrix
is ``Q^T``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sphere_common.errors import SphereError

Vec = NDArray[np.float64]

#: A quaternion read from a file or a message may be off unit length by this much.
QUAT_NORM_TOL = 1e-6
#: Below this sin(angle / 2) the SO(3) logarithm takes its first-order form (exact there).
SMALL_SINE = 1e-15


def cross(a: Vec, b: Vec) -> Vec:
    """Return a x b for arrays of shape (..., 3) (broadcast).

    Np.cross without its per-call overhead, which dominated planning many short phases.
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    x, y, z = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    out = np.empty(np.broadcast_shapes(x.shape, y.shape, z.shape) + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


def quat_to_matrix(q: ArrayLike) -> Vec:
    """Rotation matrix of unit quaternion(s) ``(w, x, y, z)``, shape (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        w, x, y, z = q.tolist()
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(m: ArrayLike) -> Vec:
    """Return unit quaternion(s) ``(w, x, y, z)`` with ``w >= 0`` of rotation matrices (..., 3, 3).

    Uses the numerically stable branch on the largest of the four candidates.
    """
    m = np.asarray(m, dtype=float)
    if m.shape == (3, 3):
        return _matrix_to_quat_single(m.tolist())
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pick = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    for k in range(4):
        sel = pick == k
        if not np.any(sel):
            continue
        a = m[sel]
        if k == 0:
            t = np.sqrt(1.0 + tr[sel]) * 2
            q[sel] = np.stack([0.25 * t, (a[:, 2, 1] - a[:, 1, 2]) / t,
                               (a[:, 0, 2] - a[:, 2, 0]) / t, (a[:, 1, 0] - a[:, 0, 1]) / t], 1)
        elif k == 1:
            t = np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / t, 0.25 * t,
                               (a[:, 0, 1] + a[:, 1, 0]) / t, (a[:, 0, 2] + a[:, 2, 0]) / t], 1)
        elif k == 2:
            t = np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2]) * 2
            q[sel] = np.stack([(a[:, 0, 2] - a[:, 2, 0]) / t, (a[:, 0, 1] + a[:, 1, 0]) / t,
                               0.25 * t, (a[:, 1, 2] + a[:, 2, 1]) / t], 1)
        else:
            t = np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1]) * 2
            q[sel] = np.stack([(a[:, 1, 0] - a[:, 0, 1]) / t, (a[:, 0, 2] + a[:, 2, 0]) / t,
                               (a[:, 1, 2] + a[:, 2, 1]) / t, 0.25 * t], 1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1.0
    return q.reshape(shape + (4,))


def _matrix_to_quat_single(m: list) -> Vec:
    """:func:`matrix_to_quat` of one matrix (nested lists), the same branches and formulas."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    tr = m00 + m11 + m22
    cand = [tr, m00, m11, m22]
    k = cand.index(max(cand))
    if k == 0:
        t = math.sqrt(1.0 + tr) * 2
        q = [0.25 * t, (m21 - m12) / t, (m02 - m20) / t, (m10 - m01) / t]
    elif k == 1:
        t = math.sqrt(1.0 + m00 - m11 - m22) * 2
        q = [(m21 - m12) / t, 0.25 * t, (m01 + m10) / t, (m02 + m20) / t]
    elif k == 2:
        t = math.sqrt(1.0 + m11 - m00 - m22) * 2
        q = [(m02 - m20) / t, (m01 + m10) / t, 0.25 * t, (m12 + m21) / t]
    else:
        t = math.sqrt(1.0 + m22 - m00 - m11) * 2
        q = [(m10 - m01) / t, (m02 + m20) / t, (m12 + m21) / t, 0.25 * t]
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[0] < 0 else 1.0
    return np.array([sign * c / norm for c in q])


def quat_multiply(p: ArrayLike, q: ArrayLike) -> Vec:
    """Hamilton product p q of quaternions (..., 4)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    if p.ndim == 1 and q.ndim == 1:
        pw, px, py, pz = p.tolist()
        qw, qx, qy, qz = q.tolist()
        return np.array([pw * qw - px * qx - py * qy - pz * qz,
                         pw * qx + px * qw + py * qz - pz * qy,
                         pw * qy - px * qz + py * qw + pz * qx,
                         pw * qz + px * qy - py * qx + pz * qw])
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def quat_to_rotvec(q: ArrayLike) -> Vec:
    """Return the rotation vector (angle times unit axis, in [0, pi]) of unit quaternion ``q``.

    The SO(3) logarithm: q and -q give the same vector; exact down to the smallest angles.
    """
    w, x, y, z = np.asarray(q, dtype=float).tolist()
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < SMALL_SINE:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])  # 2 atan2(s, w) / s -> 2 / w = 2
    k = 2.0 * math.atan2(s, w) / s
    return np.array([k * x, k * y, k * z])


def rotvec_to_quat(theta: ArrayLike) -> Vec:
    """Quaternion of the rotation by |theta| about theta/|theta|, for theta (..., 3)."""
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 1:
        tx, ty, tz = theta.tolist()
        angle = math.sqrt(tx * tx + ty * ty + tz * tz)
        k = 0.5 - angle ** 2 / 48.0 + angle ** 4 / 3840.0 if angle < 1e-4 \
            else math.sin(0.5 * angle) / angle
        return np.array([math.cos(0.5 * angle), k * tx, k * ty, k * tz])
    angle = np.linalg.norm(theta, axis=-1)
    half = 0.5 * angle
    # sin(half)/angle, written so that it stays exact for tiny angles.
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    k = np.where(small, 0.5 - angle ** 2 / 48.0 + angle ** 4 / 3840.0, np.sin(half) / safe)
    return np.concatenate([np.cos(half)[..., None], k[..., None] * theta], axis=-1)


def rot_z(angle: ArrayLike) -> Vec:
    """Rotation matrix about the fixed vertical z by ``angle`` [rad], shape (..., 3, 3)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out


def parse_quaternion(q: ArrayLike, what: str = 'quaternion') -> Vec:
    """Validate a quaternion ``(w, x, y, z)`` given by a user and return it normalised.

    :raises SphereError: when it has the wrong size, is not finite or is not unit within
        :data:`QUAT_NORM_TOL`.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise SphereError(f'{what} must have 4 components w,x,y,z, got {q.size}')
    text = '(' + ', '.join(f'{float(v):.9g}' for v in q) + ')'
    if not np.all(np.isfinite(q)):
        raise SphereError(f'{what} has a NaN or infinite component: {text}')
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        raise SphereError(f'{what} {text} is not a unit quaternion: its norm is {norm:.9g}, '
                          f'{abs(norm - 1.0):.3g} from 1 (at most {QUAT_NORM_TOL:g} is '
                          'normalised)')
    return q / norm


def wrap_angle(angle: ArrayLike) -> Vec:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def angle_between(p: ArrayLike, q: ArrayLike) -> float:
    """Return the angle [rad] of the rotation taking orientation ``p`` to ``q``.

    Unit quaternions (w, x, y, z); q and -q are the same orientation. The angle is in [0, pi].
    """
    rel = quat_multiply(np.asarray(p, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0]), q)
    return 2.0 * float(np.arctan2(np.linalg.norm(rel[1:]), abs(rel[0])))
