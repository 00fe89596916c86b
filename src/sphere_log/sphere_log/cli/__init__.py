"""Offline command-line tools for logs and plots."""
