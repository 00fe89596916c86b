"""Live view of the sphere stack: the Foxglove bridge ``sphere_bridge`` and its 3D scene."""
