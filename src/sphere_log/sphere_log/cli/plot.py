"""``sphere_plot``: figures from a bag or from ``sphere_plan``/``sphere_simulate`` CSVs."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
from typing import Sequence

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

--params gives the robot (limits; K from rotor speeds for bags)."""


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
    parser.add_argument('--out', required=True, help='output .png or .svg')
    return parser


def _robot(path: str | None):
    if not path:
        return None
    from sphere_common.params_file import load_table_values
    from sphere_common.robot import ROBOT_TABLE, robot_from_flat
    return robot_from_flat(load_table_values(path, 'sphere_planner', ROBOT_TABLE))


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if Path(args.out).suffix.lower() not in ('.png', '.svg'):
            raise SphereError('--out must end in .png or .svg')
        robot = _robot(args.params)
        if args.bag:
            if args.run:
                raise SphereError('--run goes with --plan, not with --bag')
            data = series.from_bag(args.bag, robot)
        else:
            data = series.from_csv(args.plan, args.run, robot.radius if robot else 1.0)
            if robot is not None:
                data.limits = (robot.rotor_speed_limit, robot.voltage_limit)
            if args.kind in ('tracking', 'error', 'health') and not args.run:
                raise SphereError(f'--kind {args.kind} needs --run')
        figures.render(args.kind, data, args.out, args.title)
    except SphereError as exc:
        print(f'sphere_plot: error: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
