# The default robot in SI units (docs/model.md, "The default robot"): a 0.15 m,
# 3 kg ball with I / (m R^2) = 0.2, 0.3, 0.4 as in the paper and three reaction wheels on
# mutually orthogonal axes tilted away from the principal axes.
# `/**` applies to every node in any namespace, so the planner and the simulator read the same
# robot. Node settings are under `/**` too (their names differ per node; a node ignores the
# others'): rcl ranks a `/**/node_name` section above command-line `-p`, so keys kept here can
# still be overridden with `-p name:=value`.
/**:
  ros__parameters:
    robot:
      radius: 0.15
      mass: 3.0
      inertia: [0.0135, 0.02025, 0.027]
      rotor_inertia: 0.00057
      # rows n_1, n_2, n_3 (unit, non-coplanar), body axes
      rotor_axes: [0.816496580927726, 0.0, 0.5773502691896258,
                   -0.408248290463863, 0.7071067811865476, 0.5773502691896258,
                   -0.408248290463863, -0.7071067811865476, 0.5773502691896258]
      rotor_speed_limit: 550.0
      voltage_limit: 24.0
      c_u: 0.025
      c_v: 0.0007
      speed_limit: 0.0
    # planner (sphere_planner, sphere_plan)
    final_orientation: free
    duration: 0.0
    ball_curve: no_spin
    path_mode: auto
    corner_angle_deg: 30.0
    profile: topp
    orientation_method: spread
    motor_law: exact
    command_rate_hz: 100.0
    odom_timeout: 0.5
    # simulator (sphere_sim, sphere_simulate)
    input: speed
    stream_follow: ideal
    physics_rate_hz: 1000.0
    publish_rate_hz: 50.0
    real_time_factor: 1.0
    command_timeout: 0.5
