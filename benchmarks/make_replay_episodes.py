"""Regenerate the bundled replay episodes (``crowdplan/humans/data/episodes``).

One file per test recording of the five ETH/UCY scenes, 40 episodes each (with, against
and across the flow in turn), seed 0, 10 m trips (shortened to no less than 6 m to fit
the room), starting at a frame with at least 3 people and 60 s of recording after it.
The files record each recording's SHA-256, so a run on another copy of the data refuses
episodes made on different bytes.

    python benchmarks/make_replay_episodes.py [--data tests/data/pedestrians] [--count 40]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crowdplan.humans.datasets import SCENES
from crowdplan.humans.episodes import file_sha256, make_episodes
from crowdplan.humans.replay import Recording
from crowdplan.sim.replay import BUNDLED_EPISODES, scene_files

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data",
        default=ROOT / "tests" / "data" / "pedestrians",
        type=Path,
        help="folder of the scenes (default tests/data/pedestrians)",
    )
    ap.add_argument("--count", type=int, default=40, help="episodes per recording (default 40)")
    ap.add_argument(
        "--out",
        type=Path,
        default=BUNDLED_EPISODES,
        help="folder of the episode files (default the bundled one)",
    )
    args = ap.parse_args()
    for scene in SCENES:
        for path in scene_files(args.data, scene):
            rec = Recording.from_file(path)
            eps = make_episodes(rec, args.count, seed=0, sha256=file_sha256(path))
            out = eps.save(args.out / f"{path.stem}.json")
            kinds = [e.kind for e in eps.episodes]
            lengths = [e.length for e in eps.episodes]
            print(
                f"{scene:6s} {path.name:18s} {len(eps)} episodes "
                f"({kinds.count('with')} with, {kinds.count('against')} against, "
                f"{kinds.count('across')} across), trips {min(lengths):.1f}-"
                f"{max(lengths):.1f} m -> {out.relative_to(ROOT)}"
            )


if __name__ == "__main__":
    main()
