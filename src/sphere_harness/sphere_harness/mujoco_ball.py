"""The ball with three rotors in MuJoCo, built as carefully as MuJoCo allows (benchmark only).

- A free body (the shell) with a sphere geom of radius R on a plane; three child bodies on hinge
  joints along the rotor axes n_k at the centre. The rotors have axial inertia i, a transverse
  inertia i/2 and a small mass; the shell gets the rest, so that the total mass is m and the
  total central inertia is I (the paper's I is that of the whole system).
- Contact: condim 3 with elliptic cones (condim 4 would add torsional friction and block the
  spin about the vertical these maneuvers need), friction 100 (the slalom needs about 75 at
  g = 9.81), noslip iterations, a stiff contact (solref time constant 2 timesteps, critically
  damped; hard solimp), the RK4 integrator.
- Rotors: motor actuators. Each step, the torque is chosen by shooting so that the rotor speeds
  relative to the shell at the end of the step equal the prescribed ones: one trial step with
  the previous torques, one Newton correction with the step's control Jacobian d omega / d tau
  (computed once by finite differences: it is h times the inverse rotor inertia block and
  barely changes), then the real step. The torque is constant within a step (zero-order hold),
  which makes the rotor momentum exact at step ends and second-order accurate in between; a
  delayed, interpolated control history (``nsample``/``delay``/``interp``) would act one step
  late, so it does not combine with this shooting.

The rotor speeds come from the same function of time as the other integrators receive.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np


def _quat_z_to(n: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) rotating e_z onto the unit vector n."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ n)
    if c < -1 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, n)
    q = np.array([1.0 + c, *axis])
    return q / np.linalg.norm(q)


def model_xml(robot, h: float, friction: float = 100.0, noslip: int = 10,
              rotor_mass_fraction: float = 1e-3, impratio: float = 1.0) -> str:
    """MJCF of the robot on a plane with time step h."""
    n_axes = np.asarray(robot.N, dtype=float)
    i_r = robot.rotor_inertia
    m_r = rotor_mass_fraction * robot.mass
    rotors_inertia = sum(i_r / 2 * (np.eye(3) - np.outer(n, n)) + i_r * np.outer(n, n)
                         for n in n_axes)
    shell = np.diag(robot.inertia) - rotors_inertia
    if np.min(np.linalg.eigvalsh(shell)) <= 0:
        raise ValueError('rotor inertia too large for the given total inertia')
    full = ' '.join(f'{v:.17g}' for v in (shell[0, 0], shell[1, 1], shell[2, 2], shell[0, 1],
                                          shell[0, 2], shell[1, 2]))
    rotors = []
    for k, n in enumerate(n_axes):
        q = ' '.join(f'{v:.17g}' for v in _quat_z_to(n))
        rotors.append(f"""
        <body name="rotor{k}" pos="0 0 0" quat="{q}">
          <joint name="rotor{k}" type="hinge" axis="0 0 1"/>
          <inertial pos="0 0 0" mass="{m_r:.17g}"
                    diaginertia="{i_r / 2:.17g} {i_r / 2:.17g} {i_r:.17g}"/>
        </body>""")
    actuators = ''.join(f'<motor joint="rotor{k}" gear="1" ctrllimited="false"/>'
                        for k in range(3))
    return f"""
<mujoco model="chaplygin_ball">
  <compiler inertiafromgeom="false"/>
  <option timestep="{h:.17g}" integrator="RK4" cone="elliptic" gravity="0 0 -9.81"
          noslip_iterations="{noslip}" noslip_tolerance="1e-14" iterations="100"
          tolerance="1e-14" solver="Newton" impratio="{impratio:.17g}"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" condim="3" friction="{friction} 0 0"
          solref="{2 * h:.17g} 1" solimp="0.9999 0.99999 0.0001 0.5 2"/>
    <body name="ball" pos="0 0 {robot.radius:.17g}">
      <freejoint name="ball"/>
      <inertial pos="0 0 0" mass="{robot.mass - 3 * m_r:.17g}" fullinertia="{full}"/>
      <geom name="shell" type="sphere" size="{robot.radius:.17g}" condim="3"
            friction="{friction} 0 0" solref="{2 * h:.17g} 1"
            solimp="0.9999 0.99999 0.0001 0.5 2"/>{''.join(rotors)}
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""


class MujocoBall:
    """A MuJoCo run of the robot whose rotor speeds follow ``speeds(t) -> omega``."""

    def __init__(self, robot, h: float, **xml_options) -> None:
        self.robot = robot
        self.h = h
        self.model = mujoco.MjModel.from_xml_string(model_xml(robot, h, **xml_options))
        self.data = mujoco.MjData(self.model)
        self.rotor_dofs = np.array([self.model.jnt_dofadr[self.model.joint(f'rotor{k}').id]
                                    for k in range(3)])

    def reset(self, xy, quat_wxyz, rotor_speeds) -> None:
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[0:3] = (xy[0], xy[1], self.robot.radius)
        d.qpos[3:7] = quat_wxyz
        d.qvel[:] = 0.0
        d.qvel[self.rotor_dofs] = rotor_speeds
        d.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, d)

    def _save(self):
        d = self.data
        return d.time, d.qpos.copy(), d.qvel.copy(), d.qacc_warmstart.copy()

    def _load(self, saved) -> None:
        d = self.data
        d.time = saved[0]
        d.qpos[:] = saved[1]
        d.qvel[:] = saved[2]
        d.qacc_warmstart[:] = saved[3]

    def _jacobian(self, tau) -> np.ndarray:
        saved = self._save()
        jac = np.empty((3, 3))
        self.data.ctrl[:] = tau
        mujoco.mj_step(self.model, self.data)
        base = self.data.qvel[self.rotor_dofs].copy()
        for k in range(3):
            self._load(saved)
            self.data.ctrl[:] = tau
            self.data.ctrl[k] += 1.0
            mujoco.mj_step(self.model, self.data)
            jac[:, k] = self.data.qvel[self.rotor_dofs] - base
        self._load(saved)
        return jac

    def run(self, speeds, t_end: float) -> dict:
        """Step to t_end; returns the final centre (x, y), max no-slip residual, wall time."""
        m, d = self.model, self.data
        n_steps = int(round(t_end / self.h))
        tau = np.zeros(3)
        t0 = time.perf_counter()
        jac_inv = np.linalg.inv(self._jacobian(tau))
        slip_max = 0.0
        dofs = self.rotor_dofs
        rad = self.robot.radius
        rot = np.empty(9)
        for step in range(n_steps):
            target = speeds((step + 1) * self.h)
            saved = self._save()
            d.ctrl[:] = tau
            mujoco.mj_step(m, d)
            tau = tau + jac_inv @ (target - d.qvel[dofs])
            self._load(saved)
            d.ctrl[:] = tau
            mujoco.mj_step(m, d)
            # contact-point velocity v_centre + omega x (-R e_z), omega in world axes
            mujoco.mju_quat2Mat(rot, d.qpos[3:7])
            om = rot.reshape(3, 3) @ d.qvel[3:6]
            v = d.qvel[0:3]
            slip = np.sqrt((v[0] - om[1] * rad) ** 2 + (v[1] + om[0] * rad) ** 2 + v[2] ** 2)
            slip_max = max(slip_max, float(slip))
        wall = time.perf_counter() - t0
        return {'xy': d.qpos[0:2].copy(), 'slip_max': slip_max, 'wall_s': wall,
                'steps': n_steps}
