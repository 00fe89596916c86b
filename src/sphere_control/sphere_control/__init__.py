"""Planner of the Chaplygin sphere with rotors (Borisov, Kilin, Mamaev 2012).

Folders: ``curves/`` (plane paths and ball curves), ``control_law.py`` ((4.6), (4.7), (5.9)),
``timing.py`` (laws of motion and limits), ``motor.py`` (rotor speeds and voltages),
``maneuver.py`` (the rest-to-rest algorithm of Sec. 4.2), ``cli/`` (offline tools); the ROS node
is ``planner_node.py`` with its message conversions in ``ros_conversions.py``.
"""
