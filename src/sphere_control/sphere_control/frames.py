"""Goals in any frame tf can resolve: the latest transforms of /tf and /tf_static, composed (pure).

A tf tree gives every frame at most one parent; a message on /tf or /tf_static sets the
transform of ``child`` in ``parent`` (a translation t and a unit quaternion q: a point p of the
child is q p q* + t in the parent). :class:`TransformTree` keeps the latest of each and composes
the chain between two frames through their nearest common ancestor, either way up or down the
tree. There is no interpolation in time: a goal is transformed once, when it arrives, by the
transforms known then (a static ``map -> odom``, or a localisation's latest), as Nav2's
controller takes a path in its global frame.

A goal path lies on the floor: the transform into the odometry frame must keep the vertical
(a frame tilted against ``odom`` is refused); the points' x, y are transformed and the final
orientation turns with the frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import PlanningError
from sphere_common.rotations import quat_multiply, quat_to_matrix

if TYPE_CHECKING:
    from sphere_control.goal_executor import GoalPath

Vec = NDArray[np.float64]


class MissingTransform(PlanningError):
    """No chain of transforms joins two frames (yet)."""


#: Largest tilt of a goal's frame against the odometry frame's vertical [rad].
MAX_TILT = 1e-6


@dataclass(frozen=True)
class Transform:
    """A child frame's pose in its parent: p_parent = R(q) p_child + t."""

    t: Vec
    q: Vec

    def then(self, inner: 'Transform') -> 'Transform':
        """Return self o inner (inner's child in self's parent)."""
        return Transform(self.t + quat_to_matrix(self.q) @ inner.t, quat_multiply(self.q, inner.q))

    def inverse(self) -> 'Transform':
        conj = self.q * np.array([1.0, -1.0, -1.0, -1.0])
        return Transform(-(quat_to_matrix(conj) @ self.t), conj)


IDENTITY = Transform(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


class TransformTree:
    """The latest transform of each child frame in its parent, from /tf and /tf_static."""

    def __init__(self) -> None:
        #: child -> (parent, its transform in the parent)
        self.edges: dict[str, tuple[str, Transform]] = {}

    def put(self, parent: str, child: str, translation, quat) -> None:
        """Take one transform; a bad one (not finite, a zero or loop) raises PlanningError."""
        t, q = np.asarray(translation, dtype=float), np.asarray(quat, dtype=float)
        norm = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
        if not parent or not child or parent == child or t.shape != (3,) \
                or not np.all(np.isfinite(t)) or not np.isfinite(norm) or norm < 0.5:
            raise PlanningError(f'transform {parent!r} -> {child!r} dropped: not a finite '
                                f'transform between two frames')
        if child in self._ancestors(parent):
            raise PlanningError(f'transform {parent!r} -> {child!r} dropped: it would close a '
                                f'loop in the tf tree')
        self.edges[child] = (parent, Transform(t, q / norm))

    def _ancestors(self, frame: str) -> list[str]:
        """``frame`` and its parents up to the root."""
        chain = [frame]
        while chain[-1] in self.edges and len(chain) <= len(self.edges):
            chain.append(self.edges[chain[-1]][0])
        return chain

    def _to_ancestor(self, frame: str, ancestor: str) -> Transform:
        """Return ``frame``'s pose in its ancestor ``ancestor``."""
        out = IDENTITY
        while frame != ancestor:
            parent, edge = self.edges[frame]
            out = edge.then(out)
            frame = parent
        return out

    def lookup(self, target: str, source: str) -> Transform:
        """Return ``source``'s pose in ``target`` (p_target = R p_source + t).

        :raises MissingTransform: naming the frames when no chain of transforms joins them.
        """
        if target == source:
            return IDENTITY
        up_source, up_target = self._ancestors(source), self._ancestors(target)
        common = next((f for f in up_source if f in up_target), None)
        if common is None:
            known = sorted(set(self.edges) | {p for p, _ in self.edges.values()})
            raise MissingTransform(
                f'no transform from frame {source!r} to {target!r} on /tf or /tf_static '
                f'(frames known: {", ".join(known) if known else "none"}): publish '
                f'{target!r} -> {source!r} (or a chain of transforms joining them)')
        return self._to_ancestor(target, common).inverse().then(
            self._to_ancestor(source, common))

    def goal_in(self, goal: 'GoalPath', target: str) -> 'GoalPath':
        """Return ``goal`` transformed into frame ``target`` (its given frame kept).

        :raises MissingTransform: no transform joins the frames.
        :raises PlanningError: the goal's frame is tilted against ``target``.
        """
        pose = self.lookup(target, goal.frame_id)
        rot = quat_to_matrix(pose.q)
        tilt = float(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))
        if tilt > MAX_TILT:
            raise PlanningError(f'frame {goal.frame_id!r} is tilted {np.degrees(tilt):.3g} '
                                f'degrees against {target!r}: a path on the floor cannot be '
                                'taken from it')
        pts = goal.points @ rot[:2, :2].T + pose.t[:2]
        quat = None if goal.last_quat is None else quat_multiply(pose.q, goal.last_quat)
        return replace(goal, frame_id=target, points=pts, last_quat=quat,
                       given_frame=goal.given_frame or goal.frame_id)
