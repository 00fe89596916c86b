# The paper's non-dimensional example (Borisov, Kilin, Mamaev 2012, Sec. 5): R = 1,
# I = diag(2, 3, 4), D = m R^2 = 10. The rotor and motor figures are not in the paper; they are
# chosen so that the examples of Sec. 5 (duration 1) stay inside the limits.
/**:
  ros__parameters:
    robot:
      radius: 1.0
      mass: 10.0
      inertia: [2.0, 3.0, 4.0]
      rotor_inertia: 0.1
      rotor_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
      rotor_speed_limit: 100000.0
      voltage_limit: 10000000.0
      c_u: 1.0
      c_v: 0.1
      speed_limit: 0.0
    profile: sin2
    ball_curve: great_circle
