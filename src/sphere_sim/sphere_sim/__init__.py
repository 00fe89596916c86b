"""Simulator of the Chaplygin sphere with three rotors.

``dynamics.py`` holds the equations of motion (2.6)+(2.7) and the health checks,
``integrators.py`` the adaptive and fixed-step integrators, ``inputs.py`` the rotor inputs,
``cli/`` the offline tool and ``sim_node.py`` the ROS node (conversions in
``ros_conversions.py``). None of it shares code with the planner's control law.
"""
