"""ETH/UCY trajectory files and the Social-GAN evaluation windows.

File format (the Social-GAN / Social-STGCNN / Trajectron++ copies): one row
per annotation, four whitespace-separated numbers ``frame_id ped_id x y``
(TABs in the published files; any whitespace is accepted), x and y in metres.
Frame and pedestrian ids must be whole numbers (written ``780`` or ``780.0``).
Blank lines are skipped. Anything else (a wrong column count, a word, a NaN or
infinite value, a fractional id, the same pedestrian twice in one frame)
raises :class:`DatasetFormatError` naming the file and the 1-based line.

Windows follow the standard Social-GAN loader (``sgan/data/trajectories.py``):
per file, over the sorted list of *distinct frame ids present*, every run of
``obs_len + pred_len = 20`` consecutive frames (skip 1); a pedestrian counts
when present in all 20 of them; a window is kept when it has more than one
such pedestrian (``min_ped = 1``, ``>`` test). Positions are rounded to 4
decimals as that loader does. One step is taken as 0.4 s for every scene, as
every benchmark does; note that ``biwi_eth.txt`` was resampled so one of its
steps really spans about 0.67 s (``tests/data/pedestrians/SOURCES.md``), which makes ETH walkers
appear to move at about 2.4 m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import CrowdplanError, InvalidArgument

__all__ = [
    "DT",
    "OBS_LEN",
    "PRED_LEN",
    "SCENES",
    "DatasetFormatError",
    "TrajectoryFile",
    "Windows",
    "load_scene",
    "load_trajectories",
    "social_gan_windows",
]

#: Seconds per annotation step used by every ETH/UCY benchmark.
DT: float = 0.4
OBS_LEN: int = 8
PRED_LEN: int = 12
SCENES: tuple[str, ...] = ("eth", "hotel", "univ", "zara1", "zara2")
# sgan rounds each pedestrian's rows to this many decimals.
_SGAN_DECIMALS = 4


class DatasetFormatError(CrowdplanError, ValueError):
    """A trajectory file is not in the ETH/UCY text format (exit code 16)."""

    exit_code = 16


@dataclass(frozen=True, eq=False)
class TrajectoryFile:
    """The rows of one ETH/UCY file, in file order.

    Attributes
    ----------
    frames : ndarray of int64, shape (R,)
    ped_ids : ndarray of int64, shape (R,)
    positions : ndarray, shape (R, 2)
    path : Path
    """

    frames: NDArray[np.int64]
    ped_ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    path: Path

    def __len__(self) -> int:
        return int(self.frames.size)


@dataclass(frozen=True, eq=False)
class Windows:
    """Social-GAN windows, time-major like :class:`~crowdplan.humans.Prediction`.

    Attributes
    ----------
    observed : ndarray, shape (obs_len, M, 2)
        Observed positions of the ``M`` trajectories, oldest first.
    future : ndarray, shape (pred_len, M, 2)
        True future positions.
    window : ndarray of int64, shape (M,)
        Index of the window each trajectory belongs to (0 .. num_windows-1).
    ped_ids : ndarray of int64, shape (M,)
    start_frames : ndarray of int64, shape (M,)
        Frame id of each trajectory's first observed row.
    num_windows : int
    """

    observed: NDArray[np.float64]
    future: NDArray[np.float64]
    window: NDArray[np.int64]
    ped_ids: NDArray[np.int64]
    start_frames: NDArray[np.int64]
    num_windows: int

    @property
    def num_trajectories(self) -> int:
        return int(self.window.size)

    @staticmethod
    def concatenate(parts: list[Windows]) -> Windows:
        """Join windows of several files, renumbering the window indices."""
        offsets = np.cumsum([0] + [p.num_windows for p in parts])
        return Windows(
            observed=np.concatenate([p.observed for p in parts], axis=1),
            future=np.concatenate([p.future for p in parts], axis=1),
            window=np.concatenate([p.window + o for p, o in zip(parts, offsets, strict=False)]),
            ped_ids=np.concatenate([p.ped_ids for p in parts]),
            start_frames=np.concatenate([p.start_frames for p in parts]),
            num_windows=int(offsets[-1]),
        )


def _fail(path: Path, line_no: int, line: str, why: str) -> DatasetFormatError:
    return DatasetFormatError(f"{path}:{line_no}: {why}: {line.strip()[:80]!r}")


def _parse_line(path: Path, line_no: int, line: str) -> tuple[float, float, float, float]:
    fields = line.split()
    if len(fields) != 4:
        raise _fail(path, line_no, line, f"expected 4 columns (frame ped x y), got {len(fields)}")
    try:
        values = tuple(float(f) for f in fields)
    except ValueError:
        raise _fail(path, line_no, line, "not a number") from None
    if not all(math.isfinite(v) for v in values):
        raise _fail(path, line_no, line, "NaN or infinite value")
    if values[0] != round(values[0]) or values[1] != round(values[1]):
        raise _fail(path, line_no, line, "frame and pedestrian ids must be whole numbers")
    return values  # type: ignore[return-value]


def load_trajectories(path: str | Path) -> TrajectoryFile:
    """Read one ETH/UCY text file.

    Raises
    ------
    InvalidArgument
        If the file does not exist or cannot be read.
    DatasetFormatError
        On a malformed line (the message is ``file:line: reason: 'text'``), or
        a file with no rows.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = Path(d) / "tiny.txt"
    ...     _ = p.write_text("0\\t1\\t0.5\\t1.5\\n10\\t1\\tone\\t1.5\\n")
    ...     load_trajectories(p)
    Traceback (most recent call last):
    ...
    crowdplan.humans.datasets.DatasetFormatError: ...tiny.txt:2: not a number: '10\\t1\\tone\\t1.5'
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InvalidArgument(f"cannot read trajectory file {path}: {err}") from err
    rows = [
        _parse_line(path, n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()
    ]
    if not rows:
        raise DatasetFormatError(f"{path}: no trajectory rows")
    data = np.array(rows, dtype=float)
    frames, peds = data[:, 0].astype(np.int64), data[:, 1].astype(np.int64)
    _check_unique(path, text, frames, peds)
    return TrajectoryFile(frames, peds, data[:, 2:4].copy(), path)


def _check_unique(path: Path, text: str, frames: NDArray, peds: NDArray) -> None:
    """Raise on the first row that repeats a (frame, pedestrian) pair."""
    keys = np.stack([frames, peds], axis=1)
    _, first = np.unique(keys, axis=0, return_index=True)
    if first.size == frames.size:
        return
    row = int(np.setdiff1d(np.arange(frames.size), first).min())
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    line_no, line = lines[row]
    raise _fail(path, line_no, line, f"pedestrian {peds[row]} appears twice in frame {frames[row]}")


def social_gan_windows(
    data: TrajectoryFile, obs_len: int = OBS_LEN, pred_len: int = PRED_LEN
) -> Windows:
    """The Social-GAN windows of one file (see the module notes).

    Examples
    --------
    >>> rows = TrajectoryFile(np.repeat(np.arange(3) * 10, 2), np.tile([1, 2], 3),
    ...                       np.arange(12.0).reshape(6, 2), Path("toy"))
    >>> w = social_gan_windows(rows, obs_len=2, pred_len=1)
    >>> w.num_windows, w.num_trajectories, w.observed.shape
    (1, 2, (2, 2, 2))
    """
    seq_len = obs_len + pred_len
    if obs_len < 2 or pred_len < 1:
        raise InvalidArgument(f"need obs_len >= 2 and pred_len >= 1, got {obs_len}, {pred_len}")
    frame_list, frame_index = np.unique(data.frames, return_inverse=True)
    # Sort rows by pedestrian, then time; a pedestrian fully covers the window
    # starting at frame index s iff rows j .. j+seq_len-1 are that pedestrian
    # at frame indices s .. s+seq_len-1 (indices are distinct per pedestrian).
    order = np.lexsort((frame_index, data.ped_ids))
    ped, idx = data.ped_ids[order], frame_index[order]
    n_start = max(ped.size - seq_len + 1, 0)
    j = np.arange(n_start)
    full = (ped[j] == ped[j + seq_len - 1]) & (idx[j + seq_len - 1] - idx[j] == seq_len - 1)
    starts = j[full]
    window_start = idx[starts]
    # Keep windows with more than one fully present pedestrian.
    unique_starts, counts = np.unique(window_start, return_counts=True)
    kept = np.isin(window_start, unique_starts[counts > 1])
    starts, window_start = starts[kept], window_start[kept]
    by_window = np.lexsort((ped[starts], window_start))  # sgan's order: window, then ped id
    starts, window_start = starts[by_window], window_start[by_window]
    rows = order[starts[None, :] + np.arange(seq_len)[:, None]]  # (seq_len, M)
    positions = np.round(data.positions[rows], _SGAN_DECIMALS)
    _, window = np.unique(window_start, return_inverse=True)
    return Windows(
        observed=positions[:obs_len],
        future=positions[obs_len:],
        window=window.astype(np.int64),
        ped_ids=ped[starts],
        start_frames=frame_list[window_start],
        num_windows=int(np.unique(window_start).size),
    )


def load_scene(
    root: str | Path,
    scene: str,
    split: str = "test",
    obs_len: int = OBS_LEN,
    pred_len: int = PRED_LEN,
) -> Windows:
    """Windows of every ``*.txt`` file in ``root/scene/split``, in name order.

    Raises
    ------
    InvalidArgument
        If the folder does not exist or has no ``.txt`` file.
    DatasetFormatError
        On a malformed file.
    """
    folder = Path(root) / scene / split
    files = sorted(folder.glob("*.txt"))
    if not files:
        raise InvalidArgument(f"no ETH/UCY .txt files in {folder}")
    parts = [social_gan_windows(load_trajectories(f), obs_len, pred_len) for f in files]
    return Windows.concatenate(parts)
