"""Drawing of the plots on matplotlib axes (headless Agg backend), one function per panel.

Each ``draw_*`` takes an Axes and a :class:`~sphere_log.series.Series` and returns whether it
had data to draw; :func:`render` lays out one kind or the one-page summary and saves it.
"""

from __future__ import annotations

import numpy as np

from sphere_common.errors import SphereError
from sphere_log.series import contact_trace, cross_track, Series

KINDS = ('path', 'error', 'momentum', 'rotors', 'health', 'trace3d', 'tracking', 'summary')
SIZES = {'path': (6, 5), 'error': (8, 4), 'momentum': (10, 4), 'rotors': (8, 6),
         'health': (8, 4), 'trace3d': (6, 6), 'tracking': (14, 4), 'summary': (16, 10)}
DPI = 100


def _empty(ax, what: str) -> bool:
    ax.text(0.5, 0.5, f'no {what} in this log', ha='center', va='center',
            transform=ax.transAxes, color='0.5')
    ax.set_xticks([])
    ax.set_yticks([])
    return False


def draw_path(ax, s: Series) -> bool:
    if s.plan_xy is None and s.xy is None:
        return _empty(ax, 'path')
    if s.plan_xy is not None:
        ax.plot(s.plan_xy[:, 0], s.plan_xy[:, 1], 'k-', lw=1.5, label='planned')
        ax.plot(*s.plan_xy[0], 'go', label='start')
        ax.plot(*s.plan_xy[-1], 'rs', label='goal')
    if s.xy is not None:
        ax.plot(s.xy[:, 0], s.xy[:, 1], 'r--', lw=1.2, label='actual')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.legend(loc='best', fontsize=8)
    ax.set_title('contact path')
    return True


def tracking_error(s: Series) -> np.ndarray | None:
    """Distance of the actual contact point to the plan.

    To the plan's point at the same time when the plan is timed (CSV), else to the planned polyline
    (cross-track, bag).
    """
    if s.xy is None or s.plan_xy is None:
        return None
    if s.plan_t is not None and s.plan_t.size == s.plan_xy.shape[0]:
        px = np.interp(s.t, s.plan_t, s.plan_xy[:, 0])
        py = np.interp(s.t, s.plan_t, s.plan_xy[:, 1])
        return np.hypot(s.xy[:, 0] - px, s.xy[:, 1] - py)
    return cross_track(s.xy, s.plan_xy)


def draw_error(ax, s: Series) -> bool:
    err = tracking_error(s)
    if err is None:
        return _empty(ax, 'planned and actual path')
    ax.semilogy(s.t, np.maximum(err, 1e-15))
    if s.plan_xy is not None:
        final = float(np.hypot(*(s.xy[-1] - s.plan_xy[-1])))
        ax.set_title(f'tracking error (final {final:.2e} m, max {err.max():.2e} m)')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('error [m]')
    return True


def draw_momentum(ax, s: Series) -> bool:
    if s.plan_k is None and s.k is None:
        return _empty(ax, 'gyrostatic momentum')
    styles = ('-', '--', '-.')
    if s.plan_k is not None:
        for j in range(3):
            ax.plot(s.plan_t, s.plan_k[:, j], styles[j], color=f'C{j}', label=f'$K_{j + 1}$')
    if s.k is not None:
        for j in range(3):
            ax.plot(s.w_t, s.k[:, j], ':', color=f'C{j}', lw=2,
                    label=f'$K_{j + 1}$ actual' if s.plan_k is not None else f'$K_{j + 1}$')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('K [N m s]')
    ax.legend(loc='best', fontsize=8, ncol=2)
    ax.set_title('gyrostatic momentum K (body axes)')
    return True


def _with_limits(ax, limit, data, ylabel: str, xlabel: str = '') -> bool:
    """Finish a panel of three curves: the limit, its labels and legend; returns True.

    Dotted lines at +-limit when it is within reach of the data (a limit far beyond it would
    squash the curves).
    """
    peak = max((float(np.abs(d).max()) for d in data if d is not None and d.size), default=0.0)
    if limit and limit <= 3 * peak:
        for sign in (1, -1):
            ax.axhline(sign * limit, color='r', ls=':', lw=1)
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.legend(loc='best', fontsize=7, ncol=3)
    return True


def draw_speeds(ax, s: Series) -> bool:
    if s.plan_w is None and s.w is None:
        return _empty(ax, 'rotor speeds')
    for j in range(3):
        if s.plan_w is not None:
            ax.plot(s.plan_w_t, s.plan_w[:, j], color=f'C{j}', label=f'$\\omega_{j + 1}$ cmd')
        if s.w is not None:
            ax.plot(s.w_t, s.w[:, j], ':', color=f'C{j}', lw=2, label=f'$\\omega_{j + 1}$')
    return _with_limits(ax, s.limits and s.limits[0], [s.plan_w, s.w], 'rotor speed [rad/s]')


def draw_voltages(ax, s: Series) -> bool:
    if s.plan_u is None:
        return _empty(ax, 'voltages')
    for j in range(3):
        ax.plot(s.plan_u_t, s.plan_u[:, j], color=f'C{j}', label=f'$u_{j + 1}$')
    return _with_limits(ax, s.limits and s.limits[1], [s.plan_u], 'voltage [V]', 't [s]')


def draw_health(ax, s: Series) -> bool:
    if s.momentum is None:
        return _empty(ax, 'simulator health')
    ax.semilogy(s.health_t, np.maximum(np.linalg.norm(s.momentum, axis=1), 1e-18),
                label='|M| [N m s]')
    ax.semilogy(s.health_t, np.maximum(s.slip, 1e-18), label='no-slip residual [m/s]')
    ax.set_xlabel('t [s]')
    ax.legend(loc='best', fontsize=8)
    ax.set_title('simulator health')
    return True


def draw_trace3d(ax, s: Series) -> bool:
    if s.quat is None:
        return _empty(ax, 'orientation')
    r = s.radius
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
    ax.plot_wireframe(r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v),
                      color='0.85', lw=0.5)
    trace = contact_trace(s.quat, r)
    ax.plot(trace[:, 0], trace[:, 1], trace[:, 2], 'r-', lw=1.5, label='actual')
    plan_q = s.notes.get('plan_quat')
    if plan_q is not None:
        pt = contact_trace(plan_q, r)
        ax.plot(pt[:, 0], pt[:, 1], pt[:, 2], 'k--', lw=1, label='planned')
    ax.scatter(*trace[0], color='g', s=20)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel('$e_1$')
    ax.set_ylabel('$e_2$')
    ax.set_zlabel('$e_3$')
    ax.set_title('contact trace on the ball (body axes)')
    ax.legend(loc='upper left', fontsize=8)
    return True


def render(kind: str, s: Series, out: str, title: str = '') -> None:
    """Draw ``kind`` and save to ``out`` (.png or .svg)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    if kind not in KINDS:
        raise SphereError(f'unknown plot kind {kind!r}; one of {", ".join(KINDS)}')
    fig = plt.figure(figsize=SIZES[kind])
    if kind == 'summary':
        grid = fig.add_gridspec(2, 3)
        draw_path(fig.add_subplot(grid[0, 0]), s)
        draw_error(fig.add_subplot(grid[0, 1]), s)
        draw_trace3d(fig.add_subplot(grid[0, 2], projection='3d'), s)
        draw_momentum(fig.add_subplot(grid[1, 0]), s)
        sub = grid[1, 1].subgridspec(2, 1, hspace=0.05)
        ax_w = fig.add_subplot(sub[0])
        draw_speeds(ax_w, s)
        draw_voltages(fig.add_subplot(sub[1], sharex=ax_w), s)
        draw_health(fig.add_subplot(grid[1, 2]), s)
    elif kind == 'rotors':
        ax_w, ax_u = fig.subplots(2, 1, sharex=True)
        draw_speeds(ax_w, s)
        draw_voltages(ax_u, s)
    elif kind == 'tracking':
        axes = fig.subplots(1, 3)
        draw_path(axes[0], s)
        draw_error(axes[1], s)
        draw_health(axes[2], s)
    elif kind == 'trace3d':
        draw_trace3d(fig.add_subplot(projection='3d'), s)
    elif kind == 'momentum' and s.plan_xy is not None:
        # the paper's Figure 3/4 layout: K(t) and the path side by side
        ax_k, ax_p = fig.subplots(1, 2)
        draw_momentum(ax_k, s)
        draw_path(ax_p, s)
    else:
        ax = fig.add_subplot()
        {'path': draw_path, 'error': draw_error, 'momentum': draw_momentum,
         'health': draw_health}[kind](ax, s)
    for ax in fig.axes:
        if ax.name != '3d':
            ax.grid(alpha=0.3)
    if title or s.title:
        fig.suptitle(title or s.title)
    fig.tight_layout()
    try:
        fig.savefig(out, dpi=DPI)
    except OSError as exc:
        raise SphereError(f'cannot write {out}: {exc.strerror}') from exc
    finally:
        plt.close(fig)
