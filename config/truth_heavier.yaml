# A "true" robot for the simulator that differs from config/sphere.yaml: inertia and mass 10 %
# larger and each rotor axis turned by 2 degrees. Give it to the simulator only, after
# sphere.yaml: sphere_sim --ros-args --params-file config/sphere.yaml
#   --params-file config/truth_heavier.yaml
/**/sphere_sim:
  ros__parameters:
    robot:
      mass: 3.3
      inertia: [0.01485, 0.022275, 0.0297]
      rotor_axes: [0.836148427087, 0.0, 0.548503243271,
                   -0.407999596636, 0.684603651086, 0.604031596909,
                   -0.407999596636, -0.728748410596, 0.549965529101]
