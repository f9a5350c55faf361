"""Closed-loop runs among recorded crowds: the config of one replay episode.

A scene's recordings are the ``*.txt`` files of ``DATA/SCENE/test`` (the Social-GAN
layout of ETH/UCY; ``tests/data/pedestrians`` and ``../shared/data/pedestrians``
hold them). Each recording has its episodes (:mod:`crowdplan.humans.episodes`): the
bundled ones in ``crowdplan/humans/data/episodes`` unless an episode file is given.
A scene's episodes are its recordings' episodes in file-name order, numbered from 0
(``univ``: ``students001`` then ``students003``). :func:`replay_config` builds the run
of one: the room around the recording (:func:`~crowdplan.humans.replay.room_around`),
the episode's start, goal and start time, people who do not see the chair.

Examples
--------
>>> from pathlib import Path
>>> data = Path(__file__).parents[2] / "tests" / "data" / "pedestrians"
>>> cfg = replay_config(data, "zara1", 0, tracker="pure_pursuit")
>>> cfg.replay.recording.name, cfg.scenario, cfg.people_see_robot, cfg.start == cfg.start
('crowds_zara01', None, False, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crowdplan.core import InvalidArgument
from crowdplan.humans.episodes import Episode, EpisodeSet
from crowdplan.humans.replay import Recording, Replay, room_around
from crowdplan.sim.runner import SimConfig

__all__ = [
    "BUNDLED_EPISODES",
    "SceneEpisode",
    "episode_world",
    "replay_config",
    "scene_episodes",
    "scene_files",
]

#: Folder of the bundled episode files, one ``<recording>.json`` per recording.
BUNDLED_EPISODES = Path(__file__).resolve().parents[1] / "humans" / "data" / "episodes"


@dataclass(frozen=True)
class SceneEpisode:
    """One episode of a scene: the recording file it plays and the episode."""

    recording: Path
    episodes: EpisodeSet
    episode: Episode


def scene_files(data: str | Path, scene: str) -> list[Path]:
    """The recordings of ``scene``: ``data/scene/test/*.txt`` in name order."""
    folder = Path(data) / scene / "test"
    if not Path(data).is_dir():
        raise InvalidArgument(f"pedestrian data folder not found: {data}")
    files = sorted(folder.glob("*.txt"))
    if not files:
        scenes = sorted(p.name for p in Path(data).iterdir() if (p / "test").is_dir())
        raise InvalidArgument(
            f"no recordings in {folder}; scenes in {data}: {', '.join(scenes) or 'none'}"
        )
    return files


def scene_episodes(
    data: str | Path, scene: str, episodes: str | Path | None = None
) -> list[SceneEpisode]:
    """Every episode of ``scene``, in order; ``episodes`` replaces the bundled files (one
    episode file, for a scene of one recording)."""
    files = scene_files(data, scene)
    if episodes is not None:
        sets = [EpisodeSet.load(episodes)]
        files = [f for f in files if f.name == sets[0].recording]
        if not files:
            raise InvalidArgument(
                f"episode file {episodes} is for {sets[0].recording}, not a recording of "
                f"{scene} in {data}"
            )
    else:
        sets = []
        for f in files:
            bundled = BUNDLED_EPISODES / f"{f.stem}.json"
            if not bundled.is_file():
                raise InvalidArgument(
                    f"no bundled episodes for {f.name}: give an episode file "
                    "(crowdplan.humans.episodes.make_episodes)"
                )
            sets.append(EpisodeSet.load(bundled))
    out = []
    for f, s in zip(files, sets, strict=True):
        s.check_recording(f)
        out.extend(SceneEpisode(f, s, e) for e in s.episodes)
    return out


def episode_world(
    data: str | Path,
    scene: str,
    episode: int,
    episodes: str | Path | None = None,
    *,
    people: bool = True,
) -> dict[str, Any]:
    """The :class:`~crowdplan.sim.SimConfig` fields an episode of ``scene`` sets: the room
    around the recording, the replayed crowd (none with ``people=False``: the same trip
    with nobody), the start and the goal."""
    every = scene_episodes(data, scene, episodes)
    if isinstance(episode, bool) or not isinstance(episode, int) or not (0 <= episode < len(every)):
        raise InvalidArgument(
            f"episode {episode!r} is not an episode of {scene} (0 .. {len(every) - 1})"
        )
    chosen = every[episode]
    s = chosen.episodes
    recording = Recording.from_file(chosen.recording, s.seconds_per_frame)
    return {
        "map": room_around(recording, s.margin, s.resolution),
        "scenario": None,
        "replay": Replay(recording, chosen.episode.t0) if people else None,
        "start": chosen.episode.start,
        "goal": chosen.episode.goal,
    }


def replay_config(
    data: str | Path,
    scene: str,
    episode: int,
    episodes: str | Path | None = None,
    **options: Any,
) -> SimConfig:
    """The :class:`~crowdplan.sim.SimConfig` of episode ``episode`` of ``scene``.

    ``options`` are further :class:`SimConfig` fields (planner, tracker, ...); the map,
    the crowd, the start and the goal come from the episode (:func:`episode_world`).
    """
    for key in ("map", "scenario", "start", "goal", "replay", "people_see_robot"):
        if key in options:
            raise InvalidArgument(f"replay_config sets {key} from the episode; do not give it")
    world = episode_world(data, scene, episode, episodes)
    return SimConfig(people_see_robot=False, **world, **options)
