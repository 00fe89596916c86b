# The shipped robustness study (sphere_sweep run config/studies/robustness.yaml): 1,000 cases
# of the planner's closed loop against the simulator, each a robot, floor, sensors, push and
# goal drawn around config/sphere.yaml. Case k is the same on every machine (seed and index).
# Units: SI, angles in degrees where the key says so. See docs/studies.md.
name: robustness
seed: 2026
cases: 1000
robot: ../sphere.yaml            # the planner's robot; the true one is drawn around it
robot_error:
  inertia: 0.10                  # each principal moment within +-10 %
  mass: 0.10                     # +-10 %
  axis_angle_deg: 5.0            # each rotor axis turned up to 5 degrees
rotors:
  servo_max: 0.05                # first-order servo, 0 .. 50 ms, that the planner is not told
  command_delay_max: 0.02        # 0 .. 20 ms before a command reaches the rotors
sensors:
  rate_hz: [25, 100]             # odometry and joint states (on the 100 Hz command grid)
  odom_delay_max: 0.03
  joint_states_delay_max: 0.03
  jitter_max: 0.005
  noise_position_max: 0.001      # odometry noise up to 1 mm ...
  noise_angle_deg_max: 0.3       # ... and 0.3 degree
floor:
  rolling_resistance_max: 0.01   # N m s
  spin_resistance_max: 0.001     # N m s
push:
  impulse: [0.02, 0.2]           # N s, once, in a random direction, during the goal
goals:
  length: [0.5, 2.0]             # m; required final orientation uniform on SO(3)
  corner_share: 0.5              # half the paths with 2-4 corners, half smooth curves
