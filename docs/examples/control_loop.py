"""What a ROS 2 navigation node does with crowdplan, without ROS.

The node keeps one :class:`~crowdplan.navigation.Navigator`. Its goal callback calls
``set_goal``; its control timer (5 Hz, the MPC's period) calls ``step`` with the latest
odometry, laser scans and tracked people, and publishes the command. Here the robot, its
two lasers and one person are simulated so that the script runs as it is:
``python docs/examples/control_loop.py``.
"""

from __future__ import annotations

import math

import numpy as np

from crowdplan.humans import Pedestrians
from crowdplan.maps.bundled import load_map
from crowdplan.navigation import Navigator, NavigatorConfig, NavigatorOutput
from crowdplan.robots import RobotGeometry
from crowdplan.sim.lidar import DEFAULT_MOUNTS, LaserScanner
from crowdplan.tracking import WheelchairMPC

TAU = 0.2  # s: the control period, the MPC's time step


class NavigationNode:
    """The callbacks a ROS 2 node would wire to its topics and timer."""

    def __init__(self, grid) -> None:
        self.nav = Navigator(
            grid,  # the static map (a map_server YAML: crowdplan.maps.bundled.load_map)
            WheelchairMPC(),  # the tracker; the navigator calls its prepare() now
            "astar",  # a registered planner name, or any object with plan(problem)
            NavigatorConfig(replan_period=2.0),
            planner_options={"shortcut": True},
            geometry=RobotGeometry(body_radius=0.4, planning_radius=0.6),  # the chair
        )

    def on_goal(self, x: float, y: float) -> None:  # /goal_pose
        self.nav.set_goal((x, y))

    def on_timer(self, odom, scans, people, t: float) -> NavigatorOutput:  # every TAU
        # odom: (x, y, theta, v, w) of the axle centre in the map frame
        # scans: [(ranges, angles, sensor_pose), ...] in the sensor frames
        # people: Pedestrians (positions, velocities, radii) from a people tracker
        return self.nav.step(odom, t, scans=scans, people=people)


def main() -> None:
    grid = load_map("station")
    node = NavigationNode(grid)
    node.on_goal(20.0, 5.0)

    # Stand-ins for the robot: a unicycle, two 270-degree lasers, one person standing
    # beside the route (the navigator tells the person's scan points from obstacles).
    x, y, th, v, w = 20.0, 1.5, math.pi / 2, 0.0, 0.0
    lasers = [LaserScanner(mount) for mount in DEFAULT_MOUNTS]
    people = Pedestrians(ids=[7], positions=[[21.2, 3.5]], velocities=[[0.0, 0.0]])

    for k in range(150):
        t = k * TAU
        pose = (x, y, th, v, w)
        scans = [laser.scan(grid, pose, people.positions, people.radii) for laser in lasers]
        out = node.on_timer(pose, scans, people, t)
        if out.replanned:
            print(f"t={t:4.1f} s: planned ({out.replan_reason}), {len(out.waypoints)} waypoints")
        if node.nav.done:
            break
        cmd = out.command  # publish (cmd.v, cmd.w), or the joystick cmd.joystick = (x_J, y_J)
        v, w = cmd.v, cmd.w
        x, y, th = x + TAU * v * math.cos(th), y + TAU * v * math.sin(th), th + TAU * w

    gap = float(np.hypot(x - 20.0, y - 5.0))
    print(
        f"{out.command.status} after {t:.1f} s, {gap:.2f} m from the goal, {node.nav.replans} plans"
    )


if __name__ == "__main__":
    main()
