"""Shared pieces of the sphere stack: robot parameters, parameter tables and ROS helpers."""
