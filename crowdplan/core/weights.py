"""The cost weights: one name for each weight, one unit for each name.

A weight trades one cost term against the planner's own cost (metres of path for
the grid and sampling planners, seconds for RRTX and the lattice planners). Every
setting, CLI option and experiment-file key that weighs a term uses the name
below, in its unit; ``tests/test_architecture.py`` refuses any other ``*_weight``
name in the package.

Examples
--------
>>> WEIGHTS["crowd_weight"].unit
'm per expected person met'
>>> sorted(WEIGHTS)
['axle_weight', 'cost_field_weight', 'crowd_weight', 'prediction_weight', 'proxemic_weight']
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["WEIGHTS", "Weight"]


@dataclass(frozen=True)
class Weight:
    """A weight's name, its unit, what it multiplies and where it is set."""

    name: str
    unit: str
    multiplies: str
    where: tuple[str, ...]


WEIGHTS: dict[str, Weight] = {
    w.name: w
    for w in (
        Weight(
            "crowd_weight",
            "m per expected person met",
            "the expected number of people met per metre of travel, from a crowd-density "
            "layer (ceiling cameras or a simulated crowd), converted at the planning radius "
            "and the map's resolution by crowdplan.costmaps.crowd_layer.crowd_layer",
            (
                "crowdplan plan --crowd-weight",
                "crowd_layer(weight=)",
                "NavigatorConfig.crowd_weight",
                "experiment files: crowd_weights",
            ),
        ),
        Weight(
            "proxemic_weight",
            "planner cost per unit of travel in full personal-space cost "
            "(m per m for path planners, s per s for RRTX)",
            "a tracked person's personal-space cost in [0, 1] "
            "(crowdplan.costmaps.proxemics), integrated along the path",
            ("NavigatorConfig.proxemic_weight", "RRTXConfig.proxemic_weight"),
        ),
        Weight(
            "prediction_weight",
            "s per second of expected collision probability",
            "the predicted people's occupancy probability at the robot's position and "
            "time (crowdplan.costmaps.people_cost), integrated over time",
            ("RRTXConfig.prediction_weight",),
        ),
        Weight(
            "cost_field_weight",
            "s of primitive cost per unit of Problem.cost's integral",
            "the integral of the problem's (already weighted) cost field along a "
            "primitive, against the primitive's time-plus-effort cost J",
            ("LatticeAStarConfig.cost_field_weight", "RRTStarMPConfig.cost_field_weight"),
        ),
        Weight(
            "axle_weight",
            "relative to the MPC's position-error weight",
            "the wheelchair MPC's stage cost on the axle centre's distance from the "
            "reference, besides point P's",
            ("WheelchairParams.axle_weight",),
        ),
    )
}
