"""The wheelchair MPC's per-step QP data: speed polygons, input planes, body planes (compiled).

:class:`~crowdplan.tracking.wheelchair.WheelchairMPC` calls these every step; each is
stated in its docstring and in ``docs/design/wheelchair-mpc.md``.
"""

from __future__ import annotations

import functools
import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["speed_polygon"]


def speed_polygon(
    directions: ArrayLike, v_max: float, sides: int, halfwidth: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Speed-limit polygons inscribed in ``|u| <= v_max``, one per direction.

    Face 0 has its normal along the direction (angle, rad) and vertices at
    ``+-halfwidth``; the other ``sides - 1`` faces split the rest of the circle
    evenly.  Returns ``G (n, sides, 2)`` and ``g (n, sides)``: ``G u <= g``.

    Examples
    --------
    >>> G, g = speed_polygon([0.0], 0.55, 16, np.radians(3))
    >>> G[0, 0].tolist(), round(float(g[0, 0]), 4)
    ([1.0, 0.0], 0.5492)
    """
    phi = np.asarray(directions, dtype=float).reshape(-1)
    rel, off = _polygon_faces(int(sides), float(halfwidth))
    ang = phi[:, None] + rel[None, :]
    G = np.empty((len(phi), sides, 2))
    np.cos(ang, out=G[:, :, 0])
    np.sin(ang, out=G[:, :, 1])
    return G, np.tile(v_max * off, (len(phi), 1))


@nb.njit(cache=True, nogil=True)
def _input_planes(theta, ubar, ref, p, gain, v_max, rel, off, v_reverse, du_max, u_now):
    """Per stage, the speed polygon, the reverse row and the predicted heading (compiled).

    ``ubar (N, 2)``: the previous plan's inputs shifted by one stage; ``ref``
    ``(1, 2)`` or ``(N + 1, 2)``: P's references; ``rel, off``:
    :func:`_polygon_faces`.  Returns ``G (N, F, 2)``, ``g (N, F)``, the
    headings ``th_0 .. th_{N-1}`` at the start of each stage (``th_0 =
    theta``) and the turn drift ``d_1 .. d_{N-1}`` (design notes, "Turn
    drift"): ``(R(th_k - th_{k-1}) - I) ubar_{k-1}``.

    * Speed limit (design notes, "Speed limit"): stage ``k``'s polygon is
      :func:`speed_polygon` about the direction of ``ubar_k``; where that is
      below 1e-3 m/s, the direction to the stage's reference; where that too is
      undefined, the heading ``theta``.
    * Headings: each stage holds the ``(v, w)`` of the point-P law for its
      input at the heading the stage starts with, which is what the chair
      executes: ``th_{k+1} = th_k + gain (u_y cos th_k - u_x sin th_k)``,
      ``gain = tau / epsilon``.
    * Reverse limit (``v_reverse`` >= 0; negative: no row), design notes
      "Reverse limit": stage ``k``'s last row is ``-e_k . u_k <= max(v_reverse,
      r - (k + 1) 0.75 du_max)`` with ``e_k`` the stage's heading and ``r`` the
      reverse speed now: a chair already reversing faster must slow down, at
      3/4 of the comfort limit.  Along any fixed direction the per-axis rate
      limit allows a change of ``du_max`` per step, so the ramp alone does not
      make the QP infeasible; the quarter left is room for the solver's
      back-off and the heading's change along the horizon (at the full limit
      the ramp was infeasible by the back-off).
    """
    n, sides = len(ubar), len(rel)
    faces = sides + (1 if v_reverse >= 0.0 else 0)
    G, g, headings = np.empty((n, faces, 2)), np.empty((n, faces)), np.empty(n)
    th = theta
    for k in range(n):
        dx, dy = ubar[k, 0], ubar[k, 1]
        if math.hypot(dx, dy) < 1e-3:
            r = min(k, len(ref) - 1)
            dx, dy = ref[r, 0] - p[0], ref[r, 1] - p[1]
        phi = theta if math.hypot(dx, dy) < 1e-9 else math.atan2(dy, dx)
        for j in range(sides):
            G[k, j, 0], G[k, j, 1] = math.cos(phi + rel[j]), math.sin(phi + rel[j])
            g[k, j] = v_max * off[j]
        headings[k] = th
        th += gain * (ubar[k, 1] * math.cos(th) - ubar[k, 0] * math.sin(th))
    drift = np.empty((n - 1, 2))
    for k in range(n - 1):  # over stage k: dth = th_{k+1} - th_k
        dth = headings[k + 1] - headings[k]
        c, s = math.cos(dth) - 1.0, math.sin(dth)
        drift[k, 0] = c * ubar[k, 0] - s * ubar[k, 1]
        drift[k, 1] = s * ubar[k, 0] + c * ubar[k, 1]
    if faces > sides:
        now = -(math.cos(theta) * u_now[0] + math.sin(theta) * u_now[1])
        for k in range(n):
            G[k, sides, 0], G[k, sides, 1] = -math.cos(headings[k]), -math.sin(headings[k])
            g[k, sides] = max(v_reverse, now - 0.75 * du_max * (k + 1))
    return G, g, headings, drift


@nb.njit(cache=True, nogil=True)
def _body_qp_data(headings, tau, normals, h_p, bn, b0, axle, hard, soft):
    """The (P, axle) QP's stage matrices and planes (design notes, "Footprint"), compiled.

    ``normals, h_p``: P's planes, offsets already relative to P; ``bn, b0``:
    the axle's planes through each obstacle's closest point.  Returns ``B (N,
    4, 2)`` (P moves with ``u``, the axle along its heading ``e_k``: ``tau e_k
    e_k^T u``), the hard planes ``H (m_p + m_b, 4)``, ``h`` relative to (P,
    axle), the soft planes' ``S (m_b, 4)``, ``s`` relative to the axle, and,
    in world coordinates, the axle's hard offsets (``b0`` less the smaller of
    ``hard`` and the distance now) and soft offsets (``b0 - soft``; as the hard
    plane when inside or touching).
    """
    n, m_p, m_b = len(headings), len(h_p), len(b0)
    B = np.zeros((n, 4, 2))
    for k in range(n):
        c, s = math.cos(headings[k]), math.sin(headings[k])
        B[k, 0, 0] = B[k, 1, 1] = tau
        B[k, 2, 0], B[k, 2, 1] = tau * c * c, tau * c * s
        B[k, 3, 0], B[k, 3, 1] = tau * s * c, tau * s * s
    H, h = np.zeros((m_p + m_b, 4)), np.empty(m_p + m_b)
    S, s_rel = np.zeros((m_b, 4)), np.empty(m_b)
    hard_off, soft_off = np.empty(m_b), np.empty(m_b)
    for i in range(m_p):
        H[i, 0], H[i, 1], h[i] = normals[i, 0], normals[i, 1], h_p[i]
    for i in range(m_b):
        at = bn[i, 0] * axle[0] + bn[i, 1] * axle[1]
        dist = b0[i] - at  # 0 if touching or inside
        hard_off[i] = b0[i] - min(hard, dist)
        soft_off[i] = b0[i] - soft if dist > 0 else b0[i]
        H[m_p + i, 2], H[m_p + i, 3] = bn[i, 0], bn[i, 1]
        S[i, 2], S[i, 3] = bn[i, 0], bn[i, 1]
        h[m_p + i], s_rel[i] = hard_off[i] - at, soft_off[i] - at
    return B, H, h, S, s_rel, hard_off, soft_off


@functools.lru_cache(maxsize=16)
def _polygon_faces(sides: int, halfwidth: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Face normal angles relative to the direction, and face offsets for ``v_max = 1``."""
    gap = (2 * math.pi - 2 * halfwidth) / (sides - 1)
    rel = np.concatenate(([0.0], halfwidth + (np.arange(1, sides) - 0.5) * gap))
    off = np.concatenate(([math.cos(halfwidth)], np.full(sides - 1, math.cos(gap / 2))))
    rel.flags.writeable = off.flags.writeable = False  # shared by every call
    return rel, off
