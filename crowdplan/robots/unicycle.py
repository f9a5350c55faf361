"""The kinematic unicycle (differential drive): angles and the exact arc of a held command.

``x' = v cos(th)``, ``y' = v sin(th)``, ``th' = w``. With ``(v, w)`` held over a
step the pose moves along a circular arc (a line when ``w = 0``), which
:func:`unicycle_arc` gives exactly. Angles follow REP-103, wrapped into
``[-pi, pi)`` by :func:`wrap_angle` (the one definition every module uses).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["unicycle_arc", "wrap_angle"]


def wrap_angle(a: ArrayLike) -> NDArray[np.float64] | float:
    """Angles wrapped into ``[-pi, pi)``."""
    out = (np.asarray(a, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi
    return float(out) if out.ndim == 0 else out


def unicycle_arc(
    x: float, y: float, th: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Pose after driving ``dt`` seconds at constant ``(v, w)``: the exact arc.

    Examples
    --------
    >>> x, y, th = unicycle_arc(0.0, 0.0, 0.0, v=1.0, w=math.pi / 2, dt=1.0)  # quarter circle
    >>> round(x, 6), round(y, 6), round(th, 6)  # radius 2 / pi
    (0.63662, 0.63662, 1.570796)
    """
    if abs(w * dt) < 1e-9:
        # The arc formula cancels badly for tiny turns; the straight line is exact to O(w dt)^2.
        mid = th + 0.5 * w * dt
        return x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), th + w * dt
    th1 = th + w * dt
    r = v / w
    return x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th)), th1
