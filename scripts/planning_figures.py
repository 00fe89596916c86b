"""Draw the figures of docs/planning.md: speed along the path against its limits, and K(t).

1. docs/figures/speed_law.png: the figure eight of bench_plan (default robot), ball speed
   along the path with the fixed-shape law (cycloidal, scaled to its worst point) and with
   the time-optimal law, and the largest speed the limits allow at each point (the maximum
   velocity curve: above it no acceleration keeps every voltage and rotor speed in range).
2. docs/figures/required_momentum.png: K(t) and the voltages of an S path with a random
   required final orientation: the earlier planner (wound ball curve, spins in place) and
   the new one (spin spread along the roll, time-optimal law).

Run: .venv/bin/python scripts/planning_figures.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sphere_control.planning import plan_waypoints, PlanOptions  # noqa: E402
from sphere_control.speed_law import coefficients, Limits, velocity_limit  # noqa: E402
from sphere_control.speed_law import solve  # noqa: E402
from sphere_harness.robots import load_robot  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / 'docs' / 'figures'


def speed_figure(robot) -> None:
    u = np.linspace(0, 2 * np.pi, 200)
    eight = np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for law, style in (('cycloidal', '--'), ('topp', '-')):
        plan = plan_waypoints(eight, robot, options=PlanOptions(profile=law))
        phase = plan.phases[0]
        t = np.linspace(0, plan.duration, 4000)
        tab = plan.sample(t)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(tab.position, axis=0).T))])
        ax.plot(s, tab.speed, style, label=f'{law}: {plan.duration:.1f} s')
    co = coefficients(robot, phase, 'exact')
    sol = solve(co, Limits(robot.rotor_speed_limit, robot.voltage_limit))
    mvc = velocity_limit(co, Limits(robot.rotor_speed_limit, robot.voltage_limit))
    ax.plot(co.p, mvc, ':', color='grey', label='largest speed the limits allow')
    ax.plot(co.p, sol.dp, color='black', lw=0.6, label='time-optimal before smoothing')
    ax.set_xlabel('distance along the path [m]')
    ax.set_ylabel('ball speed [m/s]')
    ax.set_ylim(0, 1.2 * sol.dp.max())
    ax.legend(fontsize=8, loc='upper right')
    ax.set_title('Figure eight 1 m across (3.05 m): speed along the path')
    fig.tight_layout()
    fig.savefig(OUT / 'speed_law.png', dpi=110)


def momentum_figure(robot) -> None:
    s_path = np.array([[0.0, 0.0], [0.4, 0.25], [0.8, -0.25], [1.2, 0.0]])
    q = np.random.default_rng(5).normal(size=4)
    q /= np.linalg.norm(q)
    fig, axes = plt.subplots(2, 2, figsize=(9, 5), sharey='row')
    for col, (name, options) in enumerate((
            ('earlier: wound curve, spins in place',
             PlanOptions(orientation_method='wound', profile='cycloidal')),
            ('new: spin spread along the roll, time-optimal', PlanOptions()))):
        plan = plan_waypoints(s_path, robot, qf=q, options=options)
        t = np.linspace(0, plan.duration, 4000)
        tab = plan.sample(t)
        axes[0, col].plot(t, tab.momentum)
        axes[0, col].set_title(f'{name}\n{plan.duration:.1f} s', fontsize=9)
        axes[1, col].plot(t, tab.voltage)
        axes[1, col].set_xlabel('t [s]')
    axes[0, 0].set_ylabel('K [N m s]')
    axes[1, 0].set_ylabel('voltage [V]')
    fig.suptitle('S path (1.58 m) with a random required final orientation', fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT / 'required_momentum.png', dpi=110)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    robot = load_robot('sphere')
    speed_figure(robot)
    momentum_figure(robot)


if __name__ == '__main__':
    main()
