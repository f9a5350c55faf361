"""The wheelchair MPC in closed loop with an exactly integrated unicycle."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from crowdplan.core import InvalidArgument
from crowdplan.tracking import (
    LinearMPC,
    WheelchairMPC,
    WheelchairParams,
    velocity_to_joystick,
)
from crowdplan.tracking.base import as_obstacles
from crowdplan.tracking.obstacles import pack_polygons
from crowdplan.tracking.wheelchair import speed_polygon

EPS, TAU, V_MAX, DU = 0.5, 0.2, 0.55, 0.2 * 0.2


def unicycle(s: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """Exact motion for (v, w) held over dt (arc of a circle)."""
    x, y, th = s
    if abs(w) < 1e-12:
        return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), th])
    th2 = th + w * dt
    return np.array([x + v / w * (math.sin(th2) - math.sin(th)),
                     y - v / w * (math.cos(th2) - math.cos(th)), th2])  # fmt: skip


def p_of(s: np.ndarray) -> np.ndarray:
    return np.array([s[0] + EPS * math.cos(s[2]), s[1] + EPS * math.sin(s[2])])


def run(tracker, start, steps, obstacles=(), measured=False):
    s, log = np.array(start, dtype=float), []
    v = w = 0.0
    for k in range(steps):
        state = (*s, v, w) if measured else s
        cmd = tracker.step(state, k * TAU, obstacles)
        log.append((s.copy(), cmd))
        v, w = cmd.v, cmd.w
        s = unicycle(s, v, w, TAU)
        if tracker.done:
            break
    return s, log


BOXES = [
    np.array([[3.0, 0.5], [3.6, 0.5], [3.6, 1.1], [3.0, 1.1]]),
    np.array([[5.5, -1.2], [6.1, -1.2], [5.8, -0.55]]),
    np.array([[8.0, 0.45]]),  # a point obstacle (a detected leg)
]


@pytest.fixture(scope="module")
def corridor_run():
    tracker = WheelchairMPC()
    path = np.column_stack((np.linspace(0, 11, 12), np.zeros(12)))
    tracker.set_path(path, yaw=np.r_[np.zeros(11), math.pi / 2])
    final, log = run(tracker, (0.0, -0.1, 0.1), 400, BOXES)
    return tracker, path, final, log


def test_reaches_the_goal_and_the_final_heading(corridor_run):
    tracker, path, final, log = corridor_run
    assert tracker.done and log[-1][1].status == "done"
    prm = tracker.params
    assert abs(math.remainder(final[2] - math.pi / 2, 2 * math.pi)) <= prm.yaw_tolerance
    statuses = [c.status for _, c in log]
    first_heading = statuses.index("final_heading")
    # On arrival P is within the tolerance of its reference w_last + eps t (t = +x here),
    # so the axle is within tolerance + eps |t - heading| of the last waypoint.
    s_arr = log[first_heading][0]
    h = np.array([math.cos(s_arr[2]), math.sin(s_arr[2])])
    assert np.hypot(*(p_of(s_arr) - (path[-1] + np.array([EPS, 0.0])))) <= prm.goal_tolerance
    bound = prm.goal_tolerance + EPS * np.hypot(*(h - [1.0, 0.0]))
    assert np.hypot(*(final[:2] - path[-1])) <= bound
    assert set(statuses[:first_heading]) == {"tracking"}
    assert set(statuses[first_heading:-1]) == {"final_heading"}
    # During the heading phase the chair turns in place: v = 0 and the axle stays put.
    heading = [(s, c) for s, c in log if c.status == "final_heading"]
    assert all(c.v == 0.0 for _, c in heading)
    assert np.ptp([s[:2] for s, _ in heading], axis=0).max() < 1e-12


def test_speed_and_comfort_limits_hold_at_every_step(corridor_run):
    _, _, _, log = corridor_run
    u = np.array([c.info["u_p"] for _, c in log])
    # Commanded P velocity: |u| <= v_max and per-axis change <= a_max tau.
    assert np.hypot(u[:, 0], u[:, 1]).max() <= V_MAX + 1e-3
    assert np.abs(np.diff(np.vstack((np.zeros(2), u)), axis=0)).max() <= DU + 1e-3
    # The (v, w) actually sent reproduce u at the heading of the step (point-P law).
    for s, c in log:
        up = np.array([c.v * math.cos(s[2]) - EPS * c.w * math.sin(s[2]),
                       c.v * math.sin(s[2]) + EPS * c.w * math.cos(s[2])])  # fmt: skip
        np.testing.assert_allclose(up, c.info["u_p"], atol=1e-12)
        assert abs(c.v) <= V_MAX + 1e-3
    # It does move at (nearly) full speed somewhere: the limit is not just trivially met.
    assert np.hypot(u[:, 0], u[:, 1]).max() > 0.95 * V_MAX


def test_point_p_keeps_its_clearance_from_every_obstacle(corridor_run):
    tracker, _, _, log = corridor_run
    shapes = [Polygon(b) if len(b) > 2 else Point(b[0]) for b in BOXES]
    clearance = min(min(g.distance(Point(p_of(s))) for g in shapes) for s, _ in log)
    # The QP keeps the predicted P outside every obstacle grown by the margin; the
    # executed P differs from the prediction only by the zero-order hold of (v, w).
    assert clearance >= tracker.params.robot_radius - 0.02


def test_predictions_respect_the_half_planes(corridor_run):
    _, _, _, log = corridor_run
    for _, c in log:
        if c.status != "tracking":
            continue
        normals, offsets = c.info["half_planes"]
        pred = c.info["prediction"]
        assert pred.shape == (16, 2)
        assert np.all(pred[1:] @ normals.T <= offsets + 1e-4)


def test_joystick_is_the_inverse_model_of_the_command(corridor_run):
    _, _, _, log = corridor_run
    for _, c in log:
        assert c.joystick == pytest.approx(velocity_to_joystick(c.v, c.w), rel=1e-15)


def test_limits_hold_with_measured_velocities():
    tracker = WheelchairMPC()
    tracker.set_path([[0.0, 0.0], [2.0, 1.0], [4.0, 0.0]])
    s, v, w = np.zeros(3), 0.0, 0.0
    for k in range(150):
        u_meas = np.array([v * math.cos(s[2]) - EPS * w * math.sin(s[2]),
                           v * math.sin(s[2]) + EPS * w * math.cos(s[2])])  # fmt: skip
        cmd = tracker.step((*s, v, w), k * TAU)
        assert np.abs(cmd.info["u_p"] - u_meas).max() <= DU + 1e-3
        assert np.hypot(*cmd.info["u_p"]) <= V_MAX + 1e-3
        v, w = cmd.v, cmd.w
        s = unicycle(s, v, w, TAU)
        if tracker.done:
            break
    assert tracker.done


def test_infeasible_qp_brakes_within_the_comfort_limit():
    tracker = WheelchairMPC()
    tracker.set_path([[0.0, 0.0], [20.0, 0.0]])
    s, log = run(tracker, (0.0, 0.0, 0.0), 30)
    u_before = log[-1][1].info["u_p"]
    assert np.hypot(*u_before) > 0.5  # cruising
    # A wall appears 0.15 m beyond the margin: closer than the comfort stopping distance.
    px = p_of(s)[0] + tracker.params.robot_radius + 0.15
    wall = np.array([[px, -3.0], [px + 0.2, -3.0], [px + 0.2, 3.0], [px, 3.0]])
    cmds = []
    for k in range(5):
        cmd = tracker.step(s, (30 + k) * TAU, [wall])
        cmds.append(cmd)
        s = unicycle(s, cmd.v, cmd.w, TAU)
    assert all(c.status == "braking_infeasible" and c.is_braking for c in cmds)
    u = np.array([u_before] + [c.info["u_p"] for c in cmds])
    steps = np.abs(np.diff(u, axis=0))
    np.testing.assert_allclose(steps.max(axis=1), DU, atol=1e-9)  # full comfort braking
    speeds = np.hypot(u[:, 0], u[:, 1])
    assert np.all(np.diff(speeds) < 0)
    # The direction is kept: a straight-line stop.
    cross = u[1:, 0] * u_before[1] - u[1:, 1] * u_before[0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    assert cmds[0].info["mpc"].status == "infeasible"


def _people_beside_p():
    """Two standing people (discs of 0.3 m, as segments of their front arcs) either
    side of the line just ahead of P: P is 0.34 m from both (inside its 0.4 m
    margin), the body (0.4 m about the axle) 0.2 m clear of both; and their discs
    grown by 0.05 m, as the navigator hands them over."""
    arcs, discs = [], []
    for cy in (0.62, -0.62):
        a = np.linspace(-0.6, 0.6, 5) + (-math.pi / 2 if cy > 0 else math.pi / 2)
        arcs.append(np.column_stack((0.65 + 0.3 * np.cos(a), cy + 0.3 * np.sin(a))))
        discs.append((0.65, cy, 0.35))
    return arcs, np.array(discs)


def test_fallback_qp_frees_p_between_people_and_keeps_the_body_clear():
    arcs, discs = _people_beside_p()
    relaxing = WheelchairParams()  # the default: at 0.1 m, for people slower than 0.5 m/s
    assert (relaxing.fallback_robot_radius, relaxing.fallback_person_speed) == (0.1, 0.5)
    standing = np.zeros(len(discs))
    # The trap: with the fallback off, or with the same obstacles not people's
    # (walls: no people given, or discs elsewhere), the chair brakes.
    off = WheelchairParams(fallback_robot_radius=None)
    elsewhere = discs + np.array([5.0, 0.0, 0.0])
    for params, people in ((off, discs), (relaxing, None), (relaxing, elsewhere)):
        stuck = WheelchairMPC(params)
        stuck.set_path([[0.0, 0.0], [5.0, 0.0]])
        stuck.set_people(people, speeds=None if people is None else standing)
        assert stuck.step((0.0, 0.0, 0.0), 0.0, arcs).is_braking
    tracker = WheelchairMPC(relaxing)
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    tracker.set_people(discs, speeds=standing)
    _, log = run(tracker, (0.0, 0.0, 0.0), 40, arcs)
    assert log[0][1].status == "tracking_relaxed"
    pts = np.vstack(arcs)
    prm = tracker.params
    for s, cmd in log:
        axle_gap = np.hypot(*(pts - s[:2]).T).min() - prm.body_radius
        p_gap = np.hypot(*(pts - p_of(s)).T).min()
        assert axle_gap >= prm.body_hard_margin - 5e-3  # the body's hard planes hold
        if cmd.status.startswith("tracking"):  # (the recovery turn does not check P)
            assert p_gap >= prm.fallback_robot_radius - 5e-3
        assert cmd.v >= -1e-9
        if cmd.status == "tracking_relaxed":
            assert np.hypot(*cmd.info["u_p"]) <= prm.fallback_speed + 1e-3
    assert log[-1][0][0] > 0.1  # it moved up between them (the gap is narrower than the body)


def test_fallback_keeps_walls_at_the_full_margin():
    """A wall inside P's margin beside one person: only the person's plane relaxes."""
    arcs, discs = _people_beside_p()
    wall = np.array([[0.2, -0.3], [1.5, -0.3]])  # 0.3 m beside P, on the lower person's side
    tracker = WheelchairMPC()
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    tracker.set_people(discs[:1], speeds=[0.0])
    packed = pack_polygons(as_obstacles([arcs[0], wall]))
    person = tracker._person_obstacles(packed)
    assert person.tolist() == [True, False]
    p = p_of(np.zeros(3))
    full = tracker._obstacle_planes(packed, p, 0.4)
    relaxed = tracker._obstacle_planes(packed, p, 0.4, 0.0, np.array(person))
    gap_full = full[1] - full[0] @ p
    gap_relaxed = relaxed[1] - relaxed[0] @ p
    # The wall's plane (through P, as P is inside its margin) is the same in both; the
    # person's moves out to 0.1 m from the person.
    assert np.isclose(np.sort(gap_full)[0], 0.0) and np.isclose(np.sort(gap_relaxed)[0], 0.0)
    assert np.sort(gap_relaxed)[1] > np.sort(gap_full)[1] + 0.2


def test_fallback_person_speed_keeps_walkers_at_the_full_margin():
    """The same trap as above: people given as walking keep P's planes (brake);
    standing, or with no speed limit, they give way."""
    arcs, discs = _people_beside_p()
    cases = ((0.2, [0.5, 0.6], True), (0.2, [0.1, 0.0], False), (None, [0.5, 0.6], False))
    for limit, speeds, brakes in cases:
        params = WheelchairParams(fallback_robot_radius=0.1, fallback_person_speed=limit)
        tracker = WheelchairMPC(params)
        tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
        tracker.set_people(discs, speeds=speeds)
        cmd = tracker.step((0.0, 0.0, 0.0), 0.0, arcs)
        assert cmd.is_braking == brakes, (limit, speeds)
        assert brakes or cmd.status == "tracking_relaxed"


def test_set_people_validates_the_discs_and_speeds():
    tracker = WheelchairMPC(WheelchairParams(fallback_person_speed=None))
    for bad in ([[0.0, 0.0]], [[0.0, np.nan, 0.3]], [[0.0, 0.0, -0.1]]):
        with pytest.raises(InvalidArgument, match="people discs"):
            tracker.set_people(bad)
    for bad_speeds in ([0.1, 0.2], [np.nan], [-0.1]):
        with pytest.raises(InvalidArgument, match="people speeds"):
            tracker.set_people([[1.0, 2.0, 0.5]], speeds=bad_speeds)
    tracker.set_people([[1.0, 2.0, 0.5]])
    tracker.set_people(None)
    limited = WheelchairMPC()  # the default speed limit needs the speeds
    with pytest.raises(InvalidArgument, match="fallback_person_speed"):
        limited.set_people([[1.0, 2.0, 0.5]])
    limited.set_people([[1.0, 2.0, 0.5]], speeds=[0.0])
    WheelchairMPC(WheelchairParams(fallback_robot_radius=None)).set_people([[1.0, 2.0, 0.5]])
    with pytest.raises(InvalidArgument, match="fallback_person_speed"):
        WheelchairParams(fallback_person_speed=-1.0)


def test_solver_failure_brakes_and_is_visible():
    tracker = WheelchairMPC()
    cfg = dataclasses.replace(tracker.mpc.config, max_iter=1, eps_retry=1e-12,
                              osqp_options={"polishing": False})  # fmt: skip
    tracker.mpc = LinearMPC(cfg)  # a solver that cannot converge
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    cmd = tracker.step((0.0, 0.0, 0.0, 0.3, 0.0), 0.0)
    assert cmd.status == "braking_solver_failed"
    np.testing.assert_allclose(cmd.info["u_p"], [0.3 - DU, 0.0], atol=1e-12)


def test_stopped_chair_brakes_to_zero():
    tracker = WheelchairMPC()
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    around = [np.array([[0.9, -2], [1.2, -2], [1.2, 2], [0.9, 2]]),
              np.array([[-0.5, -0.2], [-0.2, -0.2], [-0.2, 0.2], [-0.5, 0.2]])]  # fmt: skip
    cmd = tracker.step((0.0, 0.0, 0.0), 0.0, around)
    assert cmd.status in ("tracking", "tracking_relaxed", "braking_infeasible")
    if cmd.is_braking:
        assert cmd.v == 0.0 and cmd.w == 0.0


def test_single_point_path_is_a_go_to_goal():
    tracker = WheelchairMPC()
    tracker.set_path([[2.0, 1.0]])
    final, _ = run(tracker, (0.0, 0.0, 0.0), 200)
    assert tracker.done
    # Arriving along the straight line, P stops eps beyond the goal: the axle is on it.
    assert np.hypot(*(final[:2] - [2.0, 1.0])) <= 0.15


def test_timed_path_is_followed_in_time():
    tracker = WheelchairMPC()
    t = np.linspace(0.0, 20.0, 21)
    path = np.column_stack((0.4 * t, np.zeros_like(t)))  # 0.4 m/s
    tracker.set_path(path, times=t)
    s, log = run(tracker, (0.0, 0.0, 0.0), 140)
    errors = [abs(p_of(si)[0] - (0.4 * k * TAU + EPS)) for k, (si, _) in enumerate(log)]
    assert max(errors[30:85]) <= 0.005  # after the start-up transient: on schedule
    assert max(errors[:10]) > 0.2  # (it did have to catch up: the rate limit binds)
    assert tracker.done
    assert np.hypot(*(s[:2] - path[-1])) <= 0.15


def test_waypoint_switching_skips_dense_waypoints_and_never_goes_back():
    tracker = WheelchairMPC()
    path = np.column_stack((np.linspace(0, 6, 61), np.zeros(61)))  # every 0.1 m
    tracker.set_path(path)
    _, log = run(tracker, (0.0, 0.0, 0.0), 300)
    goals = [c.info["goal_index"] for _, c in log if "goal_index" in c.info]
    assert goals == sorted(goals) and goals[-1] == 60
    # The goal stays about switch_radius ahead of P while travelling.
    refs = path + np.array([EPS, 0.0])
    gaps = [
        refs[c.info["goal_index"], 0] - p_of(s)[0] for s, c in log[:80] if "goal_index" in c.info
    ]
    assert max(gaps[5:]) <= tracker.params.switch_radius + 0.1 + 1e-9


def test_passed_waypoint_is_dropped_even_outside_the_radius():
    tracker = WheelchairMPC(WheelchairParams(switch_radius=0.3))
    tracker.set_path([[0.0, 0.0], [2.0, 0.0], [2.0, 5.0]])
    # Start already beyond the first two waypoints' perpendicular lines.
    cmd = tracker.step((2.6, 1.5, math.pi / 2), 0.0)
    assert cmd.info["goal_index"] == 2


def test_more_obstacles_than_slots_keeps_the_nearest():
    tracker = WheelchairMPC(WheelchairParams(max_obstacles=3))
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    xs = EPS + 0.2 * np.arange(7)  # all within reach of the horizon
    obs = [np.array([[x, 1.0]]) for x in xs]
    cmd = tracker.step((0.0, 0.0, 0.0), 0.0, obs)
    normals, offsets = cmd.info["half_planes"]
    assert len(offsets) == 3
    p = np.array([EPS, 0.0])
    dist = offsets - normals @ p + tracker.params.robot_radius
    expected = sorted(np.hypot(xs - EPS, 1.0))[:3]
    np.testing.assert_allclose(np.sort(dist), expected)


@pytest.mark.parametrize("body_radius", [0.45, None])
def test_prepare_sets_up_every_size_a_loop_meets_and_changes_no_command(body_radius):
    params = WheelchairParams(max_obstacles=6, body_radius=body_radius)
    lazy, ready = WheelchairMPC(params), WheelchairMPC(params)
    assert ready.prepare() > 0 and ready.prepare() == 0
    prepared = ready.mpc.setups
    path = np.column_stack((np.linspace(0, 6, 7), np.zeros(7)))
    lazy.set_path(path)
    ready.set_path(path)
    rng = np.random.default_rng(3)
    legs = np.column_stack((rng.uniform(0.5, 6.5, 40), rng.choice([-1.0, 1.0], 40)))
    s = np.zeros(3)
    for k in range(40):  # a changing number of legs near the chair: many plane counts
        obs = [leg[None] for leg in legs[rng.random(40) < rng.uniform(0, 0.4)]]
        a, b = lazy.step(s, k * TAU, obs), ready.step(s, k * TAU, obs)
        assert (a.status, a.v, a.w) == (b.status, b.v, b.w)
        s = unicycle(s, a.v, a.w, TAU)
    assert lazy.mpc.setups >= 3  # the loop did meet several sizes ...
    assert ready.mpc.setups == prepared  # ... and none was new to the prepared tracker
    assert set(lazy.mpc._sizes) <= set(ready.mpc._sizes)


def test_planes_beyond_the_horizons_reach_are_left_out():
    """P moves at most v_max N tau = 1.65 m in the horizon: a farther plane cannot bind."""
    prm = WheelchairParams()
    reach = prm.v_max * prm.N * prm.tau
    tracker = WheelchairMPC(prm)
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    p = np.array([EPS, 0.0])
    near = p + np.array([0.0, prm.robot_radius + reach - 0.01])  # its plane can just bind
    far = p - np.array([0.0, prm.robot_radius + reach + 0.01])
    cmd = tracker.step((0.0, 0.0, 0.0), 0.0, [near[None, :], far[None, :]])
    normals, _ = cmd.info["half_planes"]
    np.testing.assert_allclose(normals, [[0.0, 1.0]])
    # The axle's planes by the same rule, from the soft margin (the first to bind).
    close = tracker.params.body_radius + tracker.params.body_margin + reach
    tracker.reset()
    tracker.set_path([[0.0, 0.0], [5.0, 0.0]])
    obs = [np.array([[0.0, close - 0.01]]), np.array([[0.0, -(close + 0.01)]])]
    body_normals, _ = tracker.step((0.0, 0.0, 0.0), 0.0, obs).info["body_half_planes"]
    np.testing.assert_allclose(body_normals, [[0.0, 1.0]])


def test_speed_polygon_is_inscribed_and_tight_in_the_direction():
    G, g = speed_polygon([0.3, -2.0], V_MAX, 8, math.radians(3))
    for Gi, gi in zip(G, g):
        # vertices of {G u <= g}: intersections of consecutive faces
        for j in range(8):
            A = np.vstack((Gi[j], Gi[(j + 1) % 8]))
            vert = np.linalg.solve(A, [gi[j], gi[(j + 1) % 8]])
            assert np.hypot(*vert) == pytest.approx(V_MAX, abs=1e-12)  # on the circle
    assert g[0, 0] == pytest.approx(V_MAX * math.cos(math.radians(3)))


def test_params_validation():
    with pytest.raises(InvalidArgument):
        WheelchairParams(v_max=0.0)
    with pytest.raises(InvalidArgument):
        WheelchairParams(speed_face_halfwidth=1.0)
    with pytest.raises(InvalidArgument):
        WheelchairParams(approach_speed=-1.0)
    assert WheelchairParams().du_max == pytest.approx(0.04)
    for eps in (0.0, float("nan"), 0.1):
        with pytest.raises(InvalidArgument, match="solver_eps"):
            WheelchairParams(solver_eps=eps)
    cfg = WheelchairMPC(WheelchairParams(solver_eps=3e-4)).mpc.config
    assert cfg.eps_abs == cfg.eps_rel == 3e-4 and cfg.max_violation == 1e-4
    for fb in (0.4, -0.1, float("nan")):
        with pytest.raises(InvalidArgument, match="fallback_robot_radius"):
            WheelchairParams(fallback_robot_radius=fb)
    with pytest.raises(InvalidArgument, match="fallback_speed"):
        WheelchairParams(fallback_speed=0.6)


def test_stall_recovery_turns_in_place_parallel_to_the_touched_wall(monkeypatch):
    # A QP that keeps returning "stay" (what the linearised MPC does when only a
    # turn-then-drive move would help) with the axle within 1 cm of its hard margin
    # and the path heading 40 deg into it: after stall_steps the chair turns in
    # place (the axle, the centre of the disc footprint, stays put) to the heading
    # along the wall nearest the path, then tracking resumes.
    prm = WheelchairParams(align_angle=None)
    tracker = WheelchairMPC(prm)
    track = tracker._track

    def stuck(s, p, t, u_now, obs):
        cmd = track(s, p, t, u_now, obs)
        return tracker._emit(s, np.zeros(2), "tracking", 0.0, dict(cmd.info))

    monkeypatch.setattr(tracker, "_track", stuck)
    tracker.set_path([[0.0, 0.0], [4.0, -math.tan(math.radians(40)) * 4.0]])
    wall = np.array([[-5.0, -0.425], [10.0, -0.425], [10.0, -1.0], [-5.0, -1.0]])
    _, log = run(tracker, (0.0, 0.0, -math.radians(40)), 40, [wall])
    statuses = [c.status for _, c in log]
    assert statuses[: prm.stall_steps] == ["tracking"] * prm.stall_steps
    assert statuses[prm.stall_steps] == "recovering"
    turning = [st for st, c in log if c.status == "recovering"]
    assert np.ptp(np.array(turning)[:, :2], axis=0).max() <= 1e-9  # in place
    after = statuses.index("tracking", prm.stall_steps)
    assert abs(log[after][0][2]) <= prm.align_tolerance  # parallel to the wall (+x)
    # Comfort into and through the turn (after it the stub's "stay" stops dead).
    u = np.array([np.zeros(2)] + [c.info["u_p"] for _, c in log[:after]])
    assert np.all(np.hypot(u[:, 0], u[:, 1]) <= V_MAX + 1e-9)
    assert np.all(np.abs(np.diff(u, axis=0)) <= DU + 1e-9)


def test_soft_band_is_kept_when_there_is_room():
    # A wall 0.6 m from the path: the axle keeps body_radius + body_margin from it.
    prm = WheelchairParams()
    tracker = WheelchairMPC(prm)
    tracker.set_path([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    wall = np.array([[2.6, -2.0], [3.0, -2.0], [3.0, 5.0], [2.6, 5.0]])
    s, log = run(tracker, (0.0, 0.0, 0.0), 150, [wall])
    assert tracker.done or np.hypot(*(s[:2] - [2.0, 3.0])) < 0.2
    clearance = min(Polygon(wall).distance(Point(*st[:2])) for st, _ in log)
    assert clearance >= prm.body_radius + prm.body_margin - 2e-3


def _always_stay(monkeypatch, tracker):
    """Make the QP keep answering "stay" (the linearised MPC's answer when only a
    turn-then-drive move would help)."""
    track = tracker._track

    def stuck(s, p, t, u_now, obs):
        cmd = track(s, p, t, u_now, obs)
        return tracker._emit(s, np.zeros(2), "tracking", 0.0, dict(cmd.info))

    monkeypatch.setattr(tracker, "_track", stuck)


def test_stalling_again_where_the_recovery_started_asks_for_a_replan(monkeypatch):
    prm = WheelchairParams(align_angle=None)
    tracker = WheelchairMPC(prm)
    _always_stay(monkeypatch, tracker)
    tracker.set_path([[0.0, 0.0], [4.0, -math.tan(math.radians(40)) * 4.0]])
    wall = np.array([[-5.0, -0.425], [10.0, -0.425], [10.0, -1.0], [-5.0, -1.0]])
    s, flags, statuses = np.array([0.0, 0.0, -math.radians(40)]), [], []
    for k in range(40):
        cmd = tracker.step(s, k * TAU, [wall])
        flags.append(tracker.stalled)
        statuses.append(cmd.status)
        s = unicycle(s, cmd.v, cmd.w, TAU)
    first = statuses.index("recovering")
    assert not any(flags[: first + 1])  # the first stall turns, it does not give up
    after = statuses.index("tracking", first)
    # Stalled again, in the same place, stall_steps at rest after the turn's end.
    assert after < flags.index(True) <= after + prm.stall_steps + 1
    # A replan clears it; the stall memory (the chair's own motion) carries over.
    tracker.set_path([[s[0], s[1]], [s[0] + 4.0, s[1]]])
    assert not tracker.stalled


def test_dithering_in_place_counts_as_a_stall(monkeypatch):
    # The command goes forwards, stops, backwards, stops...: never at rest for
    # stall_steps in a row, and going nowhere.  The recovery turn starts once the
    # window is full, at a step where P and the command are both near rest.
    prm = WheelchairParams(align_angle=None)
    tracker = WheelchairMPC(prm)
    track = tracker._track
    pattern = [0.08, 0.0, 0.0, -0.08, 0.0, 0.0]
    calls = [0]

    def dither(s, p, t, u_now, obs):
        cmd = track(s, p, t, u_now, obs)
        e = np.array([math.cos(s[2]), math.sin(s[2])])
        calls[0] += 1
        return tracker._emit(s, pattern[calls[0] % 6] * e, "tracking", 0.0, dict(cmd.info))

    monkeypatch.setattr(tracker, "_track", dither)
    tracker.set_path([[0.0, 0.0], [0.0, 4.0]])  # the goal to the left: a turn is wanted
    _, log = run(tracker, (0.0, 0.0, 0.0), prm.stall_window + 8, measured=True)
    statuses = [c.status for _, c in log]
    first = statuses.index("recovering")
    assert prm.stall_window < first <= prm.stall_window + 7
    assert "recovering" not in statuses[:first] and statuses[first - 1] == "tracking"
    u_before = log[first - 1][1].info["u_p"]  # what P does when the turn starts
    assert np.all(np.abs(log[first][1].info["u_p"] - u_before) <= DU + 1e-9)


def test_goal_short_of_a_wall_counts_as_reached():
    # The goal 0.7 m before a wall straight ahead: P's reference (0.5 m beyond the
    # goal) is 0.2 m from the wall, inside P's 0.4 m margin, so P can never get
    # there; the chair stops where P keeps its margin and that is arrival.
    prm = WheelchairParams()
    tracker = WheelchairMPC(prm)
    tracker.set_path([[0.0, 0.0], [1.5, 0.0]])
    wall = np.array([[2.2, -2.0], [2.2, 2.0]])
    s, _ = run(tracker, (0.0, 0.0, 0.0), 150, [wall], measured=True)
    assert tracker.done
    p = p_of(s)
    assert 2.2 - p[0] >= prm.robot_radius - 1e-3  # the margin held
    assert abs(p[0] - (2.2 - prm.robot_radius)) <= prm.goal_tolerance
    assert np.hypot(*(s[:2] - [1.5, 0.0])) > prm.goal_tolerance  # P's own test alone fails
    # Without the wall the same path ends with P on its reference.
    free = WheelchairMPC(prm)
    free.set_path([[0.0, 0.0], [1.5, 0.0]])
    s2, _ = run(free, (0.0, 0.0, 0.0), 150, measured=True)
    assert free.done and np.hypot(*(p_of(s2) - [2.0, 0.0])) <= prm.goal_tolerance


def test_axle_on_the_goal_counts_as_reached_whatever_p():
    # At rest on the goal, facing across the path: P is 0.7 m from its reference.
    tracker = WheelchairMPC(WheelchairParams(align_angle=None))
    tracker.set_path([[0.0, 0.0], [1.0, 0.0]])
    cmd = tracker.step((1.0, 0.0, math.pi / 2, 0.0, 0.0), 0.0)
    assert cmd.status == "done" and tracker.done


def test_navigator_replans_when_the_tracker_is_stalled():
    from crowdplan.maps.grid import OccupancyGrid
    from crowdplan.navigation import Navigator
    from crowdplan.robots import RobotGeometry
    from crowdplan.tracking import PurePursuit

    class Stalling(PurePursuit):
        stalled = False

    tracker = Stalling()
    grid = OccupancyGrid(np.zeros((60, 100), np.int8), 0.1)
    nav = Navigator(grid, tracker, "astar", geometry=RobotGeometry(planning_radius=0.4))
    nav.set_goal((8.0, 3.0))
    assert nav.step((1.0, 3.0, 0.0), t=0.0).replan_reason == "start"
    assert nav.step((1.0, 3.0, 0.0), t=1.2).replan_reason is None
    tracker.stalled = True
    out = nav.step((1.0, 3.0, 0.0), t=1.4)
    assert out.replanned and out.replan_reason == "stalled"


def test_reverse_limit_validation_names_the_field():
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(InvalidArgument, match="v_reverse_max"):
            WheelchairParams(v_reverse_max=bad)
    WheelchairParams(v_reverse_max=None)  # allowed: the source's unlimited reverse


def _facing_away(v_reverse_max):
    """A chair at rest facing -x, its path along +x, no alignment turn at the start."""
    tracker = WheelchairMPC(WheelchairParams(v_reverse_max=v_reverse_max, align_angle=None))
    tracker.set_path([[0.0, 0.0], [3.0, 0.0], [6.0, 0.0]])
    return run(tracker, (0.0, 0.0, math.pi), 200, measured=True)


def test_reverse_limit_turns_the_chair_round_instead_of_backing_it():
    # Without the limit the point-P MPC backs the chair all along the path (the
    # run-6 wall collision of the unmapped-boxes campaign: a path behind the chair,
    # backing at 0.5 m/s where the lasers did not see the wall).  With it the chair
    # stops, and the stall recovery turns it round.
    s, log = _facing_away(0.0)
    v = np.array([cmd.v for _, cmd in log])
    assert v.min() >= -1e-3  # never backs (within the solver's accuracy)
    assert "recovering" in {cmd.status for _, cmd in log}
    assert tracker_done(log) and s[0] > 5.5  # and gets to the goal, forwards
    assert abs(math.remainder(s[2], 2 * math.pi)) < 0.3
    _, free = _facing_away(None)
    assert min(cmd.v for _, cmd in free) < -0.3  # the limit is what made the difference


def tracker_done(log) -> bool:
    return log[-1][1].status == "done"


def test_reverse_limit_lets_a_reversing_chair_slow_down_at_the_comfort_limit():
    tracker = WheelchairMPC()  # default: no reversing planned
    tracker.set_path([[0.0, 0.0], [-3.0, 0.0], [-6.0, 0.0]])
    # Backing along the path at 0.5 m/s (P moving at -0.5 in x): the QP must stay
    # feasible, the reverse speed falling by at least 3/4 a_max tau per step (the
    # ramp) and at most what the comfort limit allows.
    s, v, w = np.array([0.0, 0.0, 0.0]), -0.5, 0.0
    speeds = []
    for k in range(20):
        cmd = tracker.step((*s, v, w), k * TAU)
        assert cmd.status == "tracking"
        speeds.append(cmd.v)
        v, w = cmd.v, cmd.w
        s = unicycle(s, v, w, TAU)
    speeds = np.array(speeds)
    assert np.abs(np.diff(np.concatenate(([-0.5], speeds)))).max() <= DU * math.sqrt(2) + 1e-3
    assert speeds[-1] >= -1e-3  # stopped reversing (in 13 steps at the comfort limit)


def test_stall_recovery_runs_under_a_5_hz_set_path(monkeypatch):
    # A replanner (RRTX) hands over a new path every control step: the stall count and
    # a recovery turn under way carry over set_path, so the recovery still happens.
    tracker = WheelchairMPC(WheelchairParams(align_angle=None))
    _always_stay(monkeypatch, tracker)
    s, statuses = np.array([0.0, 0.0, 0.0]), []
    for k in range(30):
        tracker.set_path([[s[0], s[1]], [0.0, 4.0]])  # goal to the left: a turn is wanted
        cmd = tracker.step(s, k * TAU)
        statuses.append(cmd.status)
        s = unicycle(s, cmd.v, cmd.w, TAU)
    first = statuses.index("recovering")
    assert first <= tracker.params.stall_steps  # counted across the new paths
    turn = statuses[first:]
    assert turn.index("tracking") > 3  # the turn is not cut short by the next path
    assert abs(math.remainder(s[2] - math.pi / 2, 2 * math.pi)) < 0.3  # it faces the goal


def _input_planes_numpy(theta, ubar, ref, p, prm):
    """The per-stage input rows written with numpy, from the module notes' rules."""
    n = prm.N
    r = np.broadcast_to(ref, (n + 1, 2))[:n]
    d = np.where((np.hypot(*ubar.T) < 1e-3)[:, None], r - p, ubar)
    phi = np.where(np.hypot(*d.T) < 1e-9, theta, np.arctan2(d[:, 1], d[:, 0]))
    G, g = speed_polygon(phi, prm.v_max, prm.speed_polygon_sides, prm.speed_face_halfwidth)
    th = [theta]
    for k in range(n - 1):
        u = ubar[k]
        th.append(
            th[-1] + prm.tau / prm.epsilon * (u[1] * math.cos(th[-1]) - u[0] * math.sin(th[-1]))
        )
    e = np.column_stack((np.cos(th), np.sin(th)))
    return G, g, np.array(th), e


@pytest.mark.parametrize("v_reverse", [None, 0.0, 0.1])
def test_compiled_input_rows_match_numpy(v_reverse):
    from crowdplan.tracking.wheelchair import _input_planes, _polygon_faces

    prm = WheelchairParams(v_reverse_max=v_reverse)
    rel, off = _polygon_faces(prm.speed_polygon_sides, prm.speed_face_halfwidth)
    rng = np.random.default_rng(3)
    for case in range(200):
        theta, p = rng.uniform(-4, 4), rng.uniform(-3, 3, 2)
        ubar = rng.uniform(-0.55, 0.55, (prm.N, 2))
        ubar[rng.random(prm.N) < 0.3] = rng.uniform(-4e-4, 4e-4, 2)  # below 1e-3: use ref
        ref = rng.uniform(-3, 3, (prm.N + 1, 2)) if case % 2 else rng.uniform(-3, 3, (1, 2))
        if case % 5 == 0:
            ref[:] = p  # nothing defines a direction: the heading
        u_now = rng.uniform(-0.5, 0.5, 2)
        rev = -1.0 if v_reverse is None else v_reverse  # < 0: no reverse row
        gain = prm.tau / prm.epsilon
        G, g, th, drift = _input_planes(
            theta, ubar, ref, p, gain, prm.v_max, rel, off, rev, prm.du_max, u_now
        )
        G_np, g_np, th_np, e = _input_planes_numpy(theta, ubar, ref, p, prm)
        sides = prm.speed_polygon_sides
        np.testing.assert_allclose(th, th_np, rtol=0, atol=1e-12)
        # the turn drift: u_bar_k rotated by the stage's heading change, less u_bar_k
        a = np.diff(th_np)
        c, sn = np.cos(a), np.sin(a)
        ub = ubar[:-1]
        turned = np.column_stack((c * ub[:, 0] - sn * ub[:, 1], sn * ub[:, 0] + c * ub[:, 1]))
        np.testing.assert_allclose(drift, turned - ub, rtol=0, atol=1e-12)
        np.testing.assert_allclose(G[:, :sides], G_np, rtol=0, atol=1e-12)
        np.testing.assert_allclose(g[:, :sides], g_np, rtol=0, atol=1e-15)
        assert G.shape[1] == sides + (v_reverse is not None)
        if v_reverse is not None:
            ramp = 0.75 * prm.du_max * np.arange(1, prm.N + 1)
            bound = np.maximum(v_reverse, -(e[0] @ u_now) - ramp)
            np.testing.assert_allclose(G[:, sides], -e, rtol=0, atol=1e-12)
            np.testing.assert_allclose(g[:, sides], bound, rtol=0, atol=1e-12)


def test_compiled_body_rows_match_numpy():
    from crowdplan.tracking.wheelchair import _body_qp_data

    rng = np.random.default_rng(5)
    tau, hard, soft = 0.2, 0.45, 0.7
    for _ in range(100):
        n, m_p, m_b = 15, rng.integers(0, 6), rng.integers(0, 6)
        headings = rng.uniform(-4, 4, n)
        normals = rng.normal(size=(m_p, 2))
        h_p = rng.uniform(0, 2, m_p)
        bn = rng.normal(size=(m_b, 2))
        bn /= np.hypot(*bn.T)[:, None]
        axle = rng.uniform(-2, 2, 2)
        # bn . axle summed as the kernel does: touching (dist 0) must be 0 on both sides
        at = bn[:, 0] * axle[0] + bn[:, 1] * axle[1]
        b0 = at + rng.choice([0.0, 0.3, 1.5], m_b) * rng.random(m_b)  # some touching
        B, H, h, S, s_rel, bl, soft_l = _body_qp_data(headings, tau, normals, h_p, bn, b0, axle,
                                                      hard, soft)  # fmt: skip
        e = np.column_stack((np.cos(headings), np.sin(headings)))
        B_np = np.zeros((n, 4, 2))
        B_np[:, 0, 0] = B_np[:, 1, 1] = tau
        B_np[:, 2:, :] = tau * e[:, :, None] * e[:, None, :]
        dist = b0 - at
        bl_np = b0 - np.minimum(hard, dist)
        soft_np = np.where(dist > 0, b0 - soft, b0)
        np.testing.assert_allclose(B, B_np, rtol=0, atol=1e-15)
        np.testing.assert_allclose(bl, bl_np, rtol=0, atol=1e-12)
        np.testing.assert_allclose(soft_l, soft_np, rtol=0, atol=1e-12)
        H_np = np.zeros((m_p + m_b, 4))
        H_np[:m_p, :2], H_np[m_p:, 2:] = normals, bn
        np.testing.assert_array_equal(H, H_np)
        np.testing.assert_array_equal(S, H_np[m_p:])
        np.testing.assert_allclose(h, np.concatenate((h_p, bl_np - at)), atol=1e-12)
        np.testing.assert_allclose(s_rel, soft_np - at, rtol=0, atol=1e-12)
