"""Offline command-line tools of the simulator."""
