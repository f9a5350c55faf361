"""A spatial index for RRTX's nodes: a uniform bucket hash with insertion and deletion.

The tree asks for balls around a state (its neighbours within the shrinking radius) while
nodes come and go (samples added, past states pruned). :class:`GridIndex` buckets the key
coordinates on cells as wide as the largest query radius (the saturation distance
``delta``), so a ball reads at most ``3^dim`` buckets, insertion and deletion are O(1)
and nothing is ever rebuilt. A query box wider than the occupied buckets (people's reach
boxes, obstacle boxes open in time) is answered by one compiled pass over the stored keys
instead of a Python walk over buckets. Why not a k-d tree: ``scipy.spatial.cKDTree`` is
static; rebuilding it per insertion is O(n log n), and a rebuilt tree plus a buffer
still needs a second structure for deletions.
"""

from __future__ import annotations

import itertools
import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument

__all__ = ["GridIndex", "points_in_boxes"]

# Up to this many points a query compares all stored keys in one compiled pass (a few
# microseconds for 4000 points in 3-D), faster than reading 27 buckets from Python;
# beyond it the buckets keep queries O(1) in the number of points.
_SCAN_BELOW = 4096


class GridIndex:
    """Uniform bucket hash of points (ids with key coordinates), with insertion and deletion.

    Small queries read the ``3^dim`` or so buckets they overlap (dictionary
    look-ups on integer cell tuples); a query box spanning more cells than
    there are occupied buckets (the people's reach boxes, obstacle boxes open
    in time), or any query while the index holds at most ``scan_below``
    points (default 4096), is answered by one compiled pass over the stored keys
    instead, which is exact and costs O(n) array work rather than Python loops.

    Parameters
    ----------
    cell : float
        Bucket side in key units (the largest ball radius asked for).
    dim : int
        Number of key coordinates.
    scan_below : int
        Up to this many points, every query compares all stored keys.

    Examples
    --------
    >>> import numpy as np
    >>> keys = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 3.0]])
    >>> index = GridIndex(cell=1.0, dim=2)
    >>> for i, k in enumerate(keys):
    ...     index.insert(i, k)
    >>> sorted(index.ball([0.1, 0.0], 0.6, keys).tolist())
    [0, 1]
    >>> index.remove(1, keys[1]); index.ball([0.1, 0.0], 0.6, keys).tolist()
    [0]
    """

    def __init__(self, cell: float, dim: int, scan_below: int = _SCAN_BELOW) -> None:
        if not cell > 0:
            raise InvalidArgument(f"index cell must be > 0, got {cell!r}")
        self.cell = float(cell)
        self.dim = int(dim)
        self.scan_below = int(scan_below)
        self._buckets: dict[tuple[int, ...], set[int]] = {}
        self._keys = np.full((64, self.dim), np.nan)  # row i: key of id i (NaN: absent)
        self._count = 0

    def _cell(self, key: ArrayLike) -> tuple[int, ...]:
        inv = 1.0 / self.cell
        return tuple(math.floor(float(c) * inv) for c in np.asarray(key, dtype=float))

    def insert(self, i: int, key: ArrayLike) -> None:
        """Add point ``i`` at ``key``."""
        i = int(i)
        k = np.asarray(key, dtype=float)
        if i >= len(self._keys):
            grown = np.full((max(2 * len(self._keys), i + 1), self.dim), np.nan)
            grown[: len(self._keys)] = self._keys
            self._keys = grown
        bucket = self._buckets.setdefault(self._cell(k), set())
        if i not in bucket:
            self._count += 1
        bucket.add(i)
        self._keys[i] = k

    def remove(self, i: int, key: ArrayLike) -> None:
        """Remove point ``i`` (which must have been inserted at ``key``)."""
        cell = self._cell(key)
        bucket = self._buckets[cell]
        if int(i) in bucket:
            self._count -= 1
        bucket.discard(int(i))
        if not bucket:
            del self._buckets[cell]
        self._keys[int(i)] = np.nan

    def box(self, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.int64]:
        """Ids in every bucket overlapping the box ``[lo, hi]`` (a superset of the points in
        it; exactly the points in it when the stored keys are scanned)."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        cells = self._cells(lo, hi)
        if cells is None:
            return _keys_in_box(self._keys, lo, hi)
        return self._walk(cells)

    def ball(
        self, centre: ArrayLike, radius: float, keys: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        """Ids within Euclidean ``radius`` of ``centre``; ``keys[i]`` is the key of id ``i``."""
        c = np.asarray(centre, dtype=float)
        # c - radius rounds: a point on the sphere (d2 == r^2 below) can fall just outside
        # the unpadded box. Padding only adds candidates; the distance test decides.
        pad = radius * 1e-9 + 1e-12 * (np.abs(c) + 1.0)
        lo, hi = c - radius - pad, c + radius + pad
        cells = self._cells(lo, hi)
        if cells is None:
            return _keys_in_ball(self._keys, keys, c, lo, hi, radius * radius)
        ids = self._walk(cells)
        if len(ids) == 0:
            return ids
        d2 = np.sum((keys[ids] - c) ** 2, axis=1)
        return ids[d2 <= radius * radius]

    def _cells(self, lo: NDArray, hi: NDArray) -> list[tuple[int, int]] | None:
        """The first and last bucket per axis that the box ``[lo, hi]`` overlaps, or None
        where one compiled pass over the stored keys is cheaper than a Python walk over
        buckets: a huge box, or few points."""
        inv = 1.0 / self.cell
        cells = [
            (math.floor(max(float(a), -1e300) * inv), math.floor(min(float(b), 1e300) * inv))
            for a, b in zip(lo, hi)
        ]
        span = math.prod(max(b - a + 1, 0) for a, b in cells)  # Python ints: no overflow
        if span and (span > len(self._buckets) or self._count <= self.scan_below):
            return None
        return cells

    def _walk(self, cells: list[tuple[int, int]]) -> NDArray[np.int64]:
        """Ids in the buckets of the ``cells`` ranges (the empty ones skipped)."""
        ids: list[int] = []
        get = self._buckets.get
        for cell in itertools.product(*(range(a, b + 1) for a, b in cells)):
            bucket = get(cell)
            if bucket:
                ids.extend(bucket)
        return np.fromiter(ids, dtype=np.int64, count=len(ids))

    def __len__(self) -> int:
        return self._count


@nb.njit(cache=True, nogil=True, inline="always")
def _inside(keys, i, lo, hi):
    for d in range(keys.shape[1]):
        c = keys[i, d]
        if not (c >= lo[d] and c <= hi[d]):  # NaN (absent) is never inside
            return False
    return True


@nb.njit(cache=True, nogil=True)
def _keys_in_box(stored, lo, hi):
    """Rows of ``stored`` inside the closed box ``[lo, hi]``, ascending."""
    out = np.empty(stored.shape[0], np.int64)
    n = 0
    for i in range(stored.shape[0]):
        if _inside(stored, i, lo, hi):
            out[n] = i
            n += 1
    return out[:n]


@nb.njit(cache=True, nogil=True)
def _keys_in_ball(stored, keys, c, lo, hi, r2):
    """Rows of ``stored`` inside the box ``[lo, hi]`` whose ``keys`` row is within squared
    distance ``r2`` of ``c`` (summed in numpy's order), ascending."""
    out = np.empty(stored.shape[0], np.int64)
    n = 0
    for i in range(stored.shape[0]):
        if _inside(stored, i, lo, hi):
            d2 = 0.0
            for d in range(keys.shape[1]):
                diff = keys[i, d] - c[d]
                d2 += diff * diff
            if d2 <= r2:
                out[n] = i
                n += 1
    return out[:n]


@nb.njit(cache=True, nogil=True)
def _in_boxes_kernel(keys, lo, hi, out):
    for i in range(keys.shape[0]):
        for b in range(lo.shape[0]):
            inside = True
            for d in range(keys.shape[1]):
                c = keys[i, d]
                if not (c >= lo[b, d] and c <= hi[b, d]):  # NaN (absent) is never inside
                    inside = False
                    break
            if inside:
                out[i] = True
                break


def points_in_boxes(keys: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point lies in at least one closed box ``[lo[b], hi[b]]`` (one compiled pass).

    Examples
    --------
    >>> keys = np.array([[0.0, 0.0], [2.0, 2.0], [np.nan, 0.0]])
    >>> points_in_boxes(keys, [[-1.0, -1.0]], [[1.0, 1.0]]).tolist()
    [True, False, False]
    """
    k = np.ascontiguousarray(keys, dtype=float)
    lo_a = np.ascontiguousarray(lo, dtype=float).reshape(-1, k.shape[1])
    hi_a = np.ascontiguousarray(hi, dtype=float).reshape(-1, k.shape[1])
    out = np.zeros(len(k), dtype=bool)
    if len(k) and len(lo_a):
        _in_boxes_kernel(k, lo_a, hi_a, out)
    return out
