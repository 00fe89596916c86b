"""Logs of the sphere stack: recorder and replay of MCAP bags (issue 6) and plots (``cli/``)."""
