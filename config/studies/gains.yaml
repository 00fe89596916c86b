# Two planner settings on the same cases (sphere_sweep run config/studies/gains.yaml): the
# default reserve of the rotor limits left to the feedback against a larger one. The report
# shows them side by side. The robot, floor, sensors and goals are those of robustness.yaml's
# defaults (the issue-24 scenarios).
name: gains
seed: 77
cases: 100
robot: ../sphere.yaml
planner:
  grid:
    feedback.reserve: [0.2, 0.35]
