"""Pedestrians: state, linear prediction, occupancy probability, ETH/UCY data, metrics,
and crowd simulation (ORCA through pyrvo, and a numpy social-force model).

Examples
--------
>>> from crowdplan.humans import LinearHumanModel, Pedestrians, occupancy_probability
>>> crowd = Pedestrians(ids=[1, 2], positions=[[0, 0], [4, 1]],
...                     velocities=[[1.2, 0], [-1.0, 0]])
>>> pred = LinearHumanModel().predict(crowd, steps=10)  # 4 s ahead, 0.4 s steps
>>> pred.means.shape, pred.covariances.shape
((10, 2, 2), (10, 2, 2, 2))
>>> p = occupancy_probability(pred, [[2.0, 0.5]], robot_radius=0.35)  # shape (10, 1)
>>> bool(p.max() > 0.5)
True
"""

from crowdplan.humans.datasets import (
    DatasetFormatError,
    TrajectoryFile,
    Windows,
    load_scene,
    load_trajectories,
    social_gan_windows,
)
from crowdplan.humans.metrics import Calibration, ade, calibration, fde, gaussian_nll
from crowdplan.humans.occupancy import (
    combine_people,
    disc_overlap_probability,
    occupancy_probability,
)
from crowdplan.humans.prediction import (
    NOMINAL_SPEED,
    ConstantVelocity,
    LinearHumanModel,
    Prediction,
)
from crowdplan.humans.scenarios import Scenario, make_scenario, scenario_names
from crowdplan.humans.simulation import (
    CrowdSimulator,
    RobotState,
    make_simulator,
    min_pairwise_gap,
    simulator_names,
)
from crowdplan.humans.state import Pedestrians, estimate_velocities

__all__ = [
    "NOMINAL_SPEED",
    "Calibration",
    "ConstantVelocity",
    "CrowdSimulator",
    "DatasetFormatError",
    "LinearHumanModel",
    "Pedestrians",
    "Prediction",
    "RobotState",
    "Scenario",
    "TrajectoryFile",
    "Windows",
    "ade",
    "calibration",
    "combine_people",
    "disc_overlap_probability",
    "estimate_velocities",
    "fde",
    "gaussian_nll",
    "load_scene",
    "load_trajectories",
    "make_scenario",
    "make_simulator",
    "min_pairwise_gap",
    "occupancy_probability",
    "scenario_names",
    "simulator_names",
    "social_gan_windows",
]
