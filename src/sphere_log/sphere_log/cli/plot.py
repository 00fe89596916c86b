"""``sphere_plot``: figures from ``sphere_plan`` and ``sphere_simulate`` CSVs (PNG or SVG)."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import SphereError

DESCRIPTION = """\
Draw figures from a sphere_plan CSV (and optionally a sphere_simulate run of it):

  momentum  K_1, K_2, K_3 against t and the plane path, as the paper's Figures 3 and 4
  rotors    rotor speeds and motor voltages against t, with their limits (--params)
  tracking  planned and simulated contact path, tracking error, |M| and slip (needs --run)

The output format follows the file name (.png or .svg)."""

KINDS = ('momentum', 'rotors', 'tracking')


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


def _need(cols: dict[str, NDArray], names: Sequence[str], path: str) -> None:
    missing = [n for n in names if n not in cols]
    if missing:
        raise SphereError(f'{path}: missing columns {", ".join(missing)}')


def plot_momentum(plan: dict[str, NDArray], title: str, out: str) -> None:
    """The paper's Figure 3/4 layout: K(t) on the left, the plane path on the right."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax_k, ax_p) = plt.subplots(1, 2, figsize=(10, 4))
    for k, style in zip((1, 2, 3), ('-', '--', '-.')):
        ax_k.plot(plan['t'], plan[f'K_{k}'], style, label=f'$K_{k}$')
    ax_k.set_xlabel('t [s]')
    ax_k.set_ylabel('K [N m s]')
    ax_k.legend()
    ax_k.grid(alpha=0.3)
    ax_p.plot(plan['x'], plan['y'], 'k-')
    ax_p.plot(plan['x'][:1], plan['y'][:1], 'go', label='start')
    ax_p.plot(plan['x'][-1:], plan['y'][-1:], 'rs', label='end')
    ax_p.set_xlabel('x [m]')
    ax_p.set_ylabel('y [m]')
    ax_p.set_aspect('equal', adjustable='datalim')
    ax_p.legend()
    ax_p.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_rotors(plan: dict[str, NDArray], limits: tuple[float, float] | None, title: str,
                out: str) -> None:
    """Rotor speeds and voltages with their limits."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, key, label, lim in ((axes[0], 'w', 'rotor speed [rad/s]', limits and limits[0]),
                                (axes[1], 'u', 'voltage [V]', limits and limits[1])):
        for k in (1, 2, 3):
            ax.plot(plan['t'], plan[f'{key}_{k}'], label=f'{key}_{k}')
        if lim:
            for sign in (1, -1):
                ax.axhline(sign * lim, color='r', ls=':', lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right')
    axes[1].set_xlabel('t [s]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_tracking(plan: dict[str, NDArray], run: dict[str, NDArray], title: str,
                  out: str) -> None:
    """Planned against simulated path, the tracking error and the simulator's health."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = min(plan['t'].size, run['t'].size)
    err = np.hypot(plan['x'][:n] - run['x'][:n], plan['y'][:n] - run['y'][:n])
    moment = np.sqrt(run['M_x'] ** 2 + run['M_y'] ** 2 + run['M_z'] ** 2)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    axes[0].plot(plan['x'], plan['y'], 'k-', label='planned')
    axes[0].plot(run['x'], run['y'], 'r--', label='simulated')
    axes[0].set_aspect('equal', adjustable='datalim')
    axes[0].set_xlabel('x [m]')
    axes[0].set_ylabel('y [m]')
    axes[0].legend()
    axes[1].semilogy(run['t'][:n], np.maximum(err, 1e-18))
    axes[1].set_xlabel('t [s]')
    axes[1].set_ylabel('contact point error [m]')
    axes[2].semilogy(run['t'], np.maximum(moment, 1e-18), label='|M|')
    axes[2].semilogy(run['t'], np.maximum(run['slip'], 1e-18), label='slip [m/s]')
    axes[2].set_xlabel('t [s]')
    axes[2].legend()
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='sphere_plot', description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--plan', required=True, help='sphere_plan CSV')
    parser.add_argument('--run', help='sphere_simulate CSV of the same plan')
    parser.add_argument('--kind', choices=KINDS, default='momentum')
    parser.add_argument('--params', help='parameter file, for the limits in the rotors plot')
    parser.add_argument('--title', default='', help='figure title')
    parser.add_argument('--out', required=True, help='output .png or .svg')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if Path(args.out).suffix.lower() not in ('.png', '.svg'):
            raise SphereError('--out must end in .png or .svg')
        plan = read_columns(args.plan)
        _need(plan, ('t', 'x', 'y', 'K_1', 'K_2', 'K_3', 'w_1', 'u_1'), args.plan)
        if args.kind == 'momentum':
            plot_momentum(plan, args.title, args.out)
        elif args.kind == 'rotors':
            limits = None
            if args.params:
                from sphere_common.params_file import load_node_params
                values = load_node_params(args.params, 'sphere_planner')
                limits = (float(values.get('robot.rotor_speed_limit', 0.0)),
                          float(values.get('robot.voltage_limit', 0.0)))
            plot_rotors(plan, limits, args.title, args.out)
        else:
            if not args.run:
                raise SphereError('--kind tracking needs --run')
            run = read_columns(args.run)
            _need(run, ('t', 'x', 'y', 'M_x', 'M_y', 'M_z', 'slip'), args.run)
            plot_tracking(plan, run, args.title, args.out)
    except SphereError as exc:
        print(f'sphere_plot: error: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
