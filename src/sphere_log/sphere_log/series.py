"""Time series for the plots, from sphere_plan/sphere_simulate CSVs or from a bag (pure).

A bag is decoded with ``mcap-ros2-support`` from the schemas it carries (no rclpy needed):

- ``odom`` (nav_msgs/Odometry): actual contact point and orientation, on its header time;
- ``planned_path`` (nav_msgs/Path, latched): the planned contact path (its last message);
- ``joint_states``: rotor speeds (and K = i N^T omega with the robot's parameters);
- ``rotor_speed_controller/commands``, ``rotor_voltage_controller/commands``: commanded speeds
  and voltages, on the odometry's clock (their receive times mapped through the odometry's);
- ``/diagnostics`` of ``sphere_sim``: M in fixed axes and the no-slip residual;
- ``goal_status`` (sphere_interfaces/GoalStatus): when each goal started and ended.

A bag with several goals is drawn one goal at a time: :func:`from_bag` takes the goal's id
(default: the bag's last goal) or a time window, keeps the samples of that stretch of time and
the plan the planner made for it (the first ``planned_path`` published in it, joined by the
ones that took over from it at speed: a goal's lead-in and the rest of its plan, published
ahead of its switch; corrective loops come after it ended). :func:`goal_spans` lists the
goals.

Topics are matched by their last name component, so namespaced robots work
(``/ball1/odom``).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import SphereError
from sphere_common.polyline import nearest_segments

Arr = NDArray[np.float64]


@dataclass
class Series:
    """What a plot may draw; every field may be missing (None)."""

    title: str = ''
    plan_xy: Arr | None = None          #: (n, 2) planned contact path
    plan_t: Arr | None = None           #: (n,) plan times when known
    plan_k: Arr | None = None           #: (n, 3) planned K
    plan_w: Arr | None = None           #: (n, 3) planned / commanded rotor speeds
    plan_w_t: Arr | None = None
    plan_u: Arr | None = None           #: (n, 3) planned / commanded voltages
    plan_u_t: Arr | None = None
    t: Arr | None = None                #: (m,) actual times
    xy: Arr | None = None               #: (m, 2) actual contact point
    quat: Arr | None = None             #: (m, 4) actual orientation (w, x, y, z)
    w_t: Arr | None = None
    w: Arr | None = None                #: actual rotor speeds
    k: Arr | None = None                #: actual K
    health_t: Arr | None = None
    momentum: Arr | None = None         #: (h, 3) M in fixed axes
    slip: Arr | None = None             #: (h,) no-slip residual [m/s]
    radius: float = 1.0
    limits: tuple[float, float] | None = None   #: rotor speed, voltage limits
    notes: dict = field(default_factory=dict)


def read_columns(path: str | Path) -> dict[str, NDArray]:
    """Columns of a CSV by header name (numbers where they parse, else strings)."""
    try:
        with open(path, newline='') as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise SphereError(f'cannot read {path}: {exc.strerror}') from exc
    if len(rows) < 2:
        raise SphereError(f'{path}: needs a header and at least one row')
    out: dict[str, NDArray] = {}
    for k, name in enumerate(rows[0]):
        col = [r[k] for r in rows[1:]]
        try:
            out[name] = np.array([float(c) for c in col])
        except ValueError:
            out[name] = np.array(col)
    return out


def need(cols: dict[str, NDArray], names, path) -> None:
    missing = [n for n in names if n not in cols]
    if missing:
        raise SphereError(f'{path}: missing columns {", ".join(missing)}')


def _stack(cols, prefix):
    return np.column_stack([cols[f'{prefix}_{k}'] for k in (1, 2, 3)])


def from_csv(plan_path: str | Path, run_path: str | Path | None = None,
             radius: float = 1.0) -> Series:
    """Return a plan CSV, and optionally a run of it."""
    plan = read_columns(plan_path)
    need(plan, ('t', 'x', 'y', 'K_1', 'K_2', 'K_3', 'w_1', 'w_2', 'w_3', 'u_1', 'u_2', 'u_3'),
         plan_path)
    s = Series(plan_xy=np.column_stack([plan['x'], plan['y']]), plan_t=plan['t'],
               plan_k=_stack(plan, 'K'), plan_w=_stack(plan, 'w'), plan_w_t=plan['t'],
               plan_u=_stack(plan, 'u'), plan_u_t=plan['t'], radius=radius)
    if {'qw', 'qx', 'qy', 'qz'} <= set(plan):
        s.notes['plan_quat'] = np.column_stack([plan[c] for c in ('qw', 'qx', 'qy', 'qz')])
    if run_path is not None:
        run = read_columns(run_path)
        need(run, ('t', 'x', 'y', 'qw', 'qx', 'qy', 'qz', 'K_1', 'w_1', 'M_x', 'slip'),
             run_path)
        s.t = run['t']
        s.xy = np.column_stack([run['x'], run['y']])
        s.quat = np.column_stack([run[c] for c in ('qw', 'qx', 'qy', 'qz')])
        s.w_t, s.w, s.k = run['t'], _stack(run, 'w'), _stack(run, 'K')
        s.health_t = run['t']
        s.momentum = np.column_stack([run['M_x'], run['M_y'], run['M_z']])
        s.slip = run['slip']
    return s


@dataclass(frozen=True)
class GoalSpan:
    """One goal as goal_status reported it: its id, when it started and ended [s], its end."""

    goal_id: int
    start: float
    end: float
    state: str
    message: str

    def describe(self) -> str:
        return (f'goal {self.goal_id}: {self.start:.3f}-{self.end:.3f} s, {self.state}'
                + (f' ({self.message})' if self.message else ''))


def goal_spans(reports: list[tuple[float, int, str, bool, str]], last_t: float
               ) -> list[GoalSpan]:
    """Return the goals of goal_status reports (stamp, id, state, active, message), in order.

    A goal starts at its first report and ends at its first report that is not active (or at
    the first report of a newer goal, or at ``last_t``, the bag's last odometry time).
    """
    first: dict[int, float] = {}
    ended: dict[int, tuple[float, str, str]] = {}
    for t, goal_id, state, active, message in sorted(reports, key=lambda r: r[0]):
        if goal_id <= 0:
            continue
        first.setdefault(goal_id, t)
        if not active and goal_id not in ended:
            ended[goal_id] = (t, state, message)
    ids = sorted(first)
    out = []
    for k, goal_id in enumerate(ids):
        nxt = first[ids[k + 1]] if k + 1 < len(ids) else last_t
        end, state, message = ended.get(goal_id, (nxt, 'active', ''))
        out.append(GoalSpan(goal_id, first[goal_id], end, state, message))
    return out


#: The last name components of the topics a bag's plots read.
LEAVES = frozenset({'odom', 'planned_path', 'joint_states', 'commands', 'diagnostics',
                    'goal_status'})


def _leaf(topic: str) -> str:
    return topic.rstrip('/').split('/')[-1]


def _stamp(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


@dataclass
class Recording:
    """A bag read once: the whole run's series, every planned path, the goals' spans."""

    path: Path
    series: Series                          #: the whole bag, drawn against its last plan
    plans: list[tuple[float, Arr, Arr]]     #: (stamp, xy, per-pose times) of each plan
    spans: list[GoalSpan]


def from_bag(path: str | Path, robot=None, goal: int | None = None,
             window: tuple[float, float] | None = None) -> Series:
    """Return the series of a recorded run (see the module docstring for the topics used).

    :param goal: the id of the goal to draw (goal_status); None: the window, or the bag's last
        goal, or (no goal_status) the whole bag.
    :param window: (start, end) [s] on the odometry's clock, when no goal is given.
    :raises SphereError: for a goal the bag does not hold, or an empty window.
    """
    return select(read_bag(path, robot), goal, window)


def select(rec: Recording, goal: int | None = None,
           window: tuple[float, float] | None = None) -> Series:
    """Return the part of a recording :func:`from_bag` describes (the recording is kept)."""
    spans = rec.spans
    s = replace(rec.series, notes=dict(rec.series.notes, goals=spans))
    if goal is not None or (window is None and spans):
        chosen = [g for g in spans if g.goal_id == goal] if goal is not None else spans[-1:]
        if not chosen:
            raise SphereError(f'{rec.path}: no goal {goal} in goal_status (the bag has '
                              + (', '.join(str(g.goal_id) for g in spans) or 'none') + ')')
        window = (chosen[0].start, chosen[0].end)
        s.title += f', goal {chosen[0].goal_id} ({chosen[0].state})'
    s.plan_xy, plan_pose_t = _plan_in(rec.plans, window)
    if plan_pose_t is not None and np.all(np.diff(plan_pose_t) > 0):
        s.notes['plan_pose_t'] = plan_pose_t
    if window is not None:
        _crop(s, *window)
    return s


def read_bag(path: str | Path, robot=None) -> Recording:
    """Read a recorded run once (see the module docstring for the topics used)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from sphere_common.errors import BagError
    from sphere_log.bag.reader import open_bag
    bag = open_bag(path)
    odom_t, odom_log, xy, quat = [], [], [], []
    js_t, js_w = [], []
    cmd = {'speed': ([], []), 'voltage': ([], [])}
    h_t, h_m, h_slip = [], [], []
    plans: list[tuple[float, Arr, Arr]] = []    # (stamp, xy, per-pose times)
    reports: list[tuple[float, int, str, bool, str]] = []
    for f in bag.files:
        with open(f, 'rb') as handle:
            reader = make_reader(handle, decoder_factories=[DecoderFactory()])
            try:
                # only the topics drawn: a bag may hold types the decoder cannot parse (the
                # action types, whose names have underscores)
                summary = reader.get_summary()
                topics = None if summary is None else sorted(
                    c.topic for c in summary.channels.values() if _leaf(c.topic) in LEAVES)
                items = list(reader.iter_decoded_messages(topics=topics, log_time_order=True))
            except Exception as exc:  # the decoder raises several kinds on foreign schemas
                raise BagError(f'cannot decode {f.name}: {exc}') from exc
        for schema, channel, message, m in items:
            leaf, typ = _leaf(channel.topic), schema.name if schema else ''
            if typ == 'nav_msgs/msg/Odometry' and leaf == 'odom':
                p, q = m.pose.pose.position, m.pose.pose.orientation
                odom_t.append(_stamp(m.header))
                odom_log.append(message.log_time * 1e-9)
                xy.append((p.x, p.y))
                quat.append((q.w, q.x, q.y, q.z))
            elif typ == 'nav_msgs/msg/Path' and leaf == 'planned_path' and m.poses:
                plans.append((_stamp(m.header), np.array([(p.pose.position.x, p.pose.position.y)
                                                          for p in m.poses]),
                              np.array([_stamp(p.header) for p in m.poses])))
            elif typ == 'sphere_interfaces/msg/GoalStatus' and leaf == 'goal_status':
                reports.append((_stamp(m.header), int(m.goal_id), str(m.state), bool(m.active),
                                str(m.message)))
            elif typ == 'sensor_msgs/msg/JointState' and leaf == 'joint_states' \
                    and len(m.velocity) == 3:
                js_t.append(_stamp(m.header))
                js_w.append(tuple(m.velocity))
            elif typ == 'std_msgs/msg/Float64MultiArray' and leaf == 'commands' \
                    and len(m.data) == 3:
                kind = 'speed' if 'speed' in channel.topic else \
                    'voltage' if 'voltage' in channel.topic else None
                if kind:
                    cmd[kind][0].append(message.log_time * 1e-9)
                    cmd[kind][1].append(tuple(m.data))
            elif typ == 'diagnostic_msgs/msg/DiagnosticArray':
                for st in m.status:
                    if not st.name.endswith('sphere_sim'):
                        continue
                    vals = {kv.key: kv.value for kv in st.values}
                    try:
                        h_m.append([float(vals[k]) for k in ('M_x', 'M_y', 'M_z')])
                        h_slip.append(float(vals['slip']))
                        h_t.append(float(vals.get('sim_time', _stamp(m.header))))
                    except (KeyError, ValueError):
                        continue
    if not odom_t:
        raise SphereError(f'{path}: no odom (nav_msgs/Odometry) messages to plot')
    s = Series(title=str(Path(path).name), t=np.array(odom_t), xy=np.array(xy),
               quat=np.array(quat))
    order = np.argsort(s.t, kind='stable')
    s.t, s.xy, s.quat = s.t[order], s.xy[order], s.quat[order]
    log = np.array(odom_log)[order]
    if js_t:
        s.w_t, s.w = np.array(js_t), np.array(js_w)
    # commands carry no stamp: put them on the odometry's clock through its receive times
    for kind, (times, values) in cmd.items():
        if times and log.size > 1:
            sim_t = np.interp(np.array(times), log, s.t)
            if kind == 'speed':
                s.plan_w_t, s.plan_w = sim_t, np.array(values)
            else:
                s.plan_u_t, s.plan_u = sim_t, np.array(values)
    if h_t:
        s.health_t, s.momentum, s.slip = np.array(h_t), np.array(h_m), np.array(h_slip)
    if robot is not None:
        s.radius = robot.radius
        s.limits = (robot.rotor_speed_limit, robot.voltage_limit)
        if s.w is not None:
            s.k = robot.momentum(s.w)
        if s.plan_w is not None:
            s.plan_k = robot.momentum(s.plan_w)
            s.plan_t = s.plan_w_t
    return Recording(Path(path), s, plans, goal_spans(reports, max(odom_t)))


def _plan_in(plans: list[tuple[float, Arr, Arr]], window: tuple[float, float] | None
             ) -> tuple[Arr | None, Arr | None]:
    """Return the plan of a window: the first started in it, else the last before; (xy, t).

    A plan published while it runs whose first pose's time lies within it (one that takes
    over at a switch: the rest of a lead-in's plan) replaces it from that time on, and so on;
    a plan that starts after it ended (a corrective loop) does not.
    """
    if not plans:
        return None, None
    if window is None:
        k = len(plans) - 1
        while k > 0 and _takes_over(plans[k - 1], plans[k]):
            k -= 1          # (back to the first of the last joined plans)
    else:
        inside = [i for i, p in enumerate(plans) if window[0] <= p[0] <= window[1]]
        before = [i for i, p in enumerate(plans) if p[0] < window[0]]
        if not (inside or before):
            return None, None
        k = inside[0] if inside else before[-1]
    xy, t = plans[k][1], plans[k][2]
    for nxt in plans[k + 1:]:
        if (window is not None and nxt[0] > window[1]) or not _takes_over((0.0, xy, t), nxt):
            break
        keep = t < nxt[2][0]
        xy, t = np.vstack([xy[keep], nxt[1]]), np.concatenate([t[keep], nxt[2]])
    return xy, t


def _takes_over(plan: tuple[float, Arr, Arr], nxt: tuple[float, Arr, Arr]) -> bool:
    """Whether ``nxt`` starts within ``plan``'s time (and so takes over from it)."""
    t, nt = plan[2], nxt[2]
    return len(t) > 1 and len(nt) > 0 and t[0] < nt[0] < t[-1]


def _crop(s: Series, start: float, end: float) -> None:
    """Keep the samples of [start, end] [s] in every time series of ``s``."""
    keep = (s.t >= start) & (s.t <= end)
    if not np.any(keep):
        raise SphereError(f'no odometry between {start:.3f} s and {end:.3f} s')
    s.t, s.xy, s.quat = s.t[keep], s.xy[keep], s.quat[keep]
    shared = s.plan_t is s.plan_w_t         # (the commands' times are the plan's for bags)
    for times, names in (('w_t', ('w', 'k')), ('plan_w_t', ('plan_w', 'plan_k')),
                         ('plan_u_t', ('plan_u',)), ('health_t', ('momentum', 'slip'))):
        t = getattr(s, times)
        if t is None:
            continue
        keep = (t >= start) & (t <= end)
        for name in names:
            value = getattr(s, name)
            if value is not None:
                setattr(s, name, value[keep])
        setattr(s, times, t[keep])
    if shared:
        s.plan_t = s.plan_w_t


def cross_track(xy: Arr, path: Arr) -> Arr:
    """Distance of each point of xy (m, 2) to the polyline ``path`` (n, 2)."""
    return nearest_segments(xy, path)[1]


def contact_trace(quat: Arr, radius: float) -> Arr:
    """Contact point on the shell in body axes, -R gamma with gamma = Rq^T e_z (m, 3)."""
    q = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    w, x, y, z = q.T
    gamma = np.column_stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    return -radius * gamma
