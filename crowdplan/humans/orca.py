"""ORCA crowds through ``pyrvo``, the maintained Python binding of RVO2.

Model
-----
Optimal Reciprocal Collision Avoidance (van den Berg, Guy, Lin, Manocha,
"Reciprocal n-body collision avoidance", ISRR 2009 / STAR 70, 2011), run by the
RVO2 library (``pyrvo`` 0.4.3, ``hanruihua/pyrvo``, Apache-2.0). Each step every
agent picks the velocity closest to its preferred one among those that avoid
every neighbour for ``time_horizon`` seconds, assuming each neighbour takes half
of the avoidance, and every static obstacle for ``time_horizon_obst`` seconds;
then it moves in a straight line for the step. Parameters default to
CrowdNav's ORCA policy (``crowd_nav/policy/orca.py``): neighbour distance 10 m,
10 neighbours, both horizons 5 s, maximum speed = the person's preferred speed.

What it models: people who anticipate collisions and pick a collision-free
velocity, with the obstacle outlines of the map (:func:`obstacle_polygons`,
counter-clockwise for obstacles as RVO2 wants). What it does not: bodies
(no contact forces, no pushing), inertia or acceleration limits (velocity
jumps are allowed), groups, gaze, or any social convention (passing side);
perfectly symmetric encounters deadlock in ORCA, so the preferred velocity gets
a tiny seeded jitter (as RVO2's own ``Blocks`` example does).

The robot, when visible, is an extra RVO2 agent whose position and velocity
are overwritten every step and whose preferred velocity is its velocity. ORCA
assumes it takes half of the avoidance, which a robot may not do; the
``robot_margin`` added to its radius compensates in part. When not visible the
robot is simply not in the simulation.

RVO2 computes in single precision, so positions are exact to about 1e-6 m at
a few metres from the origin.

Examples
--------
>>> from crowdplan.humans.scenarios import circle_crossing
>>> sim = OrcaSimulator()
>>> _ = sim.reset(circle_crossing(4, radius=3.0, seed=2), seed=0)
>>> for _ in range(100):
...     people = sim.step(0.1)
>>> bool(sim.arrivals.all())
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyrvo
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, positive, validate
from crowdplan.core.plugins import CROWD_SIMULATORS
from crowdplan.humans.scenarios import Scenario
from crowdplan.humans.simulation import CrowdSimulator, RobotState, obstacle_polygons

__all__ = ["OrcaConfig", "OrcaSimulator"]

_PARKED = (1.0e5, 1.0e5)  # where an unseen robot agent waits, far from everybody


@dataclass(frozen=True)
class OrcaConfig:
    """Parameters of the ORCA backend (defaults: CrowdNav's ORCA policy).

    Parameters
    ----------
    neighbor_dist : float
        Other agents farther than this (m) are ignored.
    max_neighbors : int
        At most this many nearest agents are considered.
    time_horizon : float
        Agents avoid each other for this long (s).
    time_horizon_obst : float
        Agents avoid static obstacles for this long (s).
    radius_margin : float
        Added to every person's radius inside RVO2 (m), so that the small
        violations of the fallback linear program stay outside the true discs.
    robot_margin : float
        Added to the robot's radius inside RVO2 (m), see the module notes.
    max_speed_factor : float
        Maximum speed = factor x preferred speed.
    jitter : float
        Magnitude (m/s) of the seeded random perturbation of preferred velocities.
    """

    neighbor_dist: float = positive(10.0)
    max_neighbors: int = integer(20, ge=1)
    time_horizon: float = positive(5.0)
    time_horizon_obst: float = positive(5.0)
    radius_margin: float = nonnegative(0.05)
    robot_margin: float = nonnegative(0.05)
    max_speed_factor: float = positive(1.0)
    jitter: float = nonnegative(1e-3)

    def __post_init__(self) -> None:
        validate(self)


@CROWD_SIMULATORS.register("orca", summary="ORCA reciprocal velocity obstacles (RVO2)")
class OrcaSimulator(CrowdSimulator):
    """Crowd of ORCA agents (``pyrvo``); see the module notes for what it models.

    Parameters
    ----------
    config : OrcaConfig, optional
    robot_visible : bool or None
        Override the scenario's setting (see :class:`CrowdSimulator`).
    """

    name = "orca"

    def __init__(self, config: OrcaConfig | None = None, *, robot_visible: bool | None = None):
        super().__init__(robot_visible=robot_visible)
        if config is not None and not isinstance(config, OrcaConfig):
            raise InvalidArgument(f"config must be an OrcaConfig, got {type(config).__name__}")
        self.config = config or OrcaConfig()

    def _start(self, scenario: Scenario, rng: np.random.Generator) -> None:
        c = self.config
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(0.1)
        for i in range(scenario.n):
            sim.add_agent(
                tuple(scenario.positions[i]),
                c.neighbor_dist,
                int(c.max_neighbors),
                c.time_horizon,
                c.time_horizon_obst,
                float(scenario.radii[i]) + c.radius_margin,
                float(scenario.speeds[i]) * c.max_speed_factor,
                (0.0, 0.0),
            )
        if scenario.grid is not None:
            for ring in obstacle_polygons(scenario.grid):
                sim.add_obstacle([tuple(v) for v in ring])
            sim.process_obstacles()
        self._sim = sim
        self._robot_agent: int | None = None
        self._dt = 0.1

    def _place_robot(self, robot: RobotState | None) -> None:
        sim, c = self._sim, self.config
        if robot is None:
            if self._robot_agent is not None:
                sim.set_agent_position(self._robot_agent, _PARKED)
                sim.set_agent_velocity(self._robot_agent, (0.0, 0.0))
                sim.set_agent_pref_velocity(self._robot_agent, (0.0, 0.0))
            return
        if self._robot_agent is None:
            self._robot_agent = sim.add_agent(
                tuple(robot.position),
                c.neighbor_dist,
                int(c.max_neighbors),
                c.time_horizon,
                c.time_horizon_obst,
                robot.radius + c.robot_margin,
                1.0,
                (0.0, 0.0),
            )
        k = self._robot_agent
        velocity = tuple(robot.velocity)
        sim.set_agent_radius(k, robot.radius + c.robot_margin)
        sim.set_agent_max_speed(k, max(float(np.hypot(*robot.velocity)), 1e-3))
        sim.set_agent_position(k, tuple(robot.position))
        sim.set_agent_velocity(k, velocity)
        sim.set_agent_pref_velocity(k, velocity)

    def _advance(
        self, dt: float, preferred: NDArray[np.float64], robot: RobotState | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        sim = self._sim
        if dt != self._dt:
            sim.set_time_step(dt)
            self._dt = dt
        n = len(preferred)
        if self.config.jitter > 0:
            angle = self._rng.uniform(0.0, 2.0 * np.pi, n)
            preferred = preferred + self.config.jitter * np.column_stack(
                [np.cos(angle), np.sin(angle)]
            )
        for i, v in enumerate(preferred.tolist()):
            sim.set_agent_pref_velocity(i, v)
        self._place_robot(robot)
        sim.do_step()
        positions = np.array([sim.get_agent_position(i).to_tuple() for i in range(n)])
        velocities = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(n)])
        return positions, velocities
