"""Recorded crowds replayed in closed loop: ETH/UCY tracks as people who ignore the robot.

A :class:`Recording` holds one ETH/UCY file (:func:`~crowdplan.humans.datasets.load_trajectories`)
as a roster of tracks on the file's frame grid, each row NaN where that person is not in
the scene. :meth:`Recording.positions_at` interpolates linearly between two consecutive
annotated frames of the same person and returns the recorded positions exactly at frame
times; a person is absent before their first frame, after their last and across a gap in
their own track (never interpolated over). A :class:`ReplayCrowd` steps through a
recording from a start time, as the closed loop's crowd (:class:`crowdplan.sim.world.CrowdWorld`):
its people do not see the robot (what SocNavBench does with recorded crowds).

Time. Every file of the Social-GAN layout numbers its frames in steps of 10, and every
benchmark takes a step as 0.4 s. That is the truth for HOTEL and the UCY files (25 fps
video, every tenth frame annotated) but not for ETH: ``biwi_eth.txt`` was resampled from
an annotation at 2.5 fps whose frame numbers step by 6, so ten of its frame numbers span
0.667 s (at 0.4 s its walkers would move at 2.4 m/s). A replay runs in real time, so it uses
each file's true step (:data:`SECONDS_PER_FRAME`), unless the caller gives another.

Examples
--------
>>> import numpy as np
>>> rec = Recording.from_arrays([0, 10, 20, 10], [1, 1, 1, 2],
...                             [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [5.0, 5.0]],
...                             seconds_per_frame=0.04)
>>> rec.frame_dt, rec.duration
(0.4, 0.8)
>>> rec.positions_at(0.2).tolist()   # halfway between frames 0 and 10; person 2 not yet in
[[0.5, 0.0], [nan, nan]]
>>> rec.positions_at(0.4).tolist()   # a frame time: the recorded rows
[[1.0, 0.0], [5.0, 5.0]]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.humans.datasets import load_trajectories
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OCCUPIED, OccupancyGrid

__all__ = [
    "PERSON_RADIUS",
    "SECONDS_PER_FRAME",
    "Recording",
    "Replay",
    "ReplayCrowd",
    "room_around",
]

#: Seconds per frame *number* of each ETH/UCY file (by file stem); others: 0.04 (25 fps).
SECONDS_PER_FRAME: dict[str, float] = {"biwi_eth": 0.4 / 6.0}
_DEFAULT_SECONDS_PER_FRAME = 0.04
#: Disc radius of a replayed person, m (CrowdNav's human radius).
PERSON_RADIUS = 0.3
_EXACT = 1e-9  # frames within this fraction of a step of a frame time are that frame


@dataclass(frozen=True, eq=False)
class Recording:
    """Tracks of one recorded scene on its frame grid (see the module notes).

    Attributes
    ----------
    ped_ids : ndarray of int64, shape (N,)
        The file's pedestrian ids, one roster row each.
    positions : ndarray, shape (N, F, 2)
        Position of each person at each frame of the grid, NaN where absent.
    frame_dt : float
        Seconds between two consecutive frames of the grid.
    first_frame, frame_step : int
        Frame number of grid frame 0 and between grid frames.
    name : str
    """

    ped_ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    frame_dt: float
    first_frame: int
    frame_step: int
    name: str = ""

    @classmethod
    def from_file(cls, path: str | Path, seconds_per_frame: float | None = None) -> Recording:
        """Read an ETH/UCY file; ``seconds_per_frame`` defaults to :data:`SECONDS_PER_FRAME`."""
        path = Path(path)
        tf = load_trajectories(path)
        spf = seconds_per_frame
        if spf is None:
            spf = SECONDS_PER_FRAME.get(path.stem, _DEFAULT_SECONDS_PER_FRAME)
        return cls.from_arrays(tf.frames, tf.ped_ids, tf.positions, spf, name=path.stem)

    @classmethod
    def from_arrays(
        cls,
        frames: ArrayLike,
        ped_ids: ArrayLike,
        positions: ArrayLike,
        seconds_per_frame: float,
        name: str = "",
    ) -> Recording:
        """Rows ``(frame, ped_id, x, y)`` as arrays; frame numbers must share one step."""
        fr = np.asarray(frames, dtype=np.int64).reshape(-1)
        ids = np.asarray(ped_ids, dtype=np.int64).reshape(-1)
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if not (len(fr) == len(ids) == len(pos)) or len(fr) == 0:
            raise InvalidArgument(
                f"a recording needs matching non-empty frames, ids and positions, got "
                f"{len(fr)}, {len(ids)}, {len(pos)} rows"
            )
        if not (math.isfinite(seconds_per_frame) and seconds_per_frame > 0):
            raise InvalidArgument(f"seconds_per_frame must be > 0, got {seconds_per_frame!r}")
        distinct = np.unique(fr)
        step = int(np.gcd.reduce(np.diff(distinct))) if len(distinct) > 1 else 1
        roster, row = np.unique(ids, return_inverse=True)
        col = (fr - distinct[0]) // step
        grid = np.full((len(roster), int(col.max()) + 1, 2), np.nan)
        grid[row, col] = pos
        grid.setflags(write=False)
        return cls(roster, grid, step * float(seconds_per_frame), int(distinct[0]), step, name)

    @property
    def n(self) -> int:
        """Number of people in the roster."""
        return int(self.ped_ids.size)

    @property
    def duration(self) -> float:
        """Time from the first frame to the last, s."""
        return (self.positions.shape[1] - 1) * self.frame_dt

    def present(self, t: float) -> NDArray[np.bool_]:
        """Who is in the scene at time ``t`` (N,)."""
        return ~np.isnan(self.positions_at(t)[:, 0])

    def positions_at(self, t: float) -> NDArray[np.float64]:
        """Positions (N, 2) at time ``t`` from the first frame, NaN for the absent."""
        i0, w = self._frame(t)
        if i0 is None:
            return np.full((self.n, 2), np.nan)
        a = self.positions[:, i0]
        if w == 0.0:
            return a.copy()
        b = self.positions[:, i0 + 1]
        return a + w * (b - a)

    def velocities_at(self, t: float) -> NDArray[np.float64]:
        """Velocities (N, 2) at ``t``: the segment's through ``t`` (at a frame, the next one's,
        else the previous one's, else 0), NaN for the absent."""
        i0, w = self._frame(t)
        out = np.full((self.n, 2), np.nan)
        if i0 is None:
            return out
        here = self.positions[:, i0]
        if w > 0.0:
            return (self.positions[:, i0 + 1] - here) / self.frame_dt
        last = self.positions.shape[1] - 1
        nxt = self.positions[:, i0 + 1] if i0 < last else out
        prv = self.positions[:, i0 - 1] if i0 > 0 else out
        fwd, back = (nxt - here) / self.frame_dt, (here - prv) / self.frame_dt
        out = np.where(np.isnan(fwd), back, fwd)
        alone = ~np.isnan(here[:, 0]) & np.isnan(out[:, 0])
        out[alone] = 0.0
        return out

    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of every recorded position, m."""
        xy = self.positions.reshape(-1, 2)
        return (*np.nanmin(xy, axis=0).tolist(), *np.nanmax(xy, axis=0).tolist())

    def _frame(self, t: float) -> tuple[int | None, float]:
        f = float(t) / self.frame_dt
        last = self.positions.shape[1] - 1
        k = round(f)
        if abs(f - k) <= _EXACT:
            return (k, 0.0) if 0 <= k <= last else (None, 0.0)
        i0 = math.floor(f)
        if i0 < 0 or i0 >= last:
            return None, 0.0
        return i0, f - i0


@dataclass(frozen=True, eq=False)
class Replay:
    """What a closed-loop run replays: ``recording`` from ``t0`` s, people of ``radius`` m."""

    recording: Recording
    t0: float = 0.0
    radius: float = PERSON_RADIUS

    def __post_init__(self) -> None:
        if not isinstance(self.recording, Recording):
            raise InvalidArgument(
                f"Replay.recording must be a Recording, got {type(self.recording).__name__}"
            )
        self.crowd()  # checks t0 and radius

    def crowd(self, duration: float | None = None) -> ReplayCrowd:
        """A new :class:`ReplayCrowd` at ``t0``."""
        return ReplayCrowd(self.recording, self.t0, duration, self.radius)


class ReplayCrowd:
    """A recording played from ``t0`` as the closed loop's crowd; people ignore the robot.

    The roster is everyone present at some frame in ``[t0, t0 + duration]`` (the whole
    recording from ``t0`` without a duration); :attr:`positions` (N, 2) has NaN rows for
    those not in the scene at the moment, :attr:`people` holds only the present ones.

    Examples
    --------
    >>> rec = Recording.from_arrays([0, 10, 10], [1, 1, 2], [[0, 0], [1, 0], [3, 3]], 0.04)
    >>> crowd = ReplayCrowd(rec, t0=0.0)
    >>> len(crowd.people), crowd.n
    (1, 2)
    >>> before, after = crowd.step(0.4)
    >>> after.tolist(), crowd.people.ids.tolist()
    ([[1.0, 0.0], [3.0, 3.0]], [1, 2])
    """

    def __init__(
        self,
        recording: Recording,
        t0: float = 0.0,
        duration: float | None = None,
        radius: float = PERSON_RADIUS,
    ) -> None:
        if not (math.isfinite(t0) and 0.0 <= t0 <= recording.duration):
            raise InvalidArgument(
                f"replay start t0 = {t0!r} s is outside recording {recording.name!r} "
                f"(0 .. {recording.duration:g} s)"
            )
        if not (math.isfinite(radius) and radius > 0):
            raise InvalidArgument(f"replayed people's radius must be > 0, got {radius!r}")
        lo = math.floor(t0 / recording.frame_dt + _EXACT)
        hi = recording.positions.shape[1] - 1
        if duration is not None:
            hi = min(hi, math.ceil((t0 + duration) / recording.frame_dt - _EXACT))
        seen = ~np.isnan(recording.positions[:, lo : hi + 1, 0]).all(axis=1)
        self.recording = recording
        self.t0 = float(t0)
        self.rows = np.flatnonzero(seen)
        self.radii = np.full(self.rows.size, float(radius))
        self.time = 0.0
        self.positions = self._positions()

    @property
    def n(self) -> int:
        """Roster size (present or not)."""
        return int(self.rows.size)

    @property
    def people(self) -> Pedestrians:
        """The people in the scene now, with the recording's ids."""
        here = ~np.isnan(self.positions[:, 0])
        vel = self.recording.velocities_at(self.t0 + self.time)[self.rows][here]
        return Pedestrians(
            self.recording.ped_ids[self.rows][here],
            self.positions[here],
            vel,
            self.radii[here],
        )

    def step(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Advance by ``dt`` s; the roster's positions before and after (N, 2), NaN absent."""
        before = self.positions
        self.time = round(self.time + float(dt), 9)
        self.positions = self._positions()
        return before, self.positions

    def _positions(self) -> NDArray[np.float64]:
        return self.recording.positions_at(self.t0 + self.time)[self.rows]


def room_around(
    recording: Recording, margin: float = 2.0, resolution: float = 0.1
) -> OccupancyGrid:
    """An empty room around every recorded position, ``margin`` m beyond it, walled by one
    cell of obstacle on each side (the map a replay plays on when none is given).

    Examples
    --------
    >>> rec = Recording.from_arrays([0, 10], [1, 1], [[0.0, 0.0], [4.0, 2.0]], 0.04)
    >>> room = room_around(rec, margin=1.0, resolution=0.5)
    >>> [float(b) for b in room.bounds()], int(room.data[0, 0]), int(room.data[3, 3])
    ([-1.5, -1.5, 5.5, 3.5], 100, 0)
    """
    if not (math.isfinite(margin) and margin >= 0 and math.isfinite(resolution) and resolution > 0):
        raise InvalidArgument(f"margin must be >= 0 and resolution > 0, got {margin}, {resolution}")
    xmin, ymin, xmax, ymax = recording.extent()
    x0, y0 = xmin - margin - resolution, ymin - margin - resolution
    w = math.ceil((xmax + margin - x0) / resolution) + 1
    h = math.ceil((ymax + margin - y0) / resolution) + 1
    data = np.zeros((h, w), np.int8)
    data[[0, -1], :] = OCCUPIED
    data[:, [0, -1]] = OCCUPIED
    return OccupancyGrid(data, resolution, (x0, y0, 0.0), name=f"room around {recording.name}")
