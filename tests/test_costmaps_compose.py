"""Composition of cost layers: per-metre field, parts, and agreement with edge costs."""

from __future__ import annotations

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.costmaps import CostLayer, PlanningCost, edge_costs
from crowdplan.maps.grid import OccupancyGrid

GRID = OccupancyGrid(np.zeros((30, 40), np.int8), resolution=0.25)


def layers(seed: int = 0) -> list[CostLayer]:
    rng = np.random.default_rng(seed)
    return [
        CostLayer("cameras", rng.random(GRID.shape), weight=2.0, part="crowd"),
        CostLayer("personal space", rng.random(GRID.shape), weight=0.5, part="proxemic"),
    ]


def test_parts_are_the_weighted_edge_costs_of_each_layer():
    cost = PlanningCost(GRID, layers())
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0, [10, 7.5], (20, 2)), rng.uniform(0, [10, 7.5], (20, 2))
    parts = cost.edge_costs(a, b)
    crowd, prox = layers()
    np.testing.assert_allclose(parts["crowd"], 2.0 * edge_costs(crowd.values, GRID, a, b))
    np.testing.assert_allclose(parts["proxemic"], 0.5 * edge_costs(prox.values, GRID, a, b))
    assert np.all(parts["prediction"] == 0)


def test_per_metre_field_integrates_to_the_length_weighted_cost():
    cost = PlanningCost(GRID, layers())
    # along a row of cell centres the field is piecewise constant: integral = sum * h
    path = np.array([[0.125, 1.125], [9.875, 1.125]])
    field = cost.per_metre()
    row = field[4, :]
    integral = row.sum() * 0.25 - (row[0] + row[-1]) * 0.125  # half cells at both ends
    total = sum(cost.path_parts(path).values())
    assert total == pytest.approx(integral, rel=1e-12)


def test_sum_form_is_available():
    cost = PlanningCost(GRID, [CostLayer("ones", np.ones(GRID.shape))], form="sum")
    assert cost.path_parts([[0.1, 0.1], [0.9, 0.1]])["crowd"] == 4.0


def test_bad_layers():
    with pytest.raises(InvalidArgument, match="finite and >= 0"):
        CostLayer("x", -np.ones((2, 2)))
    with pytest.raises(InvalidArgument, match="weight"):
        CostLayer("x", np.ones((2, 2)), weight=-1)
    with pytest.raises(InvalidArgument, match="part"):
        CostLayer("x", np.ones((2, 2)), part="mood")
    with pytest.raises(InvalidArgument, match="shape"):
        PlanningCost(GRID, [CostLayer("x", np.ones((2, 2)))])
