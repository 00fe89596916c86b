"""``sphere_plot``: figures from a bag or from ``sphere_plan``/``sphere_simulate`` CSVs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

from sphere_common.cli import run_tool
from sphere_common.errors import SphereError
from sphere_log import figures, series

DESCRIPTION = """\
Draw figures of a run, from a bag (--bag, as sphere_recorder writes it) or from a sphere_plan
CSV (--plan) and optionally a sphere_simulate run of it (--run). PNG, or SVG when --out ends in
.svg; headless.

  path      planned and actual contact path in the plane
  error     tracking error against time (to the plan's point at the same time for CSVs, to the
            planned polyline for bags)
  momentum  K_1, K_2, K_3 against t with the path (the paper's Figures 3 and 4)
  rotors    rotor speeds (commanded and actual) and voltages, with their limits
  health    |M| (momentum about the contact point, fixed axes) and the no-slip residual
  trace3d   the contact trace on the ball, in body axes
  tracking  path, error and health side by side
  summary   one page with all of the above

--params gives the robot (limits; K from rotor speeds for bags). A bag with several goals is
drawn one goal at a time (from goal_status): the last by default, --goal N for goal N,
--goal all for one figure per goal (OUT_goalN.png), or --window T0:T1 for a stretch of time
[s, odometry clock]; the goals of the bag are listed on standard output."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='sphere_plot', description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--bag', help='bag directory or .mcap file')
    source.add_argument('--plan', help='sphere_plan CSV')
    parser.add_argument('--run', help='sphere_simulate CSV of the same plan (with --plan)')
    parser.add_argument('--kind', choices=figures.KINDS, default='summary')
    parser.add_argument('--params', help='parameter file of the robot')
    parser.add_argument('--title', default='', help='figure title')
    parser.add_argument('--goal', help='bags: the goal id to draw, or all (default: the last)')
    parser.add_argument('--window', help='bags: T0:T1, the stretch of time to draw [s]')
    parser.add_argument('--out', required=True, help='output .png or .svg')
    return parser


def _robot(path: str | None):
    if not path:
        return None
    from sphere_common.params_file import load_table_values
    from sphere_common.robot import ROBOT_TABLE, robot_from_flat
    return robot_from_flat(load_table_values(path, 'sphere_planner', ROBOT_TABLE))


def _window(text: str | None) -> tuple[float, float] | None:
    if not text:
        return None
    try:
        start, end = (float(v) for v in text.split(':'))
    except ValueError:
        raise SphereError(f'--window must be T0:T1 in seconds, got {text!r}') from None
    if not start < end:
        raise SphereError(f'--window {text}: T0 must be before T1')
    return start, end


def _plot_bag(args: argparse.Namespace, robot) -> None:
    """Draw a bag: its last goal, the chosen one, each one, or a window; list its goals."""
    if args.goal and args.window:
        raise SphereError('--goal and --window exclude each other')
    window = _window(args.window)
    recording = series.read_bag(args.bag, robot)
    if args.goal == 'all':
        if not recording.spans:
            raise SphereError(f'{args.bag}: no goal_status in the bag: --goal all needs it')
        out = Path(args.out)
        for span in recording.spans:
            data = series.select(recording, goal=span.goal_id)
            name = out.with_name(f'{out.stem}_goal{span.goal_id}{out.suffix}')
            figures.render(args.kind, data, str(name), args.title)
            print(f'sphere_plot: {span.describe()} -> {name}')
        return
    try:
        goal = int(args.goal) if args.goal else None
    except ValueError:
        raise SphereError(f'--goal must be a goal id or all, got {args.goal!r}') from None
    data = series.select(recording, goal=goal, window=window)
    for span in data.notes['goals']:
        print(f'sphere_plot: {span.describe()}')
    figures.render(args.kind, data, args.out, args.title)


def _plot(args: argparse.Namespace) -> None:
    if Path(args.out).suffix.lower() not in ('.png', '.svg'):
        raise SphereError('--out must end in .png or .svg')
    robot = _robot(args.params)
    if args.bag:
        if args.run:
            raise SphereError('--run goes with --plan, not with --bag')
        _plot_bag(args, robot)
        return
    data = series.from_csv(args.plan, args.run, robot.radius if robot else 1.0)
    if robot is not None:
        data.limits = (robot.rotor_speed_limit, robot.voltage_limit)
    if args.kind in ('tracking', 'error', 'health') and not args.run:
        raise SphereError(f'--kind {args.kind} needs --run')
    figures.render(args.kind, data, args.out, args.title)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_tool('sphere_plot', lambda: _plot(args))
