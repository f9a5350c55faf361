"""Tracker interface, input validation and the wheelchair kinematics (point P, joystick)."""

from __future__ import annotations

import dataclasses
import importlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import rules
from crowdplan.tracking import (
    STATUSES,
    Command,
    OmniMPC,
    PurePursuit,
    Tracker,
    WheelchairMPC,
    joystick_to_velocity,
    p_velocity_to_unicycle,
    point_p,
    velocity_to_joystick,
)
from crowdplan.tracking.base import as_obstacles, as_path, as_state, as_time

TRACKERS = [WheelchairMPC, OmniMPC, PurePursuit]


# -- Command and the protocol -----------------------------------------------------------
def test_command_rejects_unknown_status():
    with pytest.raises(InvalidArgument, match="status"):
        Command(0.0, 0.0, None, "cruising")


def test_command_is_frozen_and_info_not_compared():
    a = Command(0.1, 0.2, None, "tracking", info={"x": 1})
    b = Command(0.1, 0.2, None, "tracking", info={"x": 2})
    assert a == b
    with pytest.raises(AttributeError):
        a.v = 1.0  # type: ignore[misc]


def test_statuses_are_the_documented_ones():
    assert set(STATUSES) == {
        "tracking", "tracking_relaxed", "aligning", "recovering", "final_heading", "done",
        "braking_infeasible", "braking_solver_failed", "emergency", "braking_emergency", "idle",
    }  # fmt: skip


@pytest.mark.parametrize("cls", TRACKERS)
def test_every_tracker_satisfies_the_protocol(cls):
    tracker = cls()
    assert isinstance(tracker, Tracker)
    cmd = tracker.step((0.0, 0.0, 0.0), 0.0)
    assert cmd.status == "idle" and cmd.v == 0.0 and cmd.w == 0.0
    assert not tracker.done


@pytest.mark.parametrize("cls", TRACKERS)
def test_reset_forgets_the_path(cls):
    tracker = cls()
    tracker.set_path([[0.0, 0.0], [2.0, 0.0]])
    assert tracker.step((0.0, 0.0, 0.0), 0.0).status == "tracking"
    tracker.reset()
    assert tracker.step((0.0, 0.0, 0.0), 0.2).status == "idle"


# -- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize("cls", TRACKERS)
@pytest.mark.parametrize(
    ("positions", "match"),
    [
        (np.zeros((0, 2)), "empty"),
        (np.zeros((3, 3)), "shape"),
        ([[0.0, 0.0], [np.nan, 1.0]], "waypoint 1 is not finite"),
        ([[0.0, 0.0], [np.inf, 1.0]], "waypoint 1 is not finite"),
    ],
)
def test_bad_paths_raise(cls, positions, match):
    with pytest.raises(InvalidArgument, match=match):
        cls().set_path(positions)


@pytest.mark.parametrize("cls", TRACKERS)
def test_waypoints_outside_the_map_raise_when_bounds_are_given(cls):
    tracker = cls()
    with pytest.raises(InvalidArgument, match=r"waypoint 2 at \(12, 1\) is outside the bounds"):
        tracker.set_path([[1.0, 1.0], [5.0, 1.0], [12.0, 1.0]], bounds=(0.0, 0.0, 10.0, 10.0))
    tracker.set_path([[12.0, 1.0]])  # without bounds a tracker has no map: accepted


@pytest.mark.parametrize("cls", TRACKERS)
def test_nan_state_and_time_raise(cls):
    tracker = cls()
    tracker.set_path([[0.0, 0.0], [2.0, 0.0]])
    with pytest.raises(InvalidArgument, match="state is not finite"):
        tracker.step((0.0, np.nan, 0.0), 0.0)
    with pytest.raises(InvalidArgument, match="state must be"):
        tracker.step((0.0, 0.0), 0.0)
    with pytest.raises(InvalidArgument, match="time must be finite"):
        tracker.step((0.0, 0.0, 0.0), math.nan)


@pytest.mark.parametrize("cls", TRACKERS)
def test_bad_obstacles_raise(cls):
    tracker = cls()
    tracker.set_path([[0.0, 0.0], [2.0, 0.0]])
    with pytest.raises(InvalidArgument, match="obstacle 1 has non-finite"):
        tracker.step((0.0, 0.0, 0.0), 0.0, [np.ones((3, 2)), [[1.0, np.nan]]])
    with pytest.raises(InvalidArgument, match="obstacle 0 must have shape"):
        tracker.step((0.0, 0.0, 0.0), 0.0, [np.zeros((0, 2))])


def test_path_times_and_yaw_validated():
    with pytest.raises(InvalidArgument, match="strictly increasing"):
        as_path([[0, 0], [1, 0]], times=[0.0, 0.0])
    with pytest.raises(InvalidArgument, match=r"yaw must have shape \(2,\)"):
        as_path([[0, 0], [1, 0]], yaw=[0.0])
    with pytest.raises(InvalidArgument, match="times contains non-finite"):
        as_path([[0, 0], [1, 0]], times=[0.0, np.nan])


def test_inputs_are_copied_not_aliased():
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    path = as_path(pos)
    pos[1, 0] = 9.0
    assert path.positions[1, 0] == 1.0
    assert not path.positions.flags.writeable
    state = np.array([1.0, 2.0, 0.0])
    s = as_state(state)
    s[0] = 5.0
    assert state[0] == 1.0
    assert as_time(2) == 2.0
    assert as_obstacles([[1.0, 2.0]])[0].shape == (1, 2)


@pytest.mark.parametrize("cls", TRACKERS)
def test_trackers_do_not_mutate_their_inputs(cls):
    tracker = cls()
    pos = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]])
    state = np.array([0.0, 0.1, 0.2])
    obs = [np.array([[1.0, 1.5], [1.5, 1.5], [1.5, 2.0]])]
    copies = pos.copy(), state.copy(), obs[0].copy()
    tracker.set_path(pos)
    tracker.step(state, 0.0, obs)
    assert np.array_equal(pos, copies[0]) and np.array_equal(state, copies[1])
    assert np.array_equal(obs[0], copies[2])


# -- point P --------------------------------------------------------------------------------
def _unicycle_rhs(s, v, w):
    return np.array([v * math.cos(s[2]), v * math.sin(s[2]), w])


def _rk4(f, s, h):
    k1 = f(s)
    k2 = f(s + h / 2 * k1)
    k3 = f(s + h / 2 * k2)
    k4 = f(s + h * k3)
    return s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@given(
    x=st.floats(-5, 5), y=st.floats(-5, 5), th=st.floats(-math.pi, math.pi),
    ux=st.floats(-0.6, 0.6), uy=st.floats(-0.6, 0.6),
)  # fmt: skip
@settings(max_examples=40, deadline=None, derandomize=True, database=None)
def test_point_p_law_makes_p_two_integrators(x, y, th, ux, uy):
    """Continuous time: with (v, w) re-evaluated by the law, P moves exactly at u."""
    eps, u, T, n = 0.5, np.array([ux, uy]), 1.0, 400

    def closed_loop(s):
        v, w = p_velocity_to_unicycle(u, s[2], eps)
        return _unicycle_rhs(s, v, w)

    s = np.array([x, y, th])
    p0 = point_p(s, eps)
    for _ in range(n):
        s = _rk4(closed_loop, s, T / n)
    # Independent check of P: computed from the pose here, not with point_p.
    p1 = np.array([s[0] + eps * math.cos(s[2]), s[1] + eps * math.sin(s[2])])
    np.testing.assert_allclose(p1, p0 + T * u, atol=1e-9)


def test_point_p_law_matches_the_derivative_of_p():
    eps, s, u = 0.5, np.array([1.0, -2.0, 0.7]), np.array([0.3, -0.2])
    v, w = p_velocity_to_unicycle(u, s[2], eps)
    h = 1e-6  # central difference of P along the unicycle flow

    def p_of(state):
        return np.array([state[0] + eps * math.cos(state[2]), state[1] + eps * math.sin(state[2])])

    f = lambda q: _unicycle_rhs(q, v, w)  # noqa: E731
    dp = (p_of(_rk4(f, s, h)) - p_of(_rk4(f, s, -h))) / (2 * h)
    np.testing.assert_allclose(dp, u, atol=1e-8)


def test_point_p_law_rejects_zero_epsilon():
    with pytest.raises(InvalidArgument):
        p_velocity_to_unicycle((0.1, 0.0), 0.0, 0.0)


# -- joystick model ---------------------------------------------------------------------------
@given(v=st.floats(-1.0, 1.0), w=st.floats(-2.0, 2.0))
def test_joystick_model_inverts_exactly(v, w):
    xj, yj = velocity_to_joystick(v, w)
    v2, w2 = joystick_to_velocity(xj, yj)
    assert v2 == pytest.approx(v, abs=1e-15) and w2 == pytest.approx(w, abs=1e-15)
    assert math.copysign(1.0, yj) == math.copysign(1.0, v) or v == 0.0


@pytest.mark.parametrize(
    ("v", "w", "expected"),
    [
        (0.3, 0.45, (0.45 / 0.0225, 0.3 / 0.007871)),  # forward gain
        (-0.3, -0.45, (-0.45 / 0.0225, -0.3 / 0.009444)),  # reverse gain
        (0.0, 0.0, (0.0, 0.0)),
    ],
)
def test_joystick_model_uses_the_source_gains(v, w, expected):
    assert velocity_to_joystick(v, w) == pytest.approx(expected, rel=1e-15)
    assert joystick_to_velocity(*expected) == pytest.approx((v, w), abs=1e-15)


def test_joystick_model_rejects_nan():
    with pytest.raises(InvalidArgument):
        velocity_to_joystick(math.nan, 0.0)
    with pytest.raises(InvalidArgument):
        joystick_to_velocity(0.0, math.inf)


@pytest.mark.parametrize("cls", TRACKERS)
def test_single_point_path(cls):
    """A one-waypoint path is a go-to-goal task; at the robot's own position it is done."""
    tracker = cls()
    tracker.set_path([[2.0, 0.0]])
    assert tracker.step((0.0, 0.0, 0.0), 0.0).status == "tracking"
    tracker = cls()
    tracker.set_path([[1.0, 1.0]])
    cmd = tracker.step((1.0, 1.0, 0.3), 0.0)
    assert cmd.status == "done" and tracker.done and (cmd.v, cmd.w) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        ("WheelchairParams", "v_max", 0.0),
        ("WheelchairParams", "body_margin", -0.1),
        ("WheelchairParams", "body_radius", math.nan),
        ("WheelchairParams", "axle_weight", math.inf),
        ("PenaltyParams", "epsilon", -1.0),
        ("PenaltyParams", "body_radius", 0.0),
        ("OmniParams", "approach_speed", 0.0),
        ("PurePursuitParams", "dt_nominal", 0.0),
    ],
)
def test_every_trackers_params_name_the_bad_field(cls, field, value):
    # One declaration of each shared field (base.TrackerParams and its subclasses).
    module = {"WheelchairParams": "wheelchair", "PenaltyParams": "penalty_mpc",
              "OmniParams": "omni", "PurePursuitParams": "pure_pursuit"}[cls]  # fmt: skip
    params = getattr(importlib.import_module(f"crowdplan.tracking.{module}"), cls)
    with pytest.raises(InvalidArgument, match=rf"{cls}\.{field} must be"):
        params(**{field: value})


TRACKER_PARAMS = ("WheelchairParams", "OmniParams", "PurePursuitParams", "PenaltyParams")


@pytest.mark.parametrize("name", TRACKER_PARAMS)
def test_tracker_params_share_one_declaration_of_the_common_fields(name):
    import crowdplan.tracking as tracking
    from crowdplan.tracking.base import MPCParams, PointPParams, TrackerParams
    from crowdplan.tracking.penalty_mpc import PenaltyParams

    cls = getattr(tracking, name, None) or PenaltyParams
    assert issubclass(cls, TrackerParams)
    for base in (TrackerParams, MPCParams, PointPParams):
        if issubclass(cls, base):
            for f in dataclasses.fields(base):
                if not (cls is PenaltyParams and f.name == "approach_speed"):  # no None there
                    assert rules(cls)[f.name] is rules(base)[f.name], f.name


def test_each_tracker_keeps_its_own_defaults_of_the_shared_fields():
    from crowdplan.tracking import OmniParams, PurePursuitParams, WheelchairParams
    from crowdplan.tracking.penalty_mpc import PenaltyParams

    shared = ("v_max", "a_max", "goal_tolerance", "yaw_tolerance")
    assert [getattr(PurePursuitParams(), n) for n in shared] == [0.55, 0.2, 0.1, 0.05]
    assert [getattr(OmniParams(), n) for n in shared] == [0.5, 0.5, 0.05, 0.05]
    mpc = ("tau", "N", "switch_radius", "approach_speed", "robot_radius")
    assert [getattr(OmniParams(), n) for n in mpc] == [0.2, 15, 1.0, 0.5, 0.4]
    for cls in (WheelchairParams, PenaltyParams):
        assert [getattr(cls(), n) for n in shared + mpc] == [
            0.55, 0.2, 0.1, 0.05, 0.2, 15, 1.2, 0.55, 0.4
        ]  # fmt: skip
    assert PenaltyParams.__dataclass_fields__["approach_speed"].type == "float"  # never None


def test_the_omni_base_margin_is_checked_like_the_others():
    from crowdplan.tracking import OmniParams

    with pytest.raises(InvalidArgument, match=r"OmniParams\.robot_radius must be >= 0"):
        OmniParams(robot_radius=-0.1)
