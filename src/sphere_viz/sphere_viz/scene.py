"""The live 3D scene of the ball, its plan and its rotors, as Foxglove messages (pure).

What the bridge draws, described here in the JSON form of Foxglove's well-known schemas (plain
dicts; :mod:`sphere_viz.typed` turns them into the SDK's typed messages, which the bridge sends
protobuf encoded on the SDK's typed channels):

- ``foxglove.FrameTransform`` ``odom`` -> ``base_link``: the ball centre (x, y, R) and the
  shell's orientation from the odometry, so whatever is drawn in ``base_link`` turns with the
  ball;
- ``foxglove.SceneUpdate`` of the ball (entity ``ball``, in ``base_link``): a translucent sphere
  of radius R, the body axes e1, e2, e3 as red, green and blue arrows (the rotation is visible
  on a sphere that looks the same from every side), and the three rotor axes n_k with a bar
  along each whose length and colour are the rotor speed relative to its limit
  (|omega_k| / omega_max; the bar points along +n_k for a positive speed);
- ``foxglove.SceneUpdate`` of the floor (in the odometry frame): the contact point's trace,
  in entities ``trace/0``, ``trace/1``, ... of :data:`TRACE_CHUNK` points each (an update sends
  only the chunk that grew, a full one every chunk; chunks that fall out of ``trace_length``
  are deleted), and the planned path (entity ``planned_path``), both at z = 0;
- two plain JSON channels for the plots: the tracking error (from the contact point to where
  the plan has it at the odometry's stamp; the distance to the planned path when the plan's
  poses carry no times) and the rotor speeds and voltages with their limits.

Times are integer nanoseconds of the odometry's clock (sim time on a simulated robot).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from sphere_common import polyline

Vec = NDArray[np.float64]

#: Topics of the derived channels.
TRANSFORM_TOPIC = '/sphere_bridge/transforms'
BALL_TOPIC = '/sphere_bridge/scene'
FLOOR_TOPIC = '/sphere_bridge/floor'
TRACKING_TOPIC = '/sphere_bridge/tracking'
ROTORS_TOPIC = '/sphere_bridge/rotors'
#: How long after a plan's start the plan before it still counts for the cross track [s]
SWITCH_SLIP = 1.0

BODY_AXIS_COLOURS = ((0.9, 0.15, 0.15), (0.15, 0.75, 0.15), (0.2, 0.35, 0.95))
ROTOR_AXIS_COLOUR = (0.55, 0.55, 0.6, 1.0)
BALL_COLOUR = (0.35, 0.6, 0.9, 0.25)
TRACE_COLOUR = (0.95, 0.55, 0.1, 1.0)
PLAN_COLOUR = (0.3, 0.85, 0.95, 0.8)
#: The primitive lists of a foxglove.SceneEntity.
PRIMITIVE_KINDS = ('arrows', 'cubes', 'spheres', 'cylinders', 'lines', 'triangles', 'texts',
                   'models')
#: Trace points per floor entity: the floor's updates cost what one chunk costs.
TRACE_CHUNK = 250


@dataclass(frozen=True)
class RobotLook:
    """What the scene needs of the robot.

    :param radius: R [m].
    :param rotor_axes: rows n_k, unit, in body axes [1].
    :param rotor_speed_limit: omega_max [rad/s].
    :param voltage_limit: U_max [V].
    """

    radius: float
    rotor_axes: tuple[tuple[float, float, float], ...]
    rotor_speed_limit: float
    voltage_limit: float


def stamp(t_ns: int) -> dict[str, int]:
    """Foxglove Time {sec, nsec} of integer nanoseconds (t_ns >= 0)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def vector(v: Sequence[float]) -> dict[str, float]:
    return {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}


def quaternion(q_wxyz: Sequence[float]) -> dict[str, float]:
    """Foxglove Quaternion {x, y, z, w} of a (w, x, y, z) quaternion."""
    return {'x': float(q_wxyz[1]), 'y': float(q_wxyz[2]), 'z': float(q_wxyz[3]),
            'w': float(q_wxyz[0])}


def colour(rgba: Sequence[float]) -> dict[str, float]:
    return {'r': float(rgba[0]), 'g': float(rgba[1]), 'b': float(rgba[2]),
            'a': float(rgba[3]) if len(rgba) > 3 else 1.0}


def pose(position: Sequence[float] = (0.0, 0.0, 0.0),
         q_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> dict[str, Any]:
    return {'position': vector(position), 'orientation': quaternion(q_wxyz)}


def x_to(direction: Sequence[float]) -> Vec:
    """Return the unit quaternion (w, x, y, z) that turns +x onto the unit vector ``direction``.

    Foxglove's arrows and the bars here point along their pose's +x.
    """
    n = np.asarray(direction, dtype=float)
    n = n / np.linalg.norm(n)
    w = 1.0 + n[0]
    if w < 1e-9:                     # n = -x: half a turn about z
        return np.array([0.0, 0.0, 0.0, 1.0])
    q = np.array([w, 0.0, -n[2], n[1]])
    return q / np.linalg.norm(q)


def speed_colour(fraction: float) -> tuple[float, float, float, float]:
    """Green at rest, yellow at half the limit, red at (and beyond) the limit."""
    f = min(max(fraction, 0.0), 1.0)
    return (min(1.0, 2.0 * f), min(1.0, 2.0 * (1.0 - f)), 0.1, 0.95)


def entity(t_ns: int, frame: str, name: str, frame_locked: bool = False,
           **primitives: list) -> dict[str, Any]:
    """Return a foxglove.SceneEntity with the given primitive lists (the others empty)."""
    out: dict[str, Any] = {'timestamp': stamp(t_ns), 'frame_id': frame, 'id': name,
                           'lifetime': {'sec': 0, 'nsec': 0}, 'frame_locked': frame_locked,
                           'metadata': []}
    for kind in PRIMITIVE_KINDS:
        out[kind] = primitives.get(kind, [])
    return out


def line_strip(points: Vec, rgba: Sequence[float], thickness: float) -> dict[str, Any]:
    return {'type': 0, 'pose': pose(), 'thickness': thickness, 'scale_invariant': False,
            'points': [{'x': float(x), 'y': float(y), 'z': float(z)} for x, y, z in points],
            'color': colour(rgba), 'colors': [], 'indices': []}


class LiveScene:
    """The latest odometry, plan and rotor state, and the messages drawn from them.

    :param look: the robot's size, rotor axes and limits.
    :param trace_length: most contact points kept in the trace (the oldest go first) [-].
    :param trace_spacing: a new trace point is kept when the contact point has moved this far
        [m].
    """

    def __init__(self, look: RobotLook, trace_length: int = 5000,
                 trace_spacing: float = 0.002) -> None:
        self.look = look
        self.axes = np.array(look.rotor_axes, dtype=float)
        self.axes /= np.linalg.norm(self.axes, axis=1, keepdims=True)
        self.trace: deque[tuple[float, float, float]] = deque(maxlen=trace_length)
        self.trace_spacing = trace_spacing
        self.trace_count = 0                  #: trace points ever kept (absolute index)
        self.sent_chunks: set[int] = set()    #: chunk numbers the viewers have
        self.t_ns: int | None = None
        self.centre = np.zeros(3)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.frame, self.child = 'odom', 'base_link'
        self.plan_xy: Vec | None = None
        self.plan_t: Vec | None = None          #: plan times [s], or None
        #: the plan before the latest while the latest has not begun (a plan that takes over
        #: a rolling ball is published ahead of its switch): (positions, times), or None
        self.previous: tuple[Vec, Vec] | None = None
        self.plan_frame = 'odom'
        self.speeds: Vec | None = None
        self.voltages: Vec | None = None
        self.floor_changed = True
        self.plan_changed = True

    # -- inputs --------------------------------------------------------------------------------
    def on_odometry(self, t_ns: int, centre: Sequence[float], q_wxyz: Sequence[float],
                    frame: str, child: str) -> None:
        """Take one odometry sample: centre (x, y, z) [m], orientation (w, x, y, z)."""
        q = np.asarray(q_wxyz, dtype=float)
        c = np.asarray(centre, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(c))) or np.linalg.norm(q) == 0:
            return
        norm = float(np.linalg.norm(q))
        # a unit quaternion goes on as the odometry gave it (the frame is the odometry's, to
        # the last digit); only one that is not unit is normalised
        self.t_ns, self.centre = int(t_ns), c
        self.q = q if abs(norm - 1.0) <= 1e-9 else q / norm
        self.frame, self.child = frame or 'odom', child or 'base_link'
        contact = (float(c[0]), float(c[1]), 0.0)
        if not self.trace or math.dist(self.trace[-1], contact) >= self.trace_spacing:
            self.trace.append(contact)
            self.trace_count += 1
            self.floor_changed = True

    def on_plan(self, xy: Vec, times: Vec | None, frame: str) -> None:
        """Take a planned path: positions (n, 2) [m], its times [s] (None if unknown)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        finite = np.all(np.isfinite(xy), axis=1)
        before = (self.plan_xy, self.plan_t) if self.plan_t is not None else None
        self.plan_xy = xy[finite] if len(xy) else None
        self.plan_t = None
        self.previous = None
        if times is not None and len(times) == len(xy):
            t = np.asarray(times, dtype=float)[finite]
            if len(t) > 1 and np.all(np.diff(t) > 0):
                self.plan_t = t
                if before is not None and self.t_ns is not None and t[0] > self.t_ns * 1e-9:
                    self.previous = before
        self.plan_frame = frame or 'odom'
        self.floor_changed = True
        self.plan_changed = True

    def on_rotor_speeds(self, speeds: Sequence[float]) -> None:
        """Take the rotor speeds omega_k [rad/s] (the first three values)."""
        w = np.asarray(speeds, dtype=float)[:3]
        if len(w) == 3 and np.all(np.isfinite(w)):
            self.speeds = w

    def on_voltages(self, volts: Sequence[float]) -> None:
        """Take the motor voltages U_k [V] (the first three values)."""
        u = np.asarray(volts, dtype=float)[:3]
        if len(u) == 3 and np.all(np.isfinite(u)):
            self.voltages = u

    def clear_trace(self) -> None:
        self.trace.clear()
        self.floor_changed = True
        self.plan_changed = True

    # -- messages ------------------------------------------------------------------------------
    def transform(self) -> dict[str, Any] | None:
        """foxglove.FrameTransform odom -> base_link, or None before the first odometry."""
        if self.t_ns is None:
            return None
        return {'timestamp': stamp(self.t_ns), 'parent_frame_id': self.frame,
                'child_frame_id': self.child, 'translation': vector(self.centre),
                'rotation': quaternion(self.q)}

    def ball(self) -> dict[str, Any] | None:
        """foxglove.SceneUpdate of the ball: sphere, body axes, rotor axes and speed bars."""
        if self.t_ns is None:
            return None
        r = self.look.radius
        sphere = {'pose': pose(), 'size': vector((2 * r, 2 * r, 2 * r)),
                  'color': colour(BALL_COLOUR)}
        arrows = []
        for k, rgb in enumerate(BODY_AXIS_COLOURS):
            e = np.zeros(3)
            e[k] = 1.0
            arrows.append({'pose': pose((0, 0, 0), x_to(e)), 'shaft_length': 1.15 * r,
                           'shaft_diameter': 0.03 * r, 'head_length': 0.15 * r,
                           'head_diameter': 0.08 * r, 'color': colour((*rgb, 1.0))})
        lines, cubes = [], []
        for k, n in enumerate(self.axes):
            lines.append(line_strip(np.array([-0.95 * r * n, 0.95 * r * n]), ROTOR_AXIS_COLOUR,
                                    0.012 * r))
            if self.speeds is None:
                continue
            fraction = abs(self.speeds[k]) / self.look.rotor_speed_limit
            length = max(1e-4, min(fraction, 1.2) * 0.9 * r)
            sign = 1.0 if self.speeds[k] >= 0 else -1.0
            centre = sign * n * length / 2
            cubes.append({'pose': pose(centre, x_to(sign * n)),
                          'size': vector((length, 0.08 * r, 0.08 * r)),
                          'color': colour(speed_colour(fraction))})
        return {'deletions': [], 'entities': [
            entity(self.t_ns, self.child, 'ball', frame_locked=True, spheres=[sphere],
                   arrows=arrows, lines=lines, cubes=cubes)]}

    def _chunk(self, k: int) -> Vec:
        """Return trace chunk k: absolute indices k C .. (k + 1) C, sharing its end point.

        Of the oldest chunk only what is still kept; a viewer keeps what it was sent of it
        until the whole chunk has fallen out of ``trace_length`` and is deleted.
        """
        first = self.trace_count - len(self.trace)
        lo, hi = max(k * TRACE_CHUNK, first), min((k + 1) * TRACE_CHUNK, self.trace_count - 1)
        return np.array([self.trace[i - first] for i in range(lo, hi + 1)])

    def floor(self, full: bool = True) -> dict[str, Any] | None:
        """foxglove.SceneUpdate of the floor: the contact trace and the planned path.

        :param full: every trace chunk and the plan; else only what changed since the last
            call (the chunk that grew, new chunks, the plan if it changed) and deletions.
        """
        t_ns = self.t_ns or 0
        entities, deletions = [], []
        if len(self.trace) > 1:
            first = (self.trace_count - len(self.trace)) // TRACE_CHUNK
            last = (self.trace_count - 2) // TRACE_CHUNK
            for k in sorted(c for c in self.sent_chunks if c < first):
                deletions.append({'timestamp': stamp(t_ns), 'type': 0, 'id': f'trace/{k}'})
                self.sent_chunks.discard(k)
            grown = range(first, last + 1) if full else \
                range(max(first, max(self.sent_chunks, default=first)), last + 1)
            for k in grown:
                points = self._chunk(k)
                if len(points) > 1:
                    entities.append(entity(t_ns, self.frame, f'trace/{k}', lines=[
                        line_strip(points, TRACE_COLOUR, 0.01)]))
                    self.sent_chunks.add(k)
        if self.plan_xy is not None and len(self.plan_xy) > 1 and (full or self.plan_changed):
            pts = np.column_stack([self.plan_xy, np.full(len(self.plan_xy), 0.001)])
            entities.append(entity(t_ns, self.plan_frame, 'planned_path', lines=[
                line_strip(pts, PLAN_COLOUR, 0.006)]))
            self.plan_changed = False
        self.floor_changed = False
        if not entities and not deletions:
            return None
        return {'deletions': deletions, 'entities': entities}

    def tracking(self) -> dict[str, Any] | None:
        """Return the tracking error [m] at the odometry's stamp (JSON null if not known).

        ``error``: from the contact point to where the plan has it at that time (before the
        plan: its first pose; after it: its last); ``cross_track``: to the nearest point of
        the planned path; ``distance_to_goal``: to its last pose. Until a plan published ahead
        of its start begins (one that takes over the rolling ball at a switch), the error is
        to the plan before it, and for SWITCH_SLIP after its start (the switch comes when the
        tracker's plan clock gets there, which may lag the node's) the cross track is to the
        nearer of the two.
        """
        if self.t_ns is None:
            return None
        out: dict[str, Any] = {'timestamp': stamp(self.t_ns), 'error': None,
                               'cross_track': None, 'distance_to_goal': None}
        if self.plan_xy is None or not len(self.plan_xy):
            return out
        p = self.centre[:2]
        t = self.t_ns * 1e-9
        out['distance_to_goal'] = float(np.linalg.norm(p - self.plan_xy[-1]))
        if self.previous is not None and t >= self.plan_t[0] + SWITCH_SLIP:
            self.previous = None                # (the latest plan has begun)
        before = self.previous is not None and t < self.plan_t[0]
        xy, times = self.previous if before else (self.plan_xy, self.plan_t)
        out['cross_track'] = polyline.distance(p, self.plan_xy) if self.previous is None \
            else min(polyline.distance(p, self.previous[0]), polyline.distance(p, self.plan_xy))
        if times is not None:
            planned = np.array([np.interp(t, times, xy[:, i]) for i in (0, 1)])
            out['error'] = float(np.linalg.norm(p - planned))
        return out

    def rotors(self) -> dict[str, Any] | None:
        """Rotor speeds [rad/s] and voltages [V] with their limits, for the plots."""
        if self.t_ns is None or (self.speeds is None and self.voltages is None):
            return None
        lim, ulim = self.look.rotor_speed_limit, self.look.voltage_limit
        speeds = [] if self.speeds is None else [float(w) for w in self.speeds]
        return {'timestamp': stamp(self.t_ns), 'speed': speeds,
                'fraction_of_limit': [abs(w) / lim for w in speeds],
                'speed_limit': lim, 'negative_speed_limit': -lim,
                'voltage': [] if self.voltages is None else [float(u) for u in self.voltages],
                'voltage_limit': ulim, 'negative_voltage_limit': -ulim}
