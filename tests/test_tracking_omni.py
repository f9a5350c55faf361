"""The omnidirectional adapter: same LinearMPC, another model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from crowdplan.core import InvalidArgument
from crowdplan.tracking import LinearMPC, OmniMPC, OmniParams, WheelchairMPC

TAU = 0.2


def run(tracker, start, steps, obstacles=()):
    """Integrate the holonomic base exactly: world velocity held over tau."""
    s, log = np.array(start, dtype=float), []
    for k in range(steps):
        cmd = tracker.step(s, k * TAU, obstacles)
        log.append((s.copy(), cmd))
        c, sn = math.cos(s[2]), math.sin(s[2])
        world = np.array([c * cmd.vx - sn * cmd.vy, sn * cmd.vx + c * cmd.vy, cmd.w])
        s = s + TAU * world
        if tracker.done:
            break
    return s, log


def test_it_is_the_same_generic_solver():
    assert type(OmniMPC().mpc) is type(WheelchairMPC().mpc) is LinearMPC
    assert OmniMPC().mpc.config.nx == 3 and WheelchairMPC().mpc.config.nx == 4  # (P, axle)


def test_tracks_a_timed_circle_to_tolerance():
    t = np.linspace(0.0, 40.0, 81)
    ang = 2 * math.pi * t / 40.0  # 2 m radius at ~0.31 m/s
    path = np.column_stack((2 * np.cos(ang), 2 * np.sin(ang)))
    yaw = ang + math.pi / 2
    omni = OmniMPC()
    omni.set_path(path, yaw=yaw, times=t)
    final, log = run(omni, (2.0, 0.0, math.pi / 2), 260)
    for k, (s, _) in enumerate(log):
        if 25 <= k <= 175:  # after start-up, before the end of the schedule
            target = np.array([2 * math.cos(2 * math.pi * k * TAU / 40),
                               2 * math.sin(2 * math.pi * k * TAU / 40)])  # fmt: skip
            # The waypoints are 0.157 m apart; the chord sag between them is 1.5 mm.
            assert np.hypot(*(s[:2] - target)) <= 0.02
    assert omni.done
    assert np.hypot(*(final[:2] - path[-1])) <= omni.params.goal_tolerance
    assert abs(math.remainder(final[2] - yaw[-1], 2 * math.pi)) <= omni.params.yaw_tolerance


def test_untimed_path_ends_on_the_goal_and_stays_near_the_path():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
    omni = OmniMPC()
    omni.set_path(path, yaw=np.full(6, math.pi))
    final, log = run(omni, (0.0, 0.0, 0.0), 300)
    assert omni.done
    assert np.hypot(*(final[:2] - path[-1])) <= omni.params.goal_tolerance
    line = LineString(path)
    # Intermediate goals cut corners by less than the switching radius.
    assert max(line.distance(Point(s[:2])) for s, _ in log) <= omni.params.switch_radius


def test_limits_hold_and_obstacles_are_avoided():
    omni = OmniMPC()
    path = np.column_stack((np.linspace(0, 6, 7), np.zeros(7)))
    # The box reaches 0.05 m from the path: within the 0.4 m margin, so the base must
    # swerve.  (A box squarely on the path would block it: one convex region per step
    # cannot go round an obstacle head-on; that is the planner's job.)
    box = np.array([[2.8, 0.05], [3.4, 0.05], [3.4, 0.6], [2.8, 0.6]])
    omni.set_path(path)
    _, log = run(omni, (0.0, 0.0, 0.0), 300, [box])
    u = np.array([c.info["u"] for _, c in log])
    prm = omni.params
    assert np.hypot(u[:, 0], u[:, 1]).max() <= prm.v_max + 1e-3
    assert np.abs(u[:, 2]).max() <= prm.w_max + 1e-3
    jumps = np.abs(np.diff(np.vstack((np.zeros(3), u)), axis=0)).max(axis=0)
    assert np.all(jumps <= prm.du_max + 1e-3)
    g = Polygon(box)
    assert min(g.distance(Point(s[:2])) for s, _ in log) >= prm.robot_radius - 1e-3
    assert min(s[1] for s, _ in log) < -0.3  # it did swerve
    assert omni.done


def test_body_frame_command():
    omni = OmniMPC()
    omni.set_path([[0.0, 0.0], [0.0, 3.0]])
    cmd = omni.step((0.0, 0.0, math.pi / 2), 0.0)  # facing +y, goal straight ahead
    assert cmd.vx == pytest.approx(cmd.v) and cmd.vx > 0
    assert abs(cmd.vy) < 1e-6 and cmd.joystick is None


def test_infeasible_brakes():
    omni = OmniMPC()
    omni.set_path([[0.0, 0.0], [10.0, 0.0]])
    s, log = run(omni, (0.0, 0.0, 0.0), 25)
    speed = np.hypot(*log[-1][1].info["u"][:2])
    wall = np.array(
        [[s[0] + 0.45, -3.0], [s[0] + 0.6, -3.0], [s[0] + 0.6, 3.0], [s[0] + 0.45, 3.0]]
    )
    cmd = omni.step(s, 25 * TAU, [wall])
    assert cmd.status == "braking_infeasible"
    assert np.hypot(*cmd.info["u"][:2]) == pytest.approx(speed - omni.params.du_max[0], abs=1e-9)


def test_params_validation():
    with pytest.raises(InvalidArgument):
        OmniParams(w_max=-1.0)
    with pytest.raises(InvalidArgument):
        OmniParams(N=0)
