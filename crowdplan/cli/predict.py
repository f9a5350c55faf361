"""``crowdplan predict``: pedestrian predictors scored on ETH/UCY."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np

from crowdplan.cli.common import add_command, check_figure_path, emit, log
from crowdplan.core import InvalidArgument


def _pedestrian_root(flag: str | None) -> Path:
    root = Path(flag) if flag else None
    if root is None:
        env = os.environ.get("CROWDPLAN_PEDESTRIANS")
        root = Path(env) if env else None
    if root is None or not root.is_dir():
        raise InvalidArgument(
            "pedestrian data folder not found"
            + (f": {root}" if root else "")
            + "; pass --data DIR (Social-GAN layout: DIR/<scene>/{train,test}/*.txt) "
            "or set CROWDPLAN_PEDESTRIANS"
        )
    return root


def _rows_as_dicts(table: Any) -> list[dict]:
    rows = []
    for r in table.rows:
        rows.append(
            {
                "model": r.model,
                "scene": r.scene,
                "ade": r.ade,
                "fde": r.fde,
                "windows": r.num_windows,
                "trajectories": r.num_trajectories,
                "inside_1sigma": list(r.calibration.inside_1sigma),
                "inside_2sigma": list(r.calibration.inside_2sigma),
                "nll": list(r.calibration.nll),
            }
        )
    return rows


def run_predict(args: argparse.Namespace) -> int:
    from crowdplan.humans.datasets import SCENES
    from crowdplan.humans.evaluate import default_models, evaluate, format_table

    root = _pedestrian_root(args.data)
    scenes = list(SCENES) if args.scene == "all" else [args.scene]
    models = default_models()
    if args.model != "all":
        wanted = {"a": "(a)", "b": "(b)", "c": "(c)"}[args.model]
        models = {k: v for k, v in models.items() if k.startswith(wanted)}
    if args.out and Path(args.out).suffix.lower() not in (".json", ".csv"):
        raise InvalidArgument(f"--out must end in .json or .csv, got {args.out}")
    check_figure_path(args.plot)
    log.info("evaluating %s on %s from %s", ", ".join(models), ", ".join(scenes), root)
    table = evaluate(root, scenes, models, train_root=root if args.fit else None)
    rows = _rows_as_dicts(table)
    if args.out:
        from crowdplan.fileio import write_csv, write_json

        if Path(args.out).suffix.lower() == ".csv":
            keys = ["model", "scene", "ade", "fde", "windows", "trajectories"]
            write_csv(args.out, keys, [[r[k] for k in keys] for r in rows])
        else:
            write_json(args.out, rows)
    if args.plot:
        _plot_prediction(args, root, scenes[0], models)
    if args.json:
        emit(rows)
    else:
        print(format_table(table))
    return 0


def _plot_prediction(args: argparse.Namespace, root: Path, scene: str, models: dict) -> None:
    """Draw the busiest test window of ``scene`` with the first selected model."""
    from crowdplan.humans.datasets import load_scene
    from crowdplan.humans.evaluate import predict_windows
    from crowdplan.plotting import plot_prediction, save_figure

    windows = load_scene(root, scene, "test")
    counts = np.bincount(windows.window)
    busiest = int(np.argmax(counts)) if args.window is None else args.window
    if not 0 <= busiest < windows.num_windows:
        raise InvalidArgument(f"--window must be in [0, {windows.num_windows - 1}], got {busiest}")
    name, model = next(iter(models.items()))
    pred = predict_windows(model, windows)
    pick = windows.window == busiest
    fig, _ = plot_prediction(
        windows.observed[:, pick],
        windows.future[:, pick],
        pred.means[:, pick],
        pred.covariances[:, pick],
        title=f"{scene} test window {busiest} ({int(pick.sum())} people): {name}",
    )
    save_figure(fig, args.plot)


def add_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "predict",
        help="score pedestrian predictors on ETH/UCY (ADE, FDE, calibration)",
        description="Evaluate the source's linear human-motion model (at 1.2 m/s and at the "
        "observed speed) and constant velocity on the ETH/UCY test splits with the "
        "Social-GAN protocol (8 observed, 12 predicted steps of 0.4 s), beside the "
        "published Social-GAN 'Linear' row.",
    )
    p.add_argument(
        "--scene",
        default="all",
        choices=("eth", "hotel", "univ", "zara1", "zara2", "all"),
        help="the ETH/UCY scene to score, or all five (default %(default)s)",
    )
    p.add_argument(
        "--model",
        default="all",
        choices=("a", "b", "c", "all"),
        help="a: source model at 1.2 m/s, b: at the observed speed, c: constant velocity "
        "(default %(default)s)",
    )
    p.add_argument(
        "--data",
        metavar="DIR",
        help="ETH/UCY folder in the Social-GAN layout (default $CROWDPLAN_PEDESTRIANS)",
    )
    p.add_argument(
        "--fit",
        action="store_true",
        help="also fit the noise levels on each scene's train split and score them (slow)",
    )
    p.add_argument("--json", action="store_true", help="print rows as JSON instead of a table")
    p.add_argument("--out", metavar="FILE", help="write the rows to FILE.json or FILE.csv")
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="draw one test window of the (first) scene with the (first) model's predicted "
        "means and 1-/2-sigma ellipses",
    )
    p.add_argument(
        "--window", type=int, help="window index to draw (default: the one with most people)"
    )
    p.set_defaults(run=run_predict)
