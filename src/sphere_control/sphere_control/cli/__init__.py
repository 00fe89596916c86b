"""Offline command-line tools of the planner."""
