"""A vectorised numpy social-force crowd, with walls from the occupancy grid.

The social force model (Helbing & Molnár, "Social force model for pedestrian
dynamics", Phys. Rev. E 51, 4282, 1995) with the pedestrian interaction of
Moussaïd et al., "Experimental study of the behavioural mechanisms underlying
self-organization in human crowds", Proc. R. Soc. B 276, 2755 (2009).  Per unit
mass, person ``i`` feels a **driving** force ``(v_pref_i - v_i) / tau``
(``tau = 0.5 s``); the **people** force of Moussaïd 2009 from every other person
(deceleration and a turn away from the side they are on, driven by the relative
velocity; the paper's ``A = 4.5 m/s^2``, ``gamma = 0.35``, ``n = 2``, ``n' = 3``,
``lambda = 2``); a **wall** force ``U exp(-g / R) n`` from the nearest obstacle
cell (``U = 10 m/s^2``, ``R = 0.2 m``, lightsfm's values); and the **robot**,
when visible, as one more person.  Speeds are capped at 1.3 x the preferred
speed; integration is semi-implicit Euler.  A hard-contact safeguard (a few
position-based Jacobi sweeps) pushes overlapping people apart and out of walls;
the robot is never moved.

It models goal seeking with inertia, anticipation of people and of a visible
robot, walls and non-overlapping bodies; not groups, passing-side conventions,
crowd pressure or noise, and like every force model it can jam in dense
counter-flows.  The forces' formulas and each choice:
``docs/design/crowd-simulation.md``.

Examples
--------
>>> from crowdplan.humans.scenarios import circle_crossing
>>> sim = SocialForceSimulator()
>>> _ = sim.reset(circle_crossing(4, radius=3.0, seed=2), seed=0)
>>> for _ in range(150):
...     people = sim.step(0.1)
>>> bool(sim.arrivals.all())
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, positive, validate
from crowdplan.core.plugins import CROWD_SIMULATORS
from crowdplan.humans.scenarios import Scenario
from crowdplan.humans.simulation import CrowdSimulator, RobotState
from crowdplan.maps.grid import OccupancyGrid

__all__ = ["SocialForceConfig", "SocialForceSimulator"]

_REFERENCE_RADIUS = 0.3  # the radius for which Moussaid's d is the centre distance, m


@dataclass(frozen=True)
class SocialForceConfig:
    """Parameters of the social-force backend (module notes give the sources).

    Parameters
    ----------
    tau : float
        Relaxation time to the preferred velocity, s.
    a : float
        Strength ``A`` of the interaction between people, m/s^2.
    gamma, n, n_prime, lam : float
        Moussaïd et al.'s ``gamma`` (range per unit of ``|D|``), ``n`` (angular
        width of turning), ``n'`` (angular width of deceleration) and ``lambda``
        (weight of the relative velocity).
    wall_strength : float
        ``U``, wall repulsion at contact, m/s^2.
    wall_range : float
        ``R``, decay length of the wall repulsion, m.
    max_speed_factor : float
        Speed cap = factor x preferred speed.
    cutoff : float
        People farther apart than this (m, centre distance) exert no force.
    contact_iterations : int
        Most sweeps of the hard-contact projection per step (0 disables it); they
        stop as soon as nothing overlaps.
    """

    tau: float = positive(0.5)
    a: float = positive(4.5)
    gamma: float = positive(0.35)
    n: float = positive(2.0)
    n_prime: float = positive(3.0)
    lam: float = positive(2.0)
    wall_strength: float = nonnegative(10.0)
    wall_range: float = positive(0.2)
    max_speed_factor: float = positive(1.3)
    cutoff: float = positive(8.0)
    contact_iterations: int = integer(40, ge=0)

    def __post_init__(self) -> None:
        validate(self)


class _Walls:
    """Nearest obstacle cell of every grid cell, for wall forces and contact."""

    def __init__(self, grid: OccupancyGrid) -> None:
        self.grid = grid
        obstacles = grid.obstacle_mask()
        self.empty = not obstacles.any()
        if self.empty:
            return
        # Index of the nearest obstacle cell (for free cells) and nearest free cell
        # (for obstacle cells, to get people out of a wall they were pushed into).
        _, self.nearest_obstacle = distance_transform_edt(~obstacles, return_indices=True)
        self.obstacles = obstacles
        if obstacles.all():
            self.nearest_free = None
        else:
            _, self.nearest_free = distance_transform_edt(obstacles, return_indices=True)

    def nearest(self, positions: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Per person: distance to the nearest obstacle square (m), unit normal away from
        it (world), and whether the centre is inside an obstacle cell."""
        g = self.grid
        uv = g.world_to_grid(positions)
        ix = np.clip(np.floor(uv[:, 0]).astype(np.int64), 0, g.width - 1)
        iy = np.clip(np.floor(uv[:, 1]).astype(np.int64), 0, g.height - 1)
        inside = self.obstacles[iy, ix]
        oy, ox = self.nearest_obstacle[0][iy, ix], self.nearest_obstacle[1][iy, ix]
        q = np.column_stack([np.clip(uv[:, 0], ox, ox + 1), np.clip(uv[:, 1], oy, oy + 1)])
        away = positions - g.grid_to_world(q)
        dist = np.hypot(away[:, 0], away[:, 1])
        normal = np.divide(away, dist[:, None], out=np.zeros_like(away), where=dist[:, None] > 0)
        if inside.any() and self.nearest_free is not None:
            fy, fx = self.nearest_free[0][iy, ix], self.nearest_free[1][iy, ix]
            out = g.cell_to_world(np.column_stack([fx, fy])) - positions
            n_out = np.hypot(out[:, 0], out[:, 1])
            normal[inside] = out[inside] / np.maximum(n_out[inside, None], 1e-12)
            dist[inside] = -n_out[inside]  # negative: how deep inside
        return dist, normal, inside


@CROWD_SIMULATORS.register("social_force", summary="Helbing's social force model")
class SocialForceSimulator(CrowdSimulator):
    """Social-force crowd (numpy, all pairs); see the module notes for the model.

    Cost per step is O(N^2) in time and memory (fine for N up to a few hundred).

    Parameters
    ----------
    config : SocialForceConfig, optional
    robot_visible : bool or None
        Override the scenario's setting (see :class:`CrowdSimulator`).
    """

    name = "social_force"

    def __init__(
        self, config: SocialForceConfig | None = None, *, robot_visible: bool | None = None
    ):
        super().__init__(robot_visible=robot_visible)
        if config is not None and not isinstance(config, SocialForceConfig):
            raise InvalidArgument(
                f"config must be a SocialForceConfig, got {type(config).__name__}"
            )
        self.config = config or SocialForceConfig()

    def _start(self, scenario: Scenario, rng: np.random.Generator) -> None:
        self._walls = _Walls(scenario.grid) if scenario.grid is not None else None

    # ------------------------------------------------------------- forces
    def _pair_forces(
        self, p: NDArray, v: NDArray, r: NDArray, q: NDArray, u: NDArray, r_q: NDArray
    ) -> NDArray:
        """Sum of the interactions of the others at ``q`` (velocities ``u``) on each of ``p``.

        Pairs at zero distance (a person and itself) contribute nothing.
        """
        c = self.config
        diff = q[None, :, :] - p[:, None, :]  # from me (row) to the other (column)
        centre = np.hypot(diff[..., 0], diff[..., 1])
        active = (centre > 1e-9) & (centre < c.cutoff)
        e = np.divide(diff, centre[..., None], out=np.zeros_like(diff), where=active[..., None])
        d = centre - r[:, None] - r_q[None, :] + 2 * _REFERENCE_RADIUS
        interaction = c.lam * (v[:, None, :] - u[None, :, :]) + e
        length = np.hypot(interaction[..., 0], interaction[..., 1])
        active &= length > 1e-9
        t = np.divide(
            interaction, length[..., None], out=np.zeros_like(diff), where=active[..., None]
        )
        # Signed angle from t to e, in (-pi, pi].
        theta = np.arctan2(
            t[..., 0] * e[..., 1] - t[..., 1] * e[..., 0], np.einsum("ijk,ijk->ij", t, e)
        )
        b = np.where(active, c.gamma * length, 1.0)
        decay = np.exp(-np.maximum(d, 0.0) / b)
        slow = decay * np.exp(-((c.n_prime * b * theta) ** 2))
        turn = np.where(theta >= 0, 1.0, -1.0) * decay * np.exp(-((c.n * b * theta) ** 2))
        left = np.stack([-t[..., 1], t[..., 0]], axis=-1)
        force = -c.a * (slow[..., None] * t + turn[..., None] * left)
        return np.where(active[..., None], force, 0.0).sum(axis=1)

    def _wall_forces(self, p: NDArray, r: NDArray) -> NDArray:
        if self._walls is None or self._walls.empty:
            return np.zeros_like(p)
        c = self.config
        dist, normal, _ = self._walls.nearest(p)
        gap = dist - r
        magnitude = c.wall_strength * np.exp(-np.maximum(gap, 0.0) / c.wall_range)
        return magnitude[:, None] * normal

    # ------------------------------------------------------------ contact
    def _resolve_contacts(self, p: NDArray, r: NDArray, robot: RobotState | None) -> NDArray:
        """Jacobi sweeps of position projection until nothing overlaps (or the sweeps run out)."""
        p = p.copy()
        i, j = np.triu_indices(len(p), 1)
        walls = self._walls if self._walls is not None and not self._walls.empty else None
        for _ in range(int(self.config.contact_iterations)):
            d = p[i] - p[j]
            dist = np.hypot(d[:, 0], d[:, 1])
            overlap = r[i] + r[j] - dist
            hit = overlap > 0
            moved = bool(hit.any())
            if moved:
                # Coincident centres get an arbitrary but fixed separation direction.
                far = dist[hit, None] > 1e-12
                u = np.where(far, d[hit] / np.maximum(dist[hit, None], 1e-12), [1.0, 0.0])
                push = 0.5 * overlap[hit, None] * u
                delta = np.zeros_like(p)
                np.add.at(delta, i[hit], push)
                np.add.at(delta, j[hit], -push)
                p += delta
            if robot is not None:
                p, pushed = _push_out_of_disc(p, r, robot.position, robot.radius)
                moved |= pushed
            if walls is not None:
                dist_w, normal, _ = walls.nearest(p)
                depth = np.maximum(r - dist_w, 0.0)
                p += depth[:, None] * normal
                moved |= bool(depth.any())
            if not moved:
                break
        return p

    def _advance(
        self, dt: float, preferred: NDArray[np.float64], robot: RobotState | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        c, scenario = self.config, self.scenario
        p, v, r = self._positions, self._velocities, scenario.radii
        force = (preferred - v) / c.tau
        force += self._pair_forces(p, v, r, p, v, r)
        if robot is not None:
            rq, ru = robot.position[None, :], robot.velocity[None, :]
            force += self._pair_forces(p, v, r, rq, ru, np.array([robot.radius]))
        force += self._wall_forces(p, r)
        v_new = _cap(v + dt * force, c.max_speed_factor * scenario.speeds)
        p_new = self._resolve_contacts(p + dt * v_new, r, robot)
        return p_new, (p_new - p) / dt


def _cap(v: NDArray, vmax: NDArray) -> NDArray:
    speed = np.hypot(v[:, 0], v[:, 1])
    scale = np.minimum(1.0, np.divide(vmax, speed, out=np.ones_like(speed), where=speed > 0))
    return v * scale[:, None]


def _push_out_of_disc(
    p: NDArray, r: NDArray, centre: NDArray, radius: float
) -> tuple[NDArray, bool]:
    """Move the discs ``(p, r)`` out of the disc ``(centre, radius)``; whether any moved."""
    d = p - centre
    dist = np.hypot(d[:, 0], d[:, 1])
    depth = np.maximum(r + radius - dist, 0.0)
    u = np.where(dist[:, None] > 1e-12, d / np.maximum(dist[:, None], 1e-12), [1.0, 0.0])
    return p + depth[:, None] * u, bool(depth.any())
