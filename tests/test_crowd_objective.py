"""The fast crowd edge cost equals the exact traversal's, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from crowdplan.core import InvalidArgument
from crowdplan.planners._crowd_objective import (
    CrowdEdgeCost,
    edge_cost,
    edge_cost_fast,
    nonzero_table,
)

RES = 0.05
H, W = 40, 60


def sparse_field(seed: int) -> np.ndarray:
    """Mostly zero, with a few blocks and single cells of cost, and a cost cell on the border."""
    rng = np.random.default_rng(seed)
    field = np.zeros((H, W))
    for _ in range(3):
        r, c = rng.integers(0, H - 5), rng.integers(0, W - 5)
        field[r : r + rng.integers(1, 6), c : c + rng.integers(1, 6)] = rng.uniform(0.1, 3.0)
    field[rng.integers(0, H), rng.integers(0, W)] = 1e-300  # tiny but not zero
    field[0, rng.integers(0, W)] = 2.0
    return field


FIELDS = [sparse_field(s) for s in range(4)] + [np.zeros((H, W)), np.full((H, W), 0.5)]
x_coord = st.floats(0.0, W * RES, allow_nan=False)
y_coord = st.floats(0.0, H * RES, allow_nan=False)
# Multiples of the resolution put end points on grid lines and corners on purpose.
x_line = st.integers(0, W).map(lambda k: k * RES)
y_line = st.integers(0, H).map(lambda k: k * RES)


def reference(field: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> float:
    return edge_cost(field, x0, y0, x1, y1, 1.0 / RES, RES)


@settings(max_examples=400, deadline=None)
@given(
    st.sampled_from(range(len(FIELDS))),
    st.one_of(x_coord, x_line),
    st.one_of(y_coord, y_line),
    st.one_of(x_coord, x_line),
    st.one_of(y_coord, y_line),
)
@example(0, 0.05, 0.05, 2.95, 1.95)  # from the first interior cell to the last
@example(4, 0.05, 0.05, 2.9499999999999997, 1.9499999999999997)  # just inside the box limit
@example(4, 0.0, 0.0, 3.0, 2.0)  # corner to corner on the map's border: inf
def test_fast_cost_equals_traversal(k, x0, y0, x1, y1):
    field = FIELDS[k]
    cost = CrowdEdgeCost(field, RES)
    expected = reference(field, x0, y0, x1, y1)
    got = cost(x0, y0, x1, y1)
    assert got == expected or (math.isinf(got) and math.isinf(expected))
    # the dispatcher and the entry point are the same compiled function
    assert edge_cost_fast(cost.values, cost.table, x0, y0, x1, y1, 1.0 / RES, RES) == got


def test_shortcut_skips_the_traversal_only_inside_zero_boxes():
    field = np.zeros((H, W))
    cost = CrowdEdgeCost(field, RES)
    # Poison the values behind the table's back: where the shortcut applies the
    # traversal does not run (the poison is not seen); near the map's border it runs.
    cost.values[10, 10] = 100.0
    assert cost(0.3, 0.3, 0.8, 0.8) == math.hypot(0.5, 0.5)  # box rows/cols 5..16
    assert cost(0.01, 0.01, 0.8, 0.8) > 5.0  # column 0: the box reaches the border


def test_widened_box_sees_a_cost_cell_one_cell_away():
    field = np.zeros((H, W))
    field[30, 50] = 1.0
    cost = CrowdEdgeCost(field, RES)
    cost.values[30, 50] = 0.0  # now only the table knows: the traversal must run
    cost.values[20, 20] = 7.0  # ... and this poison shows that it ran
    # a segment in row 20 ending in column 49: its widened box holds column 50
    assert cost(0.9, 1.025, 2.49, 1.025) > 1.0
    # the same segment ending in column 48: no table entry in the widened box
    assert cost(0.9, 1.025, 2.44, 1.025) == pytest.approx(1.54, abs=1e-12)


def test_cost_of_a_segment_through_a_cost_cell():
    field = np.zeros((H, W))
    field[30, 50] = 1.0
    # length 0.1 m, of which 0.05 m in the cell at 1 per metre
    assert CrowdEdgeCost(field, RES)(2.5, 1.525, 2.6, 1.525) == pytest.approx(0.15, abs=1e-12)


def test_nan_coordinates_do_not_index_the_table():
    cost = CrowdEdgeCost(np.zeros((H, W)), RES)
    # NaN fails the box test and goes to the traversal, whatever that returns for it
    got = cost(math.nan, 0.5, 1.0, 1.0)
    expected = reference(np.zeros((H, W)), math.nan, 0.5, 1.0, 1.0)
    assert (math.isnan(got) and math.isnan(expected)) or got == expected


def test_nonzero_table_counts_blocks():
    rng = np.random.default_rng(3)
    field = np.where(rng.random((H, W)) < 0.2, rng.random((H, W)), 0.0)
    field[5, 7] = np.nan
    table = nonzero_table(field)
    for r0, r1, c0, c1 in [(0, H, 0, W), (3, 9, 4, 20), (5, 6, 7, 8), (10, 10, 3, 5)]:
        count = table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0]
        assert count == np.count_nonzero(field[r0:r1, c0:c1] != 0)


@pytest.mark.parametrize(
    ("per_metre", "resolution", "field"),
    [
        (np.zeros(5), 0.05, "per_metre"),
        (np.zeros((2, 2)), 0.0, "resolution"),
        (np.zeros((2, 2)), math.nan, "resolution"),
    ],
)
def test_bad_input_names_the_field(per_metre, resolution, field):
    with pytest.raises(InvalidArgument, match=field):
        CrowdEdgeCost(per_metre, resolution)
