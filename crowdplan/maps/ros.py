"""ROS ``map_server`` maps (YAML + PGM/PNG/BMP) read and written with Nav2's exact pixel rule.

A ROS map is a YAML file that names an image and says how to read its pixels::

    image: office.pgm          # relative to the YAML's directory
    resolution: 0.05           # metres per cell
    origin: [-10.0, -5.0, 0.0] # (x, y, yaw) of the lower-left corner of the image
    negate: 0
    occupied_thresh: 0.65
    free_thresh: 0.196
    mode: trinary              # optional: trinary (default), scale or raw

:func:`load_ros_map` returns an :class:`~crowdplan.maps.grid.OccupancyGrid`;
:func:`save_ros_map` writes a pair that Nav2 loads and that
:func:`load_ros_map` reloads to the identical grid.

The rule is Nav2's (``nav2_map_server`` ``map_io.cpp`` in
``ros-navigation/navigation2``, Jazzy and later): the grey value ``v`` (colour
by GraphicsMagick's Rec. 601 luma), ``p = v / 255`` in ``float32`` (``1 - p``
unless ``negate``); **trinary** ``p >= occupied_thresh`` -> 100, then
``p <= free_thresh`` -> 0 (free wins), else -1; **scale** also maps the band
in between to 1..99; **raw** takes the grey byte (101..255 -> -1); a pixel with
alpha < 255 is -1 in trinary and scale; image row 0 is grid row ``H - 1``.
Required YAML fields are Nav2's, checked more strictly (finite, in range); a
non-zero origin yaw or an origin off the cell grid is logged to
``crowdplan.maps``.  Saving picks trinary for grids of 0 / 100 / -1 and raw
otherwise, writes ``resolution`` and ``origin`` with ``repr`` and replaces both
files or neither; ``frame_id`` and ``lethal_threshold`` are not part of the
format.

Each step of the rule with its source, the YAML decisions, the saving modes and
the differences from ROS 1 ``map_server`` and Nav2 Humble:
``docs/design/maps.md``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import re
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image

from crowdplan.core import (
    InvalidArgument,
    InvalidMapField,
    InvalidMapImage,
    MalformedMap,
    MapNotFound,
    OutputError,
)
from crowdplan.maps.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

__all__ = [
    "MapMode",
    "RosMapMetadata",
    "load_ros_map",
    "pixels_to_occupancy",
    "read_map_yaml",
    "save_ros_map",
]

logger = logging.getLogger("crowdplan.maps")

MapMode = Literal["trinary", "scale", "raw"]
_MODES: tuple[str, ...] = ("trinary", "scale", "raw")
_NUMBER_RE = re.compile(r"[-+]?(\d[\d_]*\.?\d*|\.\d+)([eE][-+]?\d+)?")
# Nav2's static layer tolerance for "origin is a multiple of the resolution".
_ORIGIN_TOLERANCE_M = 1e-3
# Pixel values Nav2's trinary saver writes.
_SAVE_FREE, _SAVE_OCCUPIED, _SAVE_UNKNOWN = 254, 0, 205
_RAW_UNKNOWN = 255


@dataclass(frozen=True)
class RosMapMetadata:
    """The validated contents of a map YAML.

    Attributes
    ----------
    yaml_path : Path
        The YAML file, ``~`` expanded.
    image : Path
        The image, resolved against the YAML's directory, ``~`` expanded.
    resolution : float
        Metres per cell, finite and > 0.
    origin : tuple of float
        ``(x, y, yaw)`` of the lower-left corner of the image.
    occupied_thresh, free_thresh : float
        Thresholds on the occupancy probability, in [0, 1].
    negate : bool
        Whether white means occupied.
    mode : {"trinary", "scale", "raw"}
        How pixels map to cells.

    Examples
    --------
    >>> meta = RosMapMetadata(Path("m.yaml"), Path("m.pgm"), 0.05, (0.0, 0.0, 0.0),
    ...                       0.65, 0.196, False)
    >>> meta.mode
    'trinary'
    """

    yaml_path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    occupied_thresh: float
    free_thresh: float
    negate: bool
    mode: MapMode = "trinary"


# --------------------------------------------------------------------- YAML
def read_map_yaml(path: str | os.PathLike[str]) -> RosMapMetadata:
    """Read and validate a ROS map YAML file.

    Parameters
    ----------
    path : path-like
        The YAML file; ``~`` is expanded.

    Returns
    -------
    RosMapMetadata

    Raises
    ------
    MapNotFound
        The file does not exist or cannot be read.
    MalformedMap
        It is not valid YAML, not UTF-8, or not a mapping.
    InvalidMapField
        A field is missing, mistyped or out of range (the message names the
        file, the field and the value).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "m.yaml").write_text(
    ...     "image: m.pgm\\nresolution: 0.05\\norigin: [0, 0, 0]\\n"
    ...     "negate: 0\\noccupied_thresh: 0.65\\nfree_thresh: 0.196\\n")
    >>> meta = read_map_yaml(d / "m.yaml")
    >>> meta.image == d / "m.pgm", meta.mode
    (True, 'trinary')
    """
    yaml_path = Path(path).expanduser()
    doc = _parse_yaml(yaml_path)
    field = _FieldReader(yaml_path, doc)
    image = Path(field.string("image")).expanduser()
    if not image.is_absolute():
        image = yaml_path.parent / image
    resolution = field.number("resolution")
    if resolution <= 0 or not math.isfinite(resolution):
        field.fail("resolution", "must be a finite number > 0")
    meta = RosMapMetadata(
        yaml_path=yaml_path,
        image=image,
        resolution=resolution,
        origin=field.origin(),
        occupied_thresh=field.threshold("occupied_thresh"),
        free_thresh=field.threshold("free_thresh"),
        negate=field.negate(),
        mode=field.mode(),
    )
    if meta.free_thresh > meta.occupied_thresh:
        logger.warning(
            "%s: free_thresh %r > occupied_thresh %r; cells in between count as free (as in Nav2)",
            yaml_path,
            meta.free_thresh,
            meta.occupied_thresh,
        )
    return meta


def _parse_yaml(yaml_path: Path) -> dict[Any, Any]:
    try:
        raw = yaml_path.read_bytes()
    except FileNotFoundError:
        raise MapNotFound(f"map file {yaml_path} does not exist") from None
    except IsADirectoryError:
        raise MapNotFound(f"map file {yaml_path} is a directory, not a YAML file") from None
    except OSError as exc:
        raise MapNotFound(f"map file {yaml_path} cannot be read: {exc.strerror}") from None
    try:
        doc = yaml.safe_load(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise MalformedMap(f"{yaml_path}: not UTF-8 text (byte {exc.start})") from None
    except yaml.YAMLError as exc:
        raise MalformedMap(f"{yaml_path}: invalid YAML: {_yaml_problem(exc)}") from None
    if not isinstance(doc, dict):
        kind = "empty" if doc is None else f"a {type(doc).__name__}"
        raise MalformedMap(f"{yaml_path}: a map YAML must be a mapping of fields, got {kind}")
    return doc


def _yaml_problem(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is None:
        return problem
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"


@dataclass(frozen=True)
class _FieldReader:
    """Typed access to the fields of one YAML document, with messages naming the file."""

    path: Path
    doc: Mapping[Any, Any]

    def fail(self, key: str, problem: str) -> None:
        value = self.doc.get(key)
        raise InvalidMapField(f"{self.path}: field '{key}' {problem}, got {value!r}")

    def get(self, key: str) -> Any:
        if key not in self.doc:
            raise InvalidMapField(f"{self.path}: required field '{key}' is missing")
        return self.doc[key]

    def string(self, key: str) -> str:
        value = self.get(key)
        if not isinstance(value, str) or not value.strip():
            self.fail(key, "must be a non-empty string")
        return value

    def number(self, key: str) -> float:
        number = _as_number(self.get(key))
        if number is None:
            self.fail(key, "must be a number")
        return number  # type: ignore[return-value]

    def threshold(self, key: str) -> float:
        value = self.number(key)
        if not 0.0 <= value <= 1.0:  # also rejects NaN
            self.fail(key, "must be a number in [0, 1]")
        return value

    def origin(self) -> tuple[float, float, float]:
        value = self.get("origin")
        numbers = [_as_number(v) for v in value] if isinstance(value, list) else []
        if len(numbers) != 3 or any(n is None or not math.isfinite(n) for n in numbers):
            self.fail("origin", "must be a list of three finite numbers [x, y, yaw]")
        return (numbers[0], numbers[1], numbers[2])  # type: ignore[return-value]

    def negate(self) -> bool:
        value = self.get("negate")
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        self.fail("negate", "must be 0, 1, true or false")
        return False  # unreachable

    def mode(self) -> MapMode:
        if "mode" not in self.doc:
            return "trinary"
        value = self.doc["mode"]
        if not isinstance(value, str) or value.lower() not in _MODES:
            self.fail("mode", "must be one of 'trinary', 'scale', 'raw'")
        return value.lower()  # type: ignore[return-value]


def _as_number(value: Any) -> float | None:
    """A YAML scalar as a float, or None when it is not a number (booleans are not)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(value)
    # PyYAML (YAML 1.1) leaves "1e-3" a string; yaml-cpp, as Nav2 uses it, reads a number.
    if isinstance(value, str) and _NUMBER_RE.fullmatch(value.strip()):
        return float(value.replace("_", ""))
    return None


# -------------------------------------------------------------------- pixels
def pixels_to_occupancy(
    gray: NDArray[np.uint8],
    alpha: NDArray[np.uint8] | None,
    meta: RosMapMetadata,
) -> NDArray[np.int8]:
    """Apply Nav2's pixel rule to a grey image.

    Parameters
    ----------
    gray : ndarray of uint8, shape (H, W)
        Grey values, image row 0 (top) first.
    alpha : ndarray of uint8, shape (H, W), or None
        Alpha channel (255 = opaque), or None for an image without alpha.
    meta : RosMapMetadata
        Thresholds, ``negate`` and ``mode``.

    Returns
    -------
    ndarray of int8, shape (H, W)
        Cells, grid row 0 (bottom of the image) first.

    Examples
    --------
    >>> meta = RosMapMetadata(Path("m.yaml"), Path("m.pgm"), 1.0, (0.0, 0.0, 0.0),
    ...                       0.65, 0.196, False)
    >>> pixels_to_occupancy(np.array([[0, 205], [254, 128]], np.uint8), None, meta)
    array([[  0,  -1],
           [100,  -1]], dtype=int8)
    """
    gray = _check_plane(gray, "gray")
    if alpha is not None:
        alpha = _check_plane(alpha, "alpha")
        if alpha.shape != gray.shape:
            raise InvalidArgument(f"alpha shape {alpha.shape} differs from gray {gray.shape}")
    if meta.mode == "raw":
        cells = np.where(gray <= OCCUPIED, gray, UNKNOWN).astype(np.int8)
    else:
        cells = _thresholded(gray, meta)
        if alpha is not None:
            cells[alpha < 255] = UNKNOWN
    return np.ascontiguousarray(cells[::-1])


def _check_plane(plane: NDArray[Any], name: str) -> NDArray[np.uint8]:
    plane = np.asarray(plane)
    if plane.dtype != np.uint8 or plane.ndim != 2:
        raise InvalidArgument(
            f"{name} must be a 2-D uint8 array, got {plane.dtype} of shape {plane.shape}"
        )
    return plane


def _thresholded(gray: NDArray[np.uint8], meta: RosMapMetadata) -> NDArray[np.int8]:
    # Nav2 works in float32 (Eigen cast<float>() / 255.0f); the double thresholds
    # are converted to float for the comparisons.
    p = gray.astype(np.float32) / np.float32(255.0)
    if not meta.negate:
        p = np.float32(1.0) - p
    occupied_t = np.float32(meta.occupied_thresh)
    free_t = np.float32(meta.free_thresh)
    cells = np.full(gray.shape, UNKNOWN, dtype=np.int8)
    cells[p >= occupied_t] = OCCUPIED
    cells[p <= free_t] = FREE  # second, so free wins where thresholds overlap
    if meta.mode == "scale":
        between = (p > free_t) & (p < occupied_t)
        span = np.float32(meta.occupied_thresh - meta.free_thresh)  # difference in double
        scaled = ((p[between] - free_t) / span) * np.float32(100.0)
        cells[between] = _round_half_away(scaled).astype(np.int8)
    return cells


def _round_half_away(x: NDArray[np.float32]) -> NDArray[np.float32]:
    """std::round in float32: floor(x + 0.5) would misround 0.49999997."""
    whole = np.trunc(x)
    return whole + np.sign(x) * (np.abs(x - whole) >= np.float32(0.5))


# --------------------------------------------------------------------- images
def load_ros_map(yaml_path: str | os.PathLike[str]) -> OccupancyGrid:
    """Load a ROS map (YAML + image) into an occupancy grid, as Nav2 reads it.

    Parameters
    ----------
    yaml_path : path-like
        The map YAML.

    Returns
    -------
    OccupancyGrid
        Named after the YAML path.

    Raises
    ------
    MapNotFound, MalformedMap, InvalidMapField
        See :func:`read_map_yaml`.
    InvalidMapImage
        The image is missing or is not a readable image.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> grid = OccupancyGrid(np.array([[0, 100], [-1, 0]], np.int8), resolution=0.1)
    >>> load_ros_map(save_ros_map(grid, d / "tiny.yaml")) == grid
    True
    """
    meta = read_map_yaml(yaml_path)
    gray, alpha = _read_image(meta)
    data = pixels_to_occupancy(gray, alpha, meta)
    _log_origin_notes(meta)
    return OccupancyGrid(data, meta.resolution, meta.origin, name=str(meta.yaml_path))


def _read_image(meta: RosMapMetadata) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    path = meta.image
    where = f"{meta.yaml_path}: image {path}"
    if not path.exists():
        raise InvalidMapImage(f"{where} does not exist")
    if not path.is_file():
        raise InvalidMapImage(f"{where} is not a file")
    try:
        if _png_bit_depth(path) == 16:
            return _read_16bit_png(path)
        with Image.open(path) as im:
            im.load()
            return _gray_and_alpha(im)
    except (OSError, SyntaxError, ValueError, Image.DecompressionBombError) as exc:
        raise InvalidMapImage(f"{where} is not a readable image: {exc}") from None


def _png_bit_depth(path: Path) -> int | None:
    """Bit depth from a PNG's IHDR chunk, or None for other files."""
    with path.open("rb") as f:
        head = f.read(26)
    if len(head) == 26 and head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
        return head[24]
    return None


def _gray_and_alpha(im: Image.Image) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    mode = im.mode
    if mode in ("L", "1"):
        return np.asarray(im.convert("L")), None
    if mode == "LA":
        la = np.asarray(im)
        return np.ascontiguousarray(la[..., 0]), np.ascontiguousarray(la[..., 1])
    if mode.startswith("I"):  # 16-bit grey (I;16, I;16B, I) keeps full precision
        values = np.clip(np.asarray(im).astype(np.int64), 0, 65535)
        return (values // 257).astype(np.uint8), None
    if mode == "F":
        raise ValueError("floating-point images are not map images")
    has_alpha = "A" in mode or "a" in mode or "transparency" in im.info
    rgba = np.asarray(im.convert("RGBA" if has_alpha else "RGB"))
    gray = _gm_gray(rgba[..., :3].astype(np.uint32) * 257)
    alpha = np.ascontiguousarray(rgba[..., 3]) if has_alpha else None
    return gray, alpha


def _read_16bit_png(path: Path) -> tuple[NDArray[np.uint8], NDArray[np.uint8] | None]:
    # Pillow keeps only the high byte of 16-bit colour; GraphicsMagick (Q16) keeps all 16.
    pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if pixels is None or pixels.dtype != np.uint16:
        raise ValueError("OpenCV could not decode the 16-bit PNG")
    if pixels.ndim == 2:
        return (pixels // 257).astype(np.uint8), None
    rgb = pixels[..., 2::-1].astype(np.uint32)  # OpenCV orders BGR(A)
    alpha = (pixels[..., 3] // 257).astype(np.uint8) if pixels.shape[2] == 4 else None
    return _gm_gray(rgb), alpha


def _gm_gray(rgb16: NDArray[np.uint32]) -> NDArray[np.uint8]:
    """GraphicsMagick Q16 GrayscaleType then 8-bit export, for 16-bit quanta (H, W, 3)."""
    r, g, b = (rgb16[..., k].astype(np.float32) for k in range(3))
    luma = (np.float32(0.299) * r + np.float32(0.587) * g) + np.float32(0.114) * b
    luma64 = luma.astype(np.float64)  # GM adds 0.5 in double, clamps to [0, MaxMap]
    g16 = np.floor(np.where(luma64 > 65535.0, 65535.0, np.maximum(luma64, 0.0) + 0.5))
    return (g16.astype(np.uint32) // 257).astype(np.uint8)


def _log_origin_notes(meta: RosMapMetadata) -> None:
    x, y, yaw = meta.origin
    if yaw != 0.0:
        logger.warning(
            "%s: origin yaw %r rad is honoured by crowdplan, but Nav2's costmaps ignore it",
            meta.yaml_path,
            yaw,
        )
    off = max(abs(math.remainder(v, meta.resolution)) for v in (x, y))
    if off > _ORIGIN_TOLERANCE_M:
        logger.warning(
            "%s: origin (%r, %r) is not a multiple of the resolution %r "
            "(Nav2's static layer warns about this too)",
            meta.yaml_path,
            x,
            y,
            meta.resolution,
        )


# --------------------------------------------------------------------- saving
def save_ros_map(
    grid: OccupancyGrid,
    yaml_path: str | os.PathLike[str],
    *,
    image_format: Literal["pgm", "png"] = "pgm",
    mode: MapMode | None = None,
) -> Path:
    """Write a grid as a ROS map: the YAML and an image beside it with the same stem.

    Parameters
    ----------
    grid : OccupancyGrid
        Cells must be -1 or 0..100.
    yaml_path : path-like
        Where the YAML goes; the image is ``<stem>.pgm`` or ``<stem>.png`` beside it.
    image_format : {"pgm", "png"}
        Image format.
    mode : {"trinary", "scale", "raw"} or None
        None picks trinary for grids of 0/100/-1 only, else raw (exact).

    Returns
    -------
    Path
        The YAML path, so that ``load_ros_map(save_ros_map(grid, p)) == grid``.

    Raises
    ------
    InvalidArgument
        Unknown format or mode, or a grid the mode cannot reproduce exactly.
    OutputError
        A file cannot be written (nothing is left half-written).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> grid = OccupancyGrid(np.array([[0, 37], [-1, 100]], np.int8), resolution=0.05)
    >>> path = save_ros_map(grid, d / "office.yaml")
    >>> "mode: raw" in path.read_text(), load_ros_map(path) == grid
    (True, True)
    """
    fmt = str(image_format).lower()
    if fmt not in ("pgm", "png"):
        raise InvalidArgument(f"image_format must be 'pgm' or 'png', got {image_format!r}")
    mode = _choose_mode(grid, mode)
    yaml_path = Path(yaml_path).expanduser()
    image_path = yaml_path.with_name(f"{yaml_path.stem}.{fmt}")
    if image_path == yaml_path:
        raise InvalidArgument(f"the YAML path {yaml_path} would be overwritten by the image")
    image = _encode_image(grid.data[::-1], mode, fmt)
    text = _yaml_text(grid, image_path.name, mode)
    _write_pair(image, fmt, image_path, text, yaml_path)
    return yaml_path


def _choose_mode(grid: OccupancyGrid, mode: str | None) -> MapMode:
    data = grid.data
    bad = data[(data < UNKNOWN) | (data > OCCUPIED)]
    if bad.size:
        raise InvalidArgument(
            f"grid {grid.name or '(unnamed)'} holds value {int(bad[0])}; "
            "a ROS map can only store -1 and 0..100"
        )
    trinary_only = bool(np.isin(data, (FREE, OCCUPIED, UNKNOWN)).all())
    if mode is None:
        return "trinary" if trinary_only else "raw"
    if mode not in _MODES:
        raise InvalidArgument(f"mode must be 'trinary', 'scale' or 'raw', got {mode!r}")
    if mode == "trinary" and not trinary_only:
        raise InvalidArgument(
            f"grid {grid.name or '(unnamed)'} holds values between 0 and 100, which trinary "
            "mode would lose; save it in 'raw' or 'scale' mode"
        )
    return mode  # type: ignore[return-value]


def _encode_image(cells: NDArray[np.int8], mode: MapMode, fmt: str) -> Image.Image:
    """Pixels for cells given top row first."""
    unknown = cells == UNKNOWN
    if mode == "trinary":
        gray = np.full(cells.shape, _SAVE_UNKNOWN, np.uint8)
        gray[cells == FREE] = _SAVE_FREE
        gray[cells == OCCUPIED] = _SAVE_OCCUPIED
        return Image.fromarray(gray)
    if mode == "raw":
        return Image.fromarray(np.where(unknown, _RAW_UNKNOWN, cells).astype(np.uint8))
    # scale, with free_thresh 0 and occupied_thresh 1: p = c / 100 up to half a grey level.
    values = np.where(unknown, 0, cells).astype(np.int64)
    gray = np.floor((255 * (100 - values) + 50) / 100).astype(np.uint8)  # round half up
    if not unknown.any():
        return Image.fromarray(gray)
    if fmt == "pgm":
        raise InvalidArgument("scale mode needs alpha for unknown cells; use image_format='png'")
    alpha = np.where(unknown, 0, 255).astype(np.uint8)
    return Image.fromarray(np.dstack([gray, gray, gray, alpha]))  # RGBA, as Nav2 writes


def _yaml_text(grid: OccupancyGrid, image_name: str, mode: MapMode) -> str:
    thresholds = {"trinary": (0.65, 0.196), "scale": (1.0, 0.0), "raw": (0.65, 0.25)}[mode]
    x, y, yaw = grid.origin
    name = image_name if re.fullmatch(r"[\w.-]+", image_name) else json.dumps(image_name)
    return (
        f"image: {name}\n"
        f"mode: {mode}\n"
        f"resolution: {_yaml_float(grid.resolution)}\n"
        f"origin: [{_yaml_float(x)}, {_yaml_float(y)}, {_yaml_float(yaw)}]\n"
        "negate: 0\n"
        f"occupied_thresh: {_yaml_float(thresholds[0])}\n"
        f"free_thresh: {_yaml_float(thresholds[1])}\n"
    )


def _yaml_float(value: float) -> str:
    """repr, with a '.' added where YAML 1.1 (PyYAML) needs one: '1e-05' -> '1.0e-05'."""
    text = repr(float(value))
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


def _write_pair(image: Image.Image, fmt: str, image_path: Path, text: str, yaml_path: Path) -> None:
    directory = yaml_path.parent
    if not directory.is_dir():
        raise OutputError(f"cannot write {yaml_path}: directory {directory} does not exist")
    with contextlib.ExitStack() as cleanup:
        tmp_image = cleanup.enter_context(_temporary(directory, image_path.name))
        tmp_yaml = cleanup.enter_context(_temporary(directory, yaml_path.name))
        try:
            image.save(tmp_image, format="PPM" if fmt == "pgm" else "PNG")
            tmp_yaml.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"cannot write map {yaml_path}: {exc}") from None
        _replace_both(tmp_image, image_path, tmp_yaml, yaml_path)


@contextlib.contextmanager
def _temporary(directory: Path, name: str) -> Iterator[Path]:
    """A temporary file in ``directory`` removed on exit unless it was renamed away."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise OutputError(f"cannot write {directory / name}: {exc.strerror}") from None
    os.close(fd)
    try:
        yield Path(tmp)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _replace_both(tmp_image: Path, image_path: Path, tmp_yaml: Path, yaml_path: Path) -> None:
    # Keep the old image (if any) so that a failing second rename can be undone.
    backup = _backup(image_path)
    try:
        for tmp in (tmp_image, tmp_yaml):  # mkstemp creates 0600; maps must be readable
            os.chmod(tmp, 0o644)
        os.replace(tmp_image, image_path)
        os.replace(tmp_yaml, yaml_path)
    except OSError as exc:
        _restore(backup, image_path)
        raise OutputError(f"cannot write map {yaml_path}: {exc}") from None
    finally:
        if backup is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(backup)


def _backup(path: Path) -> Path | None:
    if not path.exists():
        return None
    fd, backup = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".bak", dir=path.parent)
    os.close(fd)
    os.unlink(backup)
    try:
        os.link(path, backup)
    except OSError:  # file systems without hard links
        with path.open("rb") as src, open(backup, "wb") as dst:
            dst.write(src.read())
    return Path(backup)


def _restore(backup: Path | None, image_path: Path) -> None:
    with contextlib.suppress(OSError):
        if backup is None:
            os.unlink(image_path)
        else:
            os.replace(backup, image_path)
