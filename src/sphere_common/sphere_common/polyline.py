"""The nearest point of a plane polyline (pure numpy).

One projection for every place that asks how far a point is from a path: the plot's cross-track
error (sphere_log), the live view's distance to the planned path (sphere_viz) and the harness's
"path from where the ball is now" (sphere_harness).

Each segment a -> b is parametrised as a + u (b - a), u in [0, 1]; a point p projects to
u = clip((p - a) . (b - a) / |b - a|^2, 0, 1). A segment of zero length (two equal consecutive
vertices) projects everything to its vertex (u = 0) instead of dividing by zero.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Pairs of (point, segment) evaluated at once; longer inputs go through in chunks of points,
#: so that memory stays bounded for a long series against a long path [-].
CHUNK_PAIRS = 1 << 20


def nearest_segments(points: ArrayLike, vertices: ArrayLike) -> tuple[NDArray[np.intp],
                                                                      NDArray[np.float64]]:
    """Return, for each point, the index of the nearest segment and the distance to it.

    :param points: (m, 2) points [m].
    :param vertices: (n, 2) polyline, n >= 1 [m]; with one vertex the distance is to it and the
        index 0.
    :return: segment index i (the segment vertices[i] -> vertices[i + 1]; the first of equally
        near ones) and the distance [m], each of length m.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(v) == 0:
        raise ValueError('a polyline needs at least one vertex')
    if len(v) == 1:
        return np.zeros(len(p), dtype=np.intp), np.hypot(*(p - v[0]).T)
    a = v[:-1]
    d = v[1:] - a
    length2 = np.einsum('ij,ij->i', d, d)
    safe = np.where(length2 > 0.0, length2, 1.0)
    index = np.empty(len(p), dtype=np.intp)
    dist = np.empty(len(p))
    step = max(1, CHUNK_PAIRS // len(a))
    for lo in range(0, len(p), step):
        q = p[lo:lo + step, None, :]                       # (k, 1, 2)
        u = np.clip(np.einsum('kij,ij->ki', q - a, d) / safe, 0.0, 1.0)
        gap = np.hypot(*np.moveaxis(a + u[..., None] * d - q, -1, 0))   # (k, n - 1)
        index[lo:lo + step] = np.argmin(gap, axis=1)
        dist[lo:lo + step] = gap[np.arange(len(gap)), index[lo:lo + step]]
    return index, dist


def distance(point: ArrayLike, vertices: ArrayLike) -> float:
    """Distance from one point to the polyline [m]."""
    return float(nearest_segments(point, vertices)[1][0])


def ahead_of(point: ArrayLike, vertices: ArrayLike) -> tuple[NDArray[np.float64], float]:
    """Return the polyline from the point nearest ``point`` on, and the distance to it.

    The nearest point of the nearest segment comes first (dropped when it is that segment's
    end vertex, which follows anyway), then the vertices after it.
    """
    p = np.asarray(point, dtype=float)
    pts = np.asarray(vertices, dtype=float)
    index, gap = nearest_segments(p, pts)
    i = int(index[0])
    a, b = pts[i], pts[i + 1]
    d = b - a
    u = float(np.clip((p - a) @ d / (d @ d), 0.0, 1.0))
    return (np.vstack([a + u * d, pts[i + 1:]]) if u < 1.0 else pts[i + 1:]), float(gap[0])
