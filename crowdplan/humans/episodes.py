"""Replay episodes: where and when the chair crosses a recorded crowd, in a versioned file.

An :class:`Episode` fixes the chair's start, goal and the recording time ``t0`` the run
begins at; its ``kind`` says how the trip meets the crowd's main flow around ``t0``:
``"with"`` it, ``"against"`` it or ``"across"`` it. :func:`make_episodes` draws them from
a :class:`~crowdplan.humans.replay.Recording` (seeded); an :class:`EpisodeSet` saves and
loads them as JSON (``format`` ``crowdplan-replay-episodes``, ``version`` 1) together with
the recording's file name and SHA-256, the seconds per frame and the room the trips lie
in (:func:`~crowdplan.humans.replay.room_around`'s margin and resolution), so that anyone
with the same file reruns the same episodes.

The flow is the mean walking direction of the people in the scene over the ten seconds
from ``t0`` (each walker's unit velocity, walkers slower than 0.2 m/s left out); where
people walk both ways and the mean is short, the principal axis of their directions,
pointed the way most of them walk. The trip of ``length`` metres is centred on the
median position of those people, so the chair meets them; it is shortened (to no less
than ``min_length``) to fit the room, and a ``t0`` whose start lies within 1.5 m of a
person's centre is redrawn.

Examples
--------
>>> from crowdplan.humans.replay import Recording
>>> t = np.arange(0, 1000, 10)  # two people walking along +x at 0.25 m/s, 8 m apart
>>> rec = Recording.from_arrays(np.r_[t, t], np.r_[[1] * 100, [2] * 100],
...     np.r_[np.c_[t * 0.01, 0 * t], np.c_[t * 0.01, 0 * t + 8]], 0.04)
>>> eps = make_episodes(rec, 3, seed=0, length=5.0, min_length=4.0, min_people=2, horizon=4.0)
>>> [e.kind for e in eps.episodes], all(4.0 <= e.length <= 5.0 for e in eps.episodes)
(['with', 'against', 'across'], True)
>>> [round(e.goal[0] - e.start[0], 1) for e in eps.episodes]  # along +x, along -x, along y
[4.2, -5.0, 0.0]
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import CrowdplanError, InvalidArgument
from crowdplan.humans.replay import Recording

__all__ = [
    "EPISODE_FORMAT",
    "EPISODE_KINDS",
    "Episode",
    "EpisodeFileError",
    "EpisodeSet",
    "file_sha256",
    "make_episodes",
]

EPISODE_FORMAT = "crowdplan-replay-episodes"
_VERSION = 1
EPISODE_KINDS = ("with", "against", "across")
_FLOW_WINDOW = 10.0  # s over which the flow around t0 is measured
_MIN_WALK = 0.2  # m/s: slower people do not count towards the flow
_START_CLEAR = 1.5  # m from the start to every person's centre at t0
_WALL_GAP = 1.0  # m kept between a trip's ends and the room's walls


class EpisodeFileError(CrowdplanError, ValueError):
    """An episode file is malformed or does not match its recording (exit code 18)."""

    exit_code = 18


@dataclass(frozen=True)
class Episode:
    """One trip through a recording: start ``(x, y, yaw)``, goal ``(x, y)``, from ``t0`` s."""

    index: int
    kind: str
    t0: float
    start: tuple[float, float, float]
    goal: tuple[float, float]

    @property
    def length(self) -> float:
        """Straight-line length of the trip, m."""
        return math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1])


@dataclass(frozen=True)
class EpisodeSet:
    """Episodes of one recording, with what is needed to rebuild their world."""

    recording: str
    sha256: str
    seconds_per_frame: float
    margin: float
    resolution: float
    episodes: tuple[Episode, ...]
    seed: int = 0

    def __len__(self) -> int:
        return len(self.episodes)

    def episode(self, index: int) -> Episode:
        """Episode ``index``; :class:`InvalidArgument` naming the valid range otherwise."""
        if (
            isinstance(index, bool)
            or not isinstance(index, int)
            or not (0 <= index < len(self.episodes))
        ):
            raise InvalidArgument(
                f"episode {index!r} is not in {self.recording}'s episodes (0 .. "
                f"{len(self.episodes) - 1})"
            )
        return self.episodes[index]

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the episode file."""
        return {
            "format": EPISODE_FORMAT,
            "version": _VERSION,
            "recording": self.recording,
            "sha256": self.sha256,
            "seconds_per_frame": self.seconds_per_frame,
            "room": {"margin": self.margin, "resolution": self.resolution},
            "seed": self.seed,
            "episodes": [
                {
                    "index": e.index,
                    "kind": e.kind,
                    "t0": e.t0,
                    "start": list(e.start),
                    "goal": list(e.goal),
                }
                for e in self.episodes
            ],
        }

    def save(self, path: str | Path) -> Path:
        """Write the episode file (atomically)."""
        from crowdplan.fileio import atomic_write_text

        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> EpisodeSet:
        """Read an episode file; :class:`EpisodeFileError` names the file and the field."""
        path = Path(path)
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InvalidArgument(f"episode file not found: {path}") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise EpisodeFileError(f"{path}: not a JSON episode file ({exc})") from None
        return _parse(raw, path)

    def check_recording(self, path: str | Path) -> None:
        """Raise :class:`EpisodeFileError` unless ``path`` is the recording these were made on."""
        path = Path(path)
        if path.name != self.recording or file_sha256(path) != self.sha256:
            raise EpisodeFileError(
                f"these episodes were made on {self.recording} (sha256 {self.sha256[:12]}...); "
                f"{path} is not that file"
            )


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _parse(raw: Any, path: Path) -> EpisodeSet:
    def fail(field: str, why: str) -> EpisodeFileError:
        return EpisodeFileError(f"{path}: {field}: {why}")

    def number(value: Any, field: str, lo: float = -math.inf) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail(field, f"must be a number, got {value!r}")
        if not (math.isfinite(value) and value >= lo):
            raise fail(field, f"must be a finite number >= {lo:g}, got {value!r}")
        return float(value)

    def numbers(value: Any, field: str, n: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise fail(field, f"must be a list of {n} numbers, got {value!r}")
        return tuple(number(v, f"{field}[{i}]") for i, v in enumerate(value))

    if not isinstance(raw, dict):
        raise fail("(top level)", "must be a JSON object")
    if raw.get("format") != EPISODE_FORMAT:
        raise fail("format", f"must be {EPISODE_FORMAT!r}, got {raw.get('format')!r}")
    if raw.get("version") != _VERSION:
        got = raw.get("version")
        raise fail("version", f"this crowdplan reads version {_VERSION}, got {got!r}")
    for key in ("recording", "sha256"):
        if not isinstance(raw.get(key), str) or not raw[key]:
            raise fail(key, f"must be a non-empty string, got {raw.get(key)!r}")
    room = raw.get("room")
    if not isinstance(room, dict):
        raise fail("room", f"must be an object with margin and resolution, got {room!r}")
    episodes = raw.get("episodes")
    if not isinstance(episodes, list) or not episodes:
        raise fail("episodes", "must be a non-empty list")
    out = []
    for i, e in enumerate(episodes):
        where = f"episodes[{i}]"
        if not isinstance(e, dict):
            raise fail(where, "must be an object")
        if e.get("index") != i:
            raise fail(f"{where}.index", f"must be {i} (episodes in order), got {e.get('index')!r}")
        if e.get("kind") not in EPISODE_KINDS:
            raise fail(f"{where}.kind", f"must be one of {EPISODE_KINDS}, got {e.get('kind')!r}")
        start = numbers(e.get("start"), f"{where}.start", 3)
        goal = numbers(e.get("goal"), f"{where}.goal", 2)
        t0 = number(e.get("t0"), f"{where}.t0", 0.0)
        out.append(Episode(i, e["kind"], t0, start, goal))  # type: ignore[arg-type]
    return EpisodeSet(
        recording=raw["recording"],
        sha256=raw["sha256"],
        seconds_per_frame=number(raw.get("seconds_per_frame"), "seconds_per_frame", 1e-9),
        margin=number(room.get("margin"), "room.margin", 0.0),
        resolution=number(room.get("resolution"), "room.resolution", 1e-9),
        episodes=tuple(out),
        seed=int(number(raw.get("seed", 0), "seed", 0.0)),
    )


def make_episodes(
    recording: Recording,
    n: int,
    seed: int = 0,
    *,
    length: float = 10.0,
    min_length: float = 6.0,
    min_people: int = 3,
    horizon: float = 60.0,
    margin: float = 2.0,
    resolution: float = 0.1,
    sha256: str = "",
    tries: int = 500,
) -> EpisodeSet:
    """``n`` episodes cycling through :data:`EPISODE_KINDS` (module notes).

    ``t0`` is a frame time with at least ``min_people`` in the scene and ``horizon``
    seconds of recording after it. Raises :class:`InvalidArgument` when no such trip
    is found in ``tries`` draws.
    """
    if n < 1 or not (0 < min_length <= length):
        raise InvalidArgument(f"need n >= 1 and 0 < min_length <= length, got {n}, {min_length}")
    rng = np.random.default_rng(seed)
    pos = recording.positions
    count = (~np.isnan(pos[:, :, 0])).sum(axis=0)
    last = pos.shape[1] - 1 - math.ceil(horizon / recording.frame_dt)
    frames = np.flatnonzero(count[: max(last + 1, 0)] >= min_people)
    if frames.size == 0:
        raise InvalidArgument(
            f"recording {recording.name!r} has no frame with {min_people} people and "
            f"{horizon:g} s after it"
        )
    xmin, ymin, xmax, ymax = recording.extent()
    box = (xmin - margin + _WALL_GAP, ymin - margin + _WALL_GAP,
           xmax + margin - _WALL_GAP, ymax + margin - _WALL_GAP)  # fmt: skip
    episodes: list[Episode] = []
    for i in range(n):
        kind = EPISODE_KINDS[i % len(EPISODE_KINDS)]
        for _ in range(tries):
            k = int(rng.choice(frames))
            trip = _trip(recording, k, kind, rng, length, min_length, box)
            if trip is not None:
                start, goal = trip
                t0 = round(k * recording.frame_dt, 9)
                episodes.append(Episode(i, kind, t0, start, goal))
                break
        else:
            raise InvalidArgument(
                f"no {kind!r} trip of {min_length:g}-{length:g} m found in {recording.name!r} "
                f"in {tries} draws"
            )
    spf = recording.frame_dt / recording.frame_step
    return EpisodeSet(recording.name + ".txt", sha256, spf, margin, resolution,
                      tuple(episodes), seed)  # fmt: skip


def _trip(
    rec: Recording,
    k: int,
    kind: str,
    rng: np.random.Generator,
    length: float,
    min_length: float,
    box: tuple[float, float, float, float],
) -> tuple[tuple[float, float, float], tuple[float, float]] | None:
    """Start and goal of a ``kind`` trip at grid frame ``k``, or None if none fits."""
    w = max(1, round(_FLOW_WINDOW / rec.frame_dt))
    window = rec.positions[:, k : k + w + 1]
    vel = np.diff(window, axis=1) / rec.frame_dt
    v = vel.reshape(-1, 2)
    v = v[~np.isnan(v[:, 0])]
    speed = np.hypot(v[:, 0], v[:, 1])
    v = v[speed > _MIN_WALK] / speed[speed > _MIN_WALK, None]
    if len(v) < 2:
        return None
    flow = _flow(v)
    d = {"with": flow, "against": -flow}.get(kind)
    if d is None:
        d = np.array([-flow[1], flow[0]]) * (1.0 if rng.uniform() < 0.5 else -1.0)
    centre = np.nanmedian(window.reshape(-1, 2), axis=0)
    here = rec.positions[:, k]
    here = here[~np.isnan(here[:, 0])]
    for half in np.linspace(length, min_length, 5) / 2:
        start, goal = centre - half * d, centre + half * d
        inside = all(box[0] <= p[0] <= box[2] and box[1] <= p[1] <= box[3] for p in (start, goal))
        if not inside:
            continue
        if len(here) and np.hypot(*(here - start).T).min() < _START_CLEAR:
            return None
        yaw = math.atan2(d[1], d[0])
        s = (round(float(start[0]), 3), round(float(start[1]), 3), round(yaw, 6))
        return s, (round(float(goal[0]), 3), round(float(goal[1]), 3))
    return None


def _flow(units: NDArray[np.float64]) -> NDArray[np.float64]:
    """The main walking direction (unit vector) of unit velocity samples (M, 2)."""
    mean = units.mean(axis=0)
    if np.hypot(*mean) >= 0.3:
        return mean / np.hypot(*mean)
    _, vecs = np.linalg.eigh(units.T @ units)
    axis = vecs[:, -1]
    return axis if (units @ axis > 0).sum() >= (units @ axis < 0).sum() else -axis
