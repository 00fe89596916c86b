"""Preset goal paths (pure): the paper's examples scaled to the robot, and a few test shapes.

Every preset returns (n, 2) waypoints [m] starting at the origin. ``scale`` multiplies the
lengths; the paper's shapes are in units of the ball radius R (Sec. 5 uses R = 1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sphere_common.errors import PlanningError

PRESETS = ('circle', 'slalom', 'figure8', 'square', 'random')


def preset_path(name: str, radius: float, scale: float = 1.0, seed: int = 0,
                points: int = 200) -> NDArray[np.float64]:
    """Waypoints of a preset.

    - ``circle``: (5.2) with rho = R / 2, a full circle, shifted to start at the origin.
    - ``slalom``: (5.6) with rho = 2 R, nu = R, N = 2, i.e. x = -2 R sin(y / R).
    - ``figure8``: a lemniscate of Gerono 1 m across (times scale).
    - ``square``: a 0.5 m square (times scale), a polyline with four corners.
    - ``random``: a smooth random curve (sum of five sinusoids) with the given seed.
    """
    if name not in PRESETS:
        raise PlanningError(f'unknown preset {name!r}; use one of {", ".join(PRESETS)}')
    if name == 'square':
        side = 0.5 * scale
        return np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]], dtype=float)
    u = np.linspace(0.0, 1.0, points)
    if name == 'circle':
        rho = 0.5 * radius * scale
        s = 2 * np.pi * u
        pts = np.stack([-rho * np.sin(s), rho * np.cos(s) - rho], 1)
    elif name == 'slalom':
        r = radius * scale
        tau = 4 * np.pi * u
        pts = np.stack([-2 * r * np.sin(tau), r * tau], 1)
    elif name == 'figure8':
        a = 0.5 * scale
        s = 2 * np.pi * u
        pts = np.stack([a * np.sin(s), a * np.sin(s) * np.cos(s)], 1)
    else:
        rng = np.random.default_rng(seed)
        amp = rng.normal(0.0, 0.15, (5, 2)) / np.arange(1, 6)[:, None]
        phase = rng.uniform(0, 2 * np.pi, (5, 2))
        k = np.arange(1, 6)[:, None, None]
        wave = np.sum(amp[:, None] * np.sin(2 * np.pi * k * u[None, :, None] / 2 + phase[:, None]),
                      axis=0)
        pts = scale * (np.stack([u, np.zeros_like(u)], 1) + wave - wave[0])
    return pts - pts[0]
