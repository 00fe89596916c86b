"""``sphere_simulate``: drive the full dynamics with a plan's rotor inputs, write the run."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from sphere_common.cli import run_tool
from sphere_common.errors import SphereError
from sphere_common.params_file import load_table_values
from sphere_common.robot import robot_from_flat, RobotParams
from sphere_sim.compiled import integrate_compiled
from sphere_sim.dynamics import Floor, kinematics, momentum_fixed, rest_state, slip
from sphere_sim.inputs import HermiteSpeeds, SplineVoltages
from sphere_sim.integrators import integrate_adaptive, Model, Trajectory
from sphere_sim.plan_csv import read_plan
from sphere_sim.sim_params import NODE_NAME, SIM_TABLE

DESCRIPTION = """\
Simulate the Chaplygin sphere with three rotors by integrating the full equations of motion
(2.6)+(2.7) with an adaptive integrator (compiled Dormand-Prince 5(4); scipy DOP853 with
--integrator scipy). The rotors receive the plan's rotor speeds
(joined by Hermite interpolation with their derivatives from dK) or its motor voltages. The ball
starts at rest at the plan's first position and orientation.

Writes, at the plan's sample times, t,x,y,qw,qx,qy,qz,omega_x,omega_y,omega_z,K_1,K_2,K_3,
w_1,w_2,w_3,M_x,M_y,M_z,slip: M is the momentum about the contact point in fixed axes (constant
without floor friction) and slip the residual of the no-slip constraint (2.1) for the centre
velocity the integrator uses [m/s] (round-off here; the column lets any run show its health)."""

RUN_COLUMNS = ('t', 'x', 'y', 'qw', 'qx', 'qy', 'qz', 'omega_x', 'omega_y', 'omega_z', 'K_1',
               'K_2', 'K_3', 'w_1', 'w_2', 'w_3', 'M_x', 'M_y', 'M_z', 'slip')


def load_sim(path: str) -> tuple[RobotParams, Floor, dict]:
    """Robot, floor and all simulator values from a parameter file."""
    values = load_table_values(path, NODE_NAME, SIM_TABLE)
    floor = Floor(values['rolling_resistance'], values['spin_resistance'],
                  values['bearing_friction'])
    return robot_from_flat(values), floor, values


def run_plan(plan: dict[str, NDArray[np.float64]], planner_robot: RobotParams,
             true_robot: RobotParams, floor: Floor, mode: str, rtol: float,
             integrator: str = 'compiled') -> Trajectory:
    """Integrate the true robot driven by the plan's inputs (speeds or voltages).

    ``integrator``: ``compiled`` (numba Dormand-Prince 5(4), :mod:`sphere_sim.compiled`) or
    ``scipy`` (DOP853 on the numpy right-hand side, the reference).
    """
    t = plan['t']
    y0 = rest_state(plan['x'][0], plan['y'][0],
                    (plan['qw'][0], plan['qx'][0], plan['qy'][0], plan['qz'][0]))
    if mode == 'speed':
        w = np.column_stack([plan['w_1'], plan['w_2'], plan['w_3']])
        dk = np.column_stack([plan['dK_1'], plan['dK_2'], plan['dK_3']])
        dw = planner_robot.rotor_speeds(dk)
        model = Model(true_robot, floor, 'speed', speeds=HermiteSpeeds(t, w, dw))
        y0[12:15] = w[0]
    else:
        u = np.column_stack([plan['u_1'], plan['u_2'], plan['u_3']])
        model = Model(true_robot, floor, 'voltage', voltages=SplineVoltages(t, u))
    run = integrate_compiled if integrator == 'compiled' else integrate_adaptive
    return run(model, y0, t, rtol=rtol, atol=rtol * 1e-2)


def write_run(path: str | Path, robot: RobotParams, model_floor: Floor,
              traj: Trajectory) -> None:
    """Write the run CSV with the health columns M and slip."""
    with open(path, 'w', newline='') as handle:
        writer = csv.writer(handle, lineterminator='\n')
        writer.writerow(RUN_COLUMNS)
        for t, y in zip(traj.t, traj.y):
            k = robot.momentum(y[12:15])
            m = momentum_fixed(robot, y)
            dxy, _ = kinematics(robot, y)
            row = np.concatenate([[t], y[0:2], y[2:6], y[6:9], k, y[12:15], m,
                                  [slip(robot, y, dxy)]])
            writer.writerow([repr(float(v)) for v in row])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='sphere_simulate', description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params', required=True, help='ROS parameter YAML file (the robot '
                        'the plan was made for; also the floor settings)')
    parser.add_argument('--plan', required=True, help='sphere_plan CSV')
    parser.add_argument('--out', required=True, help='output CSV')
    parser.add_argument('--input', choices=('speed', 'voltage'), default='speed',
                        help='drive the rotors by speed (default) or by voltage')
    parser.add_argument('--rtol', type=float, default=1e-10, help='relative tolerance')
    parser.add_argument('--truth', help='parameter file of the true robot (default: --params)')
    parser.add_argument('--integrator', choices=('compiled', 'scipy'), default='compiled',
                        help='compiled Dormand-Prince 5(4) (default, fast) or scipy DOP853 '
                        '(reference)')
    return parser


def _simulate(args: argparse.Namespace) -> None:
    if not (args.rtol > 0 and args.rtol < 1):
        raise SphereError(f'--rtol must be in (0, 1), got {args.rtol}')
    planner_robot, floor, _ = load_sim(args.params)
    true_robot = load_sim(args.truth)[0] if args.truth else planner_robot
    plan = read_plan(args.plan)
    traj = run_plan(plan, planner_robot, true_robot, floor, args.input, args.rtol,
                    args.integrator)
    write_run(args.out, true_robot, floor, traj)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_tool('sphere_simulate', lambda: _simulate(args))
