"""Field rules declared with the field (crowdplan.core.fields), and the trackers' shared base."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import (
    fraction,
    integer,
    nonnegative,
    one_of,
    positive,
    problem,
    real,
    rules,
    validate,
)


@dataclasses.dataclass(frozen=True)
class Demo:
    speed: float = positive(0.5, unit="m/s")
    margin: float | None = nonnegative(None, none=True)
    share: float = fraction(0.25)
    fade: float = nonnegative(1.0, finite=False, note="inf: no fade")
    angle: float = real(1.0, gt=0.0, le=math.pi, unit="rad")
    count: int = integer(3, ge=1)
    mode: str = one_of("fast", "slow", "off", default="fast")
    flag: bool = False
    name: str = ""

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class Faster(Demo):
    speed: float = 1.0  # a new default, the same rule


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("speed", 0.0, "Demo.speed must be > 0 m/s, got 0.0"),
        ("speed", math.inf, "Demo.speed must be finite and > 0 m/s, got inf"),
        ("speed", math.nan, "Demo.speed must be > 0 m/s, got nan"),
        ("speed", True, "Demo.speed must be > 0 m/s, got True"),
        ("speed", "1", "Demo.speed must be > 0 m/s, got '1'"),
        ("speed", None, "Demo.speed must be > 0 m/s, got None"),
        ("margin", -1.0, "Demo.margin must be >= 0 or None, got -1.0"),
        ("share", 1.5, "Demo.share must be in [0, 1], got 1.5"),
        ("fade", -1.0, "Demo.fade must be >= 0 (inf: no fade), got -1.0"),
        ("angle", 4.0, "Demo.angle must be in (0, pi] rad, got 4.0"),
        ("count", 0, "Demo.count must be an integer >= 1, got 0"),
        ("count", 2.0, "Demo.count must be an integer >= 1, got 2.0"),
        ("mode", "on", "Demo.mode must be one of 'fast', 'slow' or 'off', got 'on'"),
    ],
)
def test_a_broken_rule_names_class_field_and_value(field, value, message):
    with pytest.raises(InvalidArgument) as info:
        Demo(**{field: value})
    assert str(info.value) == message


def test_accepted_values():
    ok = Demo(speed=np.float32(0.3), margin=None, fade=math.inf, count=np.int64(2), mode="off")
    assert ok.count == 2 and ok.fade == math.inf
    assert Demo(angle=math.pi).angle == math.pi  # the inclusive bound


def test_a_redeclared_default_keeps_the_base_rule():
    assert Faster().speed == 1.0
    assert rules(Faster)["speed"] is rules(Demo)["speed"]
    with pytest.raises(InvalidArgument, match=r"Faster\.speed must be > 0 m/s"):
        Faster(speed=-1.0)


def test_problem_uses_the_rule_else_the_annotation():
    assert problem(Demo, "speed", 0.2) is None
    assert problem(Demo, "speed", -2) == "must be > 0 m/s, got -2"
    assert problem(Demo, "flag", "yes") == "must be bool, got 'yes'"
    assert problem(Demo, "name", 3) == "must be str, got 3"
    assert problem(Demo, "flag", True) is None


def test_validate_like_takes_another_class_rules_and_name():
    @dataclasses.dataclass(frozen=True)
    class Part:
        speed: float
        count: int

        def __post_init__(self) -> None:
            validate(self, like=Demo)

    assert Part(0.1, 2).count == 2
    with pytest.raises(InvalidArgument, match=r"^Demo\.count must be an integer >= 1, got 0$"):
        Part(0.1, 0)


def test_messages_show_numpy_values_as_the_user_wrote_them():
    """Values arrive as numpy arrays and scalars from library callers; the message shows
    ``[nan, 1.5]`` and ``nan``, not ``array([nan, 1.5])`` or ``np.float64(nan)``."""
    from crowdplan.maps.grid import OccupancyGrid
    from crowdplan.planners.base import Problem
    from crowdplan.tracking import WheelchairParams

    grid = OccupancyGrid(np.zeros((20, 20), np.int8), 0.1)
    cases = [
        (lambda: OccupancyGrid(grid.data, np.float64(np.nan)), "got nan"),
        (lambda: OccupancyGrid(grid.data, 0.1, origin=np.array([np.nan, 0, 0])),
         r"got \[nan, 0\.0, 0\.0\]"),
        (lambda: Problem(grid, np.array([np.nan, 1.5]), (1, 1)), r"got \[nan, 1\.5\]"),
        (lambda: WheelchairParams(v_max=np.float64(np.nan)), "got nan$"),
    ]  # fmt: skip
    for make, message in cases:
        with pytest.raises(InvalidArgument, match=message) as err:
            make()
        assert "np." not in str(err.value) and "array(" not in str(err.value)
