"""``sphere_plan``: plan a rest-to-rest maneuver offline and write the plan CSV."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
import sys
from typing import Sequence

import numpy as np

from sphere_common.cli import run_tool
from sphere_common.errors import SphereError
from sphere_common.params_file import load_table_values
from sphere_common.robot import robot_from_flat
from sphere_control.curves.waypoints import PATH_MODES
from sphere_control.maneuver import Plan
from sphere_control.plan_io import write_plan_csv
from sphere_control.planner_params import NODE_NAME, options_from, PLANNER_TABLE
from sphere_control.planning import EXAMPLES, plan_example, plan_waypoints, PlanOptions
from sphere_control.timing import PROFILES

DESCRIPTION = """\
Plan a rest-to-rest maneuver of the Chaplygin sphere with three rotors (Borisov, Kilin, Mamaev
2012, Sec. 4.2) and write it as CSV: one row per sample with the planned contact point,
orientation, angular velocity, gyrostatic momentum K and K', rotor speeds and motor voltages.

Either --example circle|slalom (the paper's Sec. 5.1 and 5.2, duration 1) or --path FILE (a CSV
with a header and columns x,y in metres). The robot, its limits and the planner options come
from the parameter file (the /** and sphere_planner sections)."""


def parse_vector(text: str, size: int, what: str) -> np.ndarray:
    """Parse 'a,b,c,...' into a float array of the given size."""
    try:
        values = np.array([float(v) for v in text.split(',')])
    except ValueError:
        raise SphereError(f'{what} must be {size} comma-separated numbers, got {text!r}')
    if values.size != size:
        raise SphereError(f'{what} must have {size} components, got {values.size}')
    return values


def read_path_csv(path: str | Path) -> np.ndarray:
    """Waypoints from a CSV with a header that has columns x and y [m]."""
    try:
        with open(path, newline='') as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise SphereError(f'cannot read path {path}: {exc.strerror}')
    if not rows:
        raise SphereError(f'{path}: empty file (expected a header with x,y)')
    header = [h.strip() for h in rows[0]]
    if 'x' not in header or 'y' not in header:
        raise SphereError(f'{path}: header must name columns x and y, got {",".join(header)}')
    ix, iy = header.index('x'), header.index('y')
    points = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            points.append((float(row[ix]), float(row[iy])))
        except (ValueError, IndexError):
            raise SphereError(f'{path}:{line}: x,y must be numbers, got {row!r}')
    return np.array(points, dtype=float).reshape(-1, 2)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='sphere_plan', description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params', required=True, help='ROS parameter YAML file')
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--example', choices=EXAMPLES, help="one of the paper's examples")
    source.add_argument('--path', help='CSV of waypoints with columns x,y [m]')
    parser.add_argument('--initial-orientation', metavar='W,X,Y,Z',
                        help='initial orientation quaternion (default identity)')
    parser.add_argument('--final-orientation', metavar='W,X,Y,Z',
                        help='required final orientation quaternion (default free)')
    parser.add_argument('--duration', type=float, help='duration [s] (default: shortest)')
    parser.add_argument('--dt', type=float, required=True, help='sample step [s]')
    parser.add_argument('--out', required=True, help='output CSV ("-" for stdout)')
    parser.add_argument('--ball-curve', choices=('no_spin', 'great_circle'))
    parser.add_argument('--path-mode', choices=PATH_MODES)
    parser.add_argument('--corner-tolerance', type=float, metavar='M',
                        help='path mode rounded: how far a corner may be cut [m]')
    parser.add_argument('--motor-law', choices=('exact', 'paper'))
    parser.add_argument('--profile', choices=PROFILES,
                        help='law of motion (default: from the parameter file, topp)')
    return parser


def make_plan(args: argparse.Namespace) -> Plan:
    """Return the plan the command line asks for."""
    values = load_table_values(args.params, NODE_NAME, PLANNER_TABLE)
    robot = robot_from_flat(values)
    base = options_from(values)
    if args.example:
        return plan_example(args.example, robot, args.motor_law or base.motor_law)
    options = PlanOptions(ball_curve=args.ball_curve or base.ball_curve,
                          path_mode=args.path_mode or base.path_mode,
                          corner_angle=base.corner_angle,
                          corner_tolerance=args.corner_tolerance
                          if args.corner_tolerance is not None else base.corner_tolerance,
                          profile=args.profile or base.profile,
                          orientation_method=base.orientation_method,
                          motor_law=args.motor_law or base.motor_law,
                          duration=args.duration if args.duration is not None
                          else base.duration)
    q0 = (parse_vector(args.initial_orientation, 4, '--initial-orientation')
          if args.initial_orientation else np.array([1.0, 0.0, 0.0, 0.0]))
    qf = (parse_vector(args.final_orientation, 4, '--final-orientation')
          if args.final_orientation else None)
    return plan_waypoints(read_path_csv(args.path), robot, q0, qf, options)


def _plan(args: argparse.Namespace) -> None:
    if args.example and (args.initial_orientation or args.final_orientation
                         or args.duration is not None):
        raise SphereError('--example fixes the orientation and duration (as in the paper); '
                          'drop --initial-orientation, --final-orientation, --duration')
    plan = make_plan(args)
    table = plan.sample(plan.times(args.dt))
    write_plan_csv(table, sys.stdout if args.out == '-' else args.out)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_tool('sphere_plan', lambda: _plan(args))
