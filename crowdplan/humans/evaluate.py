"""Run pedestrian predictors on ETH/UCY scenes and tabulate ADE/FDE and calibration.

The protocol is Social-GAN's (see :mod:`crowdplan.humans.datasets`): 8
observed steps, 12 predicted, 0.4 s per step, leave-one-scene-out splits.
Each person's state is taken at the last observed step, with the velocity of
the last displacement (:func:`~crowdplan.humans.state.estimate_velocities`).
With that estimator model (b)'s means are exactly constant velocity's, so (b)
and (c) differ only in their covariances.

The fitted models keep the structure of the source's model and choose its
noise levels, ``sigma_lat`` and ``sigma_speed``, by maximum likelihood (the
mean Gaussian NLL over all 12 steps and all training trajectories) on the
scene's *train* split, then are scored on its test split.

Examples
--------
>>> import crowdplan.humans.evaluate as ev
>>> sorted(ev.PUBLISHED_LINEAR)[:2], ev.PUBLISHED_LINEAR["eth"]
(['avg', 'eth'], (1.33, 2.94))
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
from scipy.optimize import minimize

from crowdplan.core import InvalidArgument
from crowdplan.humans.datasets import DT, SCENES, Windows, load_scene
from crowdplan.humans.metrics import Calibration, calibration, displacement_errors, gaussian_nll
from crowdplan.humans.prediction import ConstantVelocity, LinearHumanModel, Prediction
from crowdplan.humans.state import Pedestrians, VelocityEstimator

__all__ = [
    "COMPUTED_CVM",
    "NOISE_PARAMETERS",
    "PUBLISHED_LINEAR",
    "EvaluationTable",
    "NoiseParameter",
    "Predictor",
    "ResultRow",
    "default_fits",
    "default_models",
    "evaluate",
    "fit_noise",
    "format_table",
    "predict_windows",
]

#: Social GAN (Gupta et al., CVPR 2018) Table 1, "Linear", 12 steps: (ADE, FDE), m.
PUBLISHED_LINEAR: dict[str, tuple[float, float]] = {
    "eth": (1.33, 2.94),
    "hotel": (0.39, 0.72),
    "univ": (0.82, 1.59),
    "zara1": (0.62, 1.21),
    "zara2": (0.77, 1.48),
    "avg": (0.79, 1.59),
}
#: Constant velocity computed in ``tests/data/pedestrians/SOURCES.md`` (a regression target,
#: not published).
COMPUTED_CVM: dict[str, tuple[float, float]] = {
    "eth": (1.00, 2.23),
    "hotel": (0.32, 0.62),
    "univ": (0.52, 1.17),
    "zara1": (0.43, 0.96),
    "zara2": (0.33, 0.73),
    "avg": (0.52, 1.14),
}
AVG = "avg"

NoiseParameter = Literal["sigma_lat", "sigma_speed"]
#: The noise levels :func:`fit_noise` can fit.
NOISE_PARAMETERS: tuple[NoiseParameter, ...] = ("sigma_lat", "sigma_speed")


class Predictor(Protocol):
    """Anything with ``predict(people, steps) -> Prediction``."""

    def predict(self, people: Pedestrians, steps: int | None = None) -> Prediction: ...


@dataclass(frozen=True)
class ResultRow:
    """Scores of one predictor on one scene (or ``"avg"``: the mean over scenes)."""

    model: str
    scene: str
    ade: float
    fde: float
    num_windows: int
    num_trajectories: int
    calibration: Calibration
    predictor: object = None


@dataclass(frozen=True)
class EvaluationTable:
    """All rows of an evaluation, in model then scene order, AVG last per model."""

    rows: tuple[ResultRow, ...]

    @property
    def models(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.model for r in self.rows))

    @property
    def scenes(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.scene for r in self.rows))

    def get(self, model: str, scene: str) -> ResultRow:
        """The row of ``model`` on ``scene``."""
        for row in self.rows:
            if row.model == model and row.scene == scene:
                return row
        raise InvalidArgument(f"no result for model {model!r} on scene {scene!r}")


def default_models() -> dict[str, Predictor]:
    """(a) the source's model at 1.2 m/s, (b) with the observed speed, (c) constant velocity."""
    return {
        "(a) source, 1.2 m/s": LinearHumanModel(),
        "(b) source, observed speed": LinearHumanModel(speed="observed"),
        "(c) constant velocity": ConstantVelocity(),
    }


def default_fits() -> dict[str, tuple[LinearHumanModel, tuple[NoiseParameter, ...]]]:
    """Models (a) and (b) with both noise levels fitted, and (b) with ``sigma_lat`` only."""
    return {
        "(a) fitted sigma_lat+speed": (LinearHumanModel(), NOISE_PARAMETERS),
        "(b) fitted sigma_lat+speed": (LinearHumanModel(speed="observed"), NOISE_PARAMETERS),
        "(b) fitted sigma_lat only": (LinearHumanModel(speed="observed"), ("sigma_lat",)),
    }


def predict_windows(
    model: Predictor, windows: Windows, estimator: VelocityEstimator = "last"
) -> Prediction:
    """Predict every trajectory of ``windows`` from its observed part."""
    people = Pedestrians.from_tracks(windows.observed, DT, estimator=estimator)
    return model.predict(people, windows.future.shape[0])


def _score(
    model: str, scene: str, predictor: Predictor, windows: Windows, estimator: VelocityEstimator
) -> ResultRow:
    # Constant velocity *is* the last-displacement extrapolation (Schöller et al.);
    # the estimator choice applies to the linear models only.
    if isinstance(predictor, ConstantVelocity):
        estimator = "last"
    pred = predict_windows(predictor, windows, estimator)
    errors = displacement_errors(pred.means, windows.future)
    return ResultRow(
        model=model,
        scene=scene,
        ade=float(errors.mean()),
        fde=float(errors[-1].mean()),
        num_windows=windows.num_windows,
        num_trajectories=windows.num_trajectories,
        calibration=calibration(pred.means, pred.covariances, windows.future),
        predictor=predictor,
    )


def _average(rows: Sequence[ResultRow]) -> ResultRow:
    """Mean over scenes of each number, as the benchmark's AVG column."""
    cals = [r.calibration for r in rows]

    def mean_steps(name: str) -> tuple[float, ...]:
        return tuple(float(v) for v in np.mean([getattr(c, name) for c in cals], axis=0))

    return ResultRow(
        model=rows[0].model,
        scene=AVG,
        ade=float(np.mean([r.ade for r in rows])),
        fde=float(np.mean([r.fde for r in rows])),
        num_windows=sum(r.num_windows for r in rows),
        num_trajectories=sum(r.num_trajectories for r in rows),
        calibration=Calibration(
            mean_steps("inside_1sigma"), mean_steps("inside_2sigma"), mean_steps("nll")
        ),
    )


def fit_noise(
    base: LinearHumanModel,
    windows: Windows,
    estimator: VelocityEstimator = "last",
    parameters: Sequence[NoiseParameter] = NOISE_PARAMETERS,
) -> LinearHumanModel:
    """``base`` with its noise levels fitted by maximum likelihood.

    The objective is the mean Gaussian NLL of the true future positions over
    every step and trajectory; it is minimised over the logarithms of the
    chosen standard deviations by Nelder-Mead, from the base's values (or
    0.05 where the base has 0). Parameters not listed keep the base's value.

    Parameters
    ----------
    base : LinearHumanModel
    windows : Windows
        Training trajectories.
    estimator : {"last", "lsq"}
    parameters : sequence of {"sigma_lat", "sigma_speed"}

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> true = LinearHumanModel(speed="observed", sigma_lat=1.0, sigma_speed=0.2, min_std=1e-3)
    >>> obs = np.cumsum(np.broadcast_to([0.5, 0.0], (8, 4000, 2)), axis=0)
    >>> pred = true.predict(Pedestrians.from_tracks(obs, DT), 12)
    >>> noise = np.linalg.cholesky(pred.covariances) @ rng.standard_normal((12, 4000, 2, 1))
    >>> w = Windows(obs, pred.means + noise[..., 0], np.arange(4000), np.arange(4000),
    ...             np.zeros(4000, int), 4000)
    >>> fitted = fit_noise(replace(true, sigma_lat=0.5, sigma_speed=0.0), w)
    >>> round(fitted.sigma_lat, 1), round(fitted.sigma_speed, 1)
    (1.0, 0.2)
    """
    names = tuple(dict.fromkeys(parameters))
    if not names or any(n not in NOISE_PARAMETERS for n in names):
        raise InvalidArgument(f"parameters must be among {NOISE_PARAMETERS}, got {parameters!r}")
    people = Pedestrians.from_tracks(windows.observed, DT, estimator=estimator)
    steps = windows.future.shape[0]

    def model_at(log_sigmas: np.ndarray) -> LinearHumanModel:
        values = {n: float(v) for n, v in zip(names, np.exp(log_sigmas), strict=True)}
        return replace(base, **values)

    def objective(log_sigmas: np.ndarray) -> float:
        pred = model_at(log_sigmas).predict(people, steps)
        return float(gaussian_nll(pred.means, pred.covariances, windows.future).mean())

    start = np.log([max(getattr(base, n), 0.05) for n in names])
    best = minimize(objective, start, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-6})
    return model_at(best.x)


def evaluate(
    test_root: str | Path,
    scenes: Sequence[str] = SCENES,
    models: Mapping[str, Predictor] | None = None,
    *,
    train_root: str | Path | None = None,
    fit_bases: Mapping[str, tuple[LinearHumanModel, Sequence[NoiseParameter]]] | None = None,
    estimator: VelocityEstimator = "last",
) -> EvaluationTable:
    """Score predictors on the test split of each scene.

    Parameters
    ----------
    test_root : path
        Folder with ``<scene>/test/*.txt``.
    scenes : sequence of str
        Scene names (default all five). An ``avg`` row per model is added when
        more than one scene is given.
    models : mapping of name to predictor, optional
        Default :func:`default_models`.
    train_root : path, optional
        Folder with ``<scene>/train/*.txt``; when given, each of ``fit_bases``
        is fitted per scene (:func:`fit_noise`) and scored too.
    fit_bases : mapping of name to (LinearHumanModel, parameters), optional
        Models to fit and the noise parameters to fit in each. Default:
        :func:`default_fits`.
    estimator : {"last", "lsq"}
        Velocity estimator of the observed state for the linear models
        (``"last"``, the default, scores better on average: ADE 0.52 m for
        (b) against 0.58 m with ``"lsq"``). :class:`ConstantVelocity` always
        uses the last displacement, which defines it.

    Returns
    -------
    EvaluationTable
    """
    models = dict(default_models() if models is None else models)
    if train_root is not None and fit_bases is None:
        fit_bases = default_fits()
    per_model: dict[str, list[ResultRow]] = {name: [] for name in models}
    per_model.update({name: [] for name in (fit_bases or {}) if train_root is not None})
    for scene in scenes:
        test = load_scene(test_root, scene, "test")
        for name, predictor in models.items():
            per_model[name].append(_score(name, scene, predictor, test, estimator))
        if train_root is None:
            continue
        train = load_scene(train_root, scene, "train")
        for name, (base, parameters) in (fit_bases or {}).items():
            fitted = fit_noise(base, train, estimator, parameters)
            per_model[name].append(_score(name, scene, fitted, test, estimator))
    rows: list[ResultRow] = []
    for scene_rows in per_model.values():
        rows.extend(scene_rows)
        if len(scene_rows) > 1:
            rows.append(_average(scene_rows))
    return EvaluationTable(tuple(rows))


def _steps(values: Sequence[float]) -> str:
    return " ".join(f"{v:5.2f}" for v in values)


def format_table(table: EvaluationTable) -> str:
    """Plain-text ADE/FDE table beside the published Linear row, then calibration."""
    scenes = table.scenes
    lines = ["ADE / FDE (m), 8 observed + 12 predicted steps of 0.4 s"]
    lines.append(f"{'model':32s}" + "".join(f"{s.upper():>14s}" for s in scenes))
    for model in table.models:
        cells = [table.get(model, s) for s in scenes]
        lines.append(f"{model:32s}" + "".join(f"{c.ade:6.3f} /{c.fde:6.3f}" for c in cells))
    for label, ref in (
        ("S-GAN Linear (published)", PUBLISHED_LINEAR),
        ("CVM (computed)", COMPUTED_CVM),
    ):
        known = [ref.get(s) for s in scenes]
        lines.append(
            f"{label:32s}"
            + "".join(f"{k[0]:6.2f} /{k[1]:6.2f}" if k else f"{'-':>14s}" for k in known)
        )
    lines.append("")
    lines.append(
        "Calibration per horizon step 1..12: fraction inside the 1-sigma ellipse "
        "(calibrated: 0.39), 2-sigma (0.86), mean NLL (nats)"
    )
    for model in table.models:
        lines.append(f"{model}")
        for s in scenes:
            cal = table.get(model, s).calibration
            lines.append(f"  {s:6s} 1s  {_steps(cal.inside_1sigma)}")
            lines.append(f"  {'':6s} 2s  {_steps(cal.inside_2sigma)}")
            lines.append(f"  {'':6s} nll {_steps(cal.nll)}")
    fitted = [r for r in table.rows if r.scene != AVG and isinstance(r.predictor, LinearHumanModel)]
    if fitted:
        lines.append("")
        lines.append("Noise levels (sigma_lat m/s^2, sigma_speed m/s)")
        for r in fitted:
            p = r.predictor
            lines.append(f"  {r.model:32s} {r.scene:6s} {p.sigma_lat:7.4f} {p.sigma_speed:7.4f}")
    return "\n".join(lines)
