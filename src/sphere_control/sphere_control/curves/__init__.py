"""Curves of the maneuver: the contact path on the plane and the contact trace on the ball.

A curve is evaluated as a *jet*: an array of shape (4, n, d) holding the point and its first
three derivatives with respect to the curve parameter at n parameter values.
"""
