"""ROS map_server maps: Nav2's pixel rule on golden images, the real maps, round trips, bad input.

Expected grids are written out by hand, bottom row first (as Nav2's
``test_constants.cpp`` does), from the rule in ``crowdplan.maps.ros``'s
docstring; comments give the occupancy ``p`` each pixel has.
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from crowdplan.core import (
    InvalidArgument,
    InvalidMapField,
    InvalidMapImage,
    MalformedMap,
    MapNotFound,
    OutputError,
)
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.ros import (
    RosMapMetadata,
    load_ros_map,
    pixels_to_occupancy,
    read_map_yaml,
    save_ros_map,
)

ROSMAPS = Path(__file__).resolve().parent / "data" / "rosmaps"

# SOURCES.md section 3: trinary result under Nav2 rules, percent of cells.
EXPECTED_PERCENT = {
    "willow-2010-02-18-0.10": (31.7, 0.2, 68.1),
    "stata_basement": (13.8, 0.8, 85.4),
    "building_31": (96.0, 3.9, 0.1),
    "avz5floor_open": (31.7, 2.4, 65.9),
    "depot": (96.8, 3.2, 0.0),
    "warehouse": (84.5, 1.8, 13.7),
    "turtlebot3_world": (5.4, 0.5, 94.1),
}


def write_map(
    directory: Path,
    picture: Image.Image | None,
    /,
    *,
    name: str = "golden",
    fmt: str = "PNG",
    ext: str = "png",
    **fields: object,
) -> Path:
    """Save ``picture`` and a YAML naming it; ``fields`` override the defaults (None drops)."""
    values: dict[str, object] = {
        "image": f"{name}.{ext}",
        "resolution": 0.05,
        "origin": "[0.0, 0.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    values.update(fields)
    if picture is not None:
        picture.save(directory / f"{name}.{ext}", format=fmt)
    lines = [f"{key}: {value}" for key, value in values.items() if value is not None]
    path = directory / f"{name}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def gray_image(rows: list[list[int]]) -> Image.Image:
    return Image.fromarray(np.array(rows, np.uint8))


def cells(path: Path) -> np.ndarray:
    return load_ros_map(path).data


# Top row first, as in the image.
GOLDEN_GRAY = [[0, 89, 90, 204, 205, 206], [254, 255, 128, 1, 166, 165]]


# ------------------------------------------------------------------ golden images
def test_trinary_default_thresholds(tmp_path):
    path = write_map(tmp_path, gray_image(GOLDEN_GRAY))
    # p = 1 - v/255. Top: 1.0, .651, .647, .200, .196 (=50/255 > 0.196), .192.
    # Bottom: .0039, 0, .498, .996, .349, .353.
    expected = [[0, 0, -1, 100, -1, -1], [100, 100, -1, -1, -1, 0]]
    np.testing.assert_array_equal(cells(path), expected)


@pytest.mark.parametrize("negate", ["1", "true", "True", "yes"])
def test_trinary_negate(tmp_path, negate):
    path = write_map(tmp_path, gray_image(GOLDEN_GRAY), negate=negate)
    # p = v/255. Top: 0, .349, .353, .800, .804, .808. Bottom: .996, 1, .502, .0039, .651, .647.
    expected = [[100, 100, -1, 0, 100, -1], [0, -1, -1, 100, 100, 100]]
    np.testing.assert_array_equal(cells(path), expected)


def test_negate_false_spellings_match_zero(tmp_path):
    zero = cells(write_map(tmp_path, gray_image(GOLDEN_GRAY), name="a"))
    for i, spelling in enumerate(["false", "no", "off"]):
        path = write_map(tmp_path, gray_image(GOLDEN_GRAY), name=f"b{i}", negate=spelling)
        np.testing.assert_array_equal(cells(path), zero)


def test_values_exactly_at_thresholds_zero_and_one(tmp_path):
    # p = 1 - v/255 is exact at 1 (v=0) and 0 (v=255). Nav2 tests p >= occ and p <= free,
    # so both are decided; ROS 1's strict tests would leave both unknown.
    path = write_map(tmp_path, gray_image([[0, 1, 254, 255]]), occupied_thresh=1.0, free_thresh=0.0)
    np.testing.assert_array_equal(cells(path), [[100, -1, -1, 0]])


def test_values_exactly_at_decimal_thresholds(tmp_path):
    # In float32, 1 - 102/255 == float32(0.6) and 1 - 204/255 = 0.19999999 <= float32(0.2):
    # both count, as p == threshold does in exact arithmetic. 103 (p = .596) and 203
    # (p = .204) are one grey level beyond.
    path = write_map(
        tmp_path, gray_image([[103, 102, 204, 203]]), occupied_thresh=0.6, free_thresh=0.2
    )
    np.testing.assert_array_equal(cells(path), [[-1, 100, 0, -1]])


def test_thresholds_written_as_pixel_fractions(tmp_path):
    # free_thresh = 50/255 as a double: 205 has p = float32 0.19607842 <= it -> free.
    # occupied_thresh = 166/255: 89 has p = float32 0.65098035 < float32(0.6509804) -> unknown.
    path = write_map(
        tmp_path,
        gray_image([[88, 89, 205, 206]]),
        occupied_thresh=repr(166 / 255),
        free_thresh=repr(50 / 255),
    )
    np.testing.assert_array_equal(cells(path), [[100, -1, 0, 0]])


def test_overlapping_thresholds_free_wins(tmp_path, caplog):
    path = write_map(tmp_path, gray_image([[0, 128, 255]]), occupied_thresh=0.3, free_thresh=0.7)
    with caplog.at_level(logging.WARNING, logger="crowdplan.maps"):
        # p = 1, .498, 0: .498 is both >= 0.3 and <= 0.7, and free is applied second.
        np.testing.assert_array_equal(cells(path), [[100, 0, 0]])
    assert "free_thresh" in caplog.text


def test_trinary_alpha_makes_unknown(tmp_path):
    # Jazzy: alpha < 255 -> -1 in trinary (Humble averaged alpha into the shade instead).
    la = np.array([[[0, 255], [0, 254], [255, 0], [255, 255], [205, 128]]], np.uint8)
    path = write_map(tmp_path, Image.fromarray(la, "LA"))
    np.testing.assert_array_equal(cells(path), [[100, -1, -1, 0, -1]])


def test_scale_mode(tmp_path):
    rows = [[0, 63, 64, 100, 127], [128, 129, 150, 191, 192]]
    path = write_map(
        tmp_path, gray_image(rows), mode="scale", occupied_thresh=0.75, free_thresh=0.25
    )
    # p: top 1, .7529 (>= .75), .7490 -> 99.80, .6078 -> 71.57, .5020 -> 50.39;
    # bottom .4980 -> 49.61, .4941 -> 48.82, .4118 -> 32.35, .2510 -> 0.196, .2471 (<= .25).
    expected = [[50, 49, 32, 0, 0], [100, 100, 100, 72, 50]]
    np.testing.assert_array_equal(cells(path), expected)


def test_scale_mode_alpha_and_negate(tmp_path):
    rgba = np.array(
        [[[0, 0, 0, 255], [0, 0, 0, 200], [128, 128, 128, 255], [255, 255, 255, 0]]], np.uint8
    )
    path = write_map(
        tmp_path,
        Image.fromarray(rgba, "RGBA"),
        mode="Scale",
        negate=1,
        occupied_thresh=0.75,
        free_thresh=0.25,
    )
    # negate: p = v/255 -> 0 (free), alpha 200 (unknown), .502 -> 50.39, alpha 0 (unknown).
    np.testing.assert_array_equal(cells(path), [[0, -1, 50, -1]])


def test_raw_mode(tmp_path):
    values = [[0, 1, 50, 99, 100], [101, 127, 128, 254, 255]]
    expected = [[-1, -1, -1, -1, -1], [0, 1, 50, 99, 100]]
    plain = write_map(tmp_path, gray_image(values), name="plain", mode="raw")
    np.testing.assert_array_equal(cells(plain), expected)
    # negate, thresholds and alpha do not matter in raw mode.
    la = np.dstack([np.array(values, np.uint8), np.zeros((2, 5), np.uint8)])
    other = write_map(
        tmp_path, Image.fromarray(la, "LA"), name="la", mode="RAW", negate=1, free_thresh=0.9
    )
    np.testing.assert_array_equal(cells(other), expected)


def test_rgb_uses_graphicsmagick_q16_luma(tmp_path):
    # s = 0.299f*257R + 0.587f*257G + 0.114f*257B; v = floor(s + 0.5) // 257:
    # (100,100,0) -> 88 (Q8 rounding: 89, ROS 1 mean: 67); (0,0,255) -> 29;
    # (255,0,0) -> 76; (10,20,30) -> 18; (0,255,0) -> 149 (> 100).
    rgb = np.array([[[100, 100, 0], [0, 0, 255], [255, 0, 0], [10, 20, 30], [0, 255, 0]]], np.uint8)
    raw = write_map(tmp_path, Image.fromarray(rgb, "RGB"), name="raw", mode="raw")
    np.testing.assert_array_equal(cells(raw), [[88, 29, 76, 18, -1]])
    # Scale with thresholds 0 and 1 gives round(100 p): green -> p = 1 - 149/255 -> 41.57 -> 42
    # (Q8's 150 would give 41, the mean 85 would give 67).
    scale = write_map(
        tmp_path,
        Image.fromarray(rgb[:, 4:], "RGB"),
        name="scale",
        mode="scale",
        occupied_thresh=1.0,
        free_thresh=0.0,
    )
    np.testing.assert_array_equal(cells(scale), [[42]])


def test_gray_rgb_equals_gray(tmp_path):
    # Every grey level stored as R = G = B converts back to itself.
    levels = np.arange(256, dtype=np.uint8).reshape(16, 16)
    rgb = np.dstack([levels] * 3)
    for mode in ("raw", "scale", "trinary"):
        a = write_map(tmp_path, Image.fromarray(levels), name=f"l_{mode}", mode=mode)
        b = write_map(tmp_path, Image.fromarray(rgb, "RGB"), name=f"c_{mode}", mode=mode)
        np.testing.assert_array_equal(cells(a), cells(b))


def test_palette_with_transparency(tmp_path):
    image = Image.fromarray(np.array([[0, 1, 2, 3]], np.uint8), "P")
    image.putpalette([0, 0, 0, 255, 255, 255, 205, 205, 205, 0, 255, 0])
    image.info["transparency"] = bytes([255, 255, 128, 255])
    path = tmp_path / "pal.png"
    image.save(path, transparency=bytes([255, 255, 128, 255]))
    yaml_path = write_map(tmp_path, None, name="pal")
    # black, white, grey half-transparent, green (149 -> p = .416 -> unknown).
    np.testing.assert_array_equal(cells(yaml_path), [[100, 0, -1, -1]])


def test_16bit_gray_png_truncates(tmp_path):
    # GraphicsMagick exports v16 // 257: 13106 -> 50 (rounding would give 51).
    values = np.array([[0, 13106, 25700, 25957]], np.uint16)
    path = write_map(tmp_path, Image.fromarray(values), name="g16", mode="raw")
    np.testing.assert_array_equal(cells(path), [[0, 50, 100, -1]])
    # The same values in a 16-bit PGM (maxval 65535).
    pgm = write_map(tmp_path, Image.fromarray(values), name="p16", fmt="PPM", ext="pgm", mode="raw")
    assert b"65535" in (tmp_path / "p16.pgm").read_bytes()[:16]
    np.testing.assert_array_equal(cells(pgm), [[0, 50, 100, -1]])


def test_16bit_rgb_png_uses_all_bits(tmp_path):
    # G16 = 38400: luma 0.587f*38400 = 22540.8 -> 22541 // 257 = 87; keeping only the high
    # byte (150) would give 88.
    bgr = np.zeros((1, 2, 3), np.uint16)
    bgr[0, 0, 1] = 38400
    bgr[0, 1, 2] = 65535  # red: 0.299f*65535 -> 19595 // 257 = 76
    assert cv2.imwrite(str(tmp_path / "c16.png"), bgr)
    path = write_map(tmp_path, None, name="c16", mode="raw")
    np.testing.assert_array_equal(cells(path), [[87, 76]])


def test_pgm_p2_and_p5_and_bmp(tmp_path):
    (tmp_path / "ascii.pgm").write_text("P2\n# comment\n3 2\n255\n0 205 255\n254 89 90\n")
    ascii_map = write_map(tmp_path, None, name="ascii", ext="pgm")
    expected = [[0, 100, -1], [100, -1, 0]]
    np.testing.assert_array_equal(cells(ascii_map), expected)
    rows = [[0, 205, 255], [254, 89, 90]]
    binary = write_map(tmp_path, gray_image(rows), name="binary", fmt="PPM", ext="pgm")
    assert (tmp_path / "binary.pgm").read_bytes().startswith(b"P5")
    np.testing.assert_array_equal(cells(binary), expected)
    bmp = write_map(tmp_path, gray_image(rows), name="bmp", fmt="BMP", ext="bmp")
    np.testing.assert_array_equal(cells(bmp), expected)


def test_pixels_to_occupancy_flips_and_checks_input():
    meta = RosMapMetadata(Path("m.yaml"), Path("m.pgm"), 1.0, (0.0, 0.0, 0.0), 0.65, 0.196, False)
    gray = np.array([[0, 0], [255, 255]], np.uint8)
    np.testing.assert_array_equal(pixels_to_occupancy(gray, None, meta), [[0, 0], [100, 100]])
    alpha = np.array([[255, 0], [255, 255]], np.uint8)
    np.testing.assert_array_equal(pixels_to_occupancy(gray, alpha, meta), [[0, 0], [100, -1]])
    with pytest.raises(InvalidArgument, match="uint8"):
        pixels_to_occupancy(gray.astype(np.int16), None, meta)
    with pytest.raises(InvalidArgument, match="alpha shape"):
        pixels_to_occupancy(gray, alpha[:1], meta)


# ---------------------------------------------------------------------- metadata
def test_metadata_fields_and_paths(tmp_path, monkeypatch):
    path = write_map(tmp_path, None, image="sub/m.pgm", resolution="1e-3", origin="[1, -2.5, 0.]")
    meta = read_map_yaml(path)
    assert meta.image == tmp_path / "sub" / "m.pgm"
    assert meta.resolution == 0.001
    assert meta.origin == (1.0, -2.5, 0.0)
    assert (meta.negate, meta.mode) == (False, "trinary")
    monkeypatch.setenv("HOME", str(tmp_path))
    home = write_map(tmp_path, None, name="home", image="~/x.png")
    assert read_map_yaml("~/home.yaml").image == tmp_path / "x.png"
    assert read_map_yaml(home).yaml_path == home


def test_yaw_and_origin_warnings(tmp_path, caplog):
    image = gray_image([[255]])
    aligned = write_map(tmp_path, image, name="aligned", origin="[-1.0, 2.0, 0.0]")
    rotated = write_map(tmp_path, image, name="rotated", origin="[0.0, 0.0, 1.5]")
    offset = write_map(tmp_path, image, name="offset", origin="[0.02, 0.0, 0.0]")
    with caplog.at_level(logging.WARNING, logger="crowdplan.maps"):
        load_ros_map(aligned)
        assert caplog.text == ""
        grid = load_ros_map(rotated)
        assert "yaw 1.5" in caplog.text and "ignore" in caplog.text
        assert grid.origin == (0.0, 0.0, 1.5)
        caplog.clear()
        load_ros_map(offset)
        assert "not a multiple of the resolution" in caplog.text


# -------------------------------------------------------------------- real maps
@pytest.mark.parametrize("name", sorted(EXPECTED_PERCENT))
def test_real_map_counts(name):
    grid = load_ros_map(ROSMAPS / f"{name}.yaml")
    counts = grid.counts()
    total = grid.data.size
    print(f"{name}: {grid.width}x{grid.height} {counts}")
    assert counts["intermediate"] == 0
    percent = tuple(round(100 * counts[k] / total, 1) for k in ("free", "occupied", "unknown"))
    assert percent == EXPECTED_PERCENT[name]
    assert grid.name == str(ROSMAPS / f"{name}.yaml")


def test_real_map_metadata_quirks():
    stata = load_ros_map(ROSMAPS / "stata_basement.yaml")
    assert (stata.resolution, stata.origin) == (0.0504, (25.9, 48.5, 3.14))
    assert load_ros_map(ROSMAPS / "building_31.yaml").origin == (-26.0, -11.0, 0.0)
    assert read_map_yaml(ROSMAPS / "warehouse.yaml").free_thresh == 0.1


@pytest.mark.parametrize("fmt", ["pgm", "png"])
@pytest.mark.parametrize("name", sorted(EXPECTED_PERCENT))
def test_real_map_round_trip(tmp_path, name, fmt):
    grid = load_ros_map(ROSMAPS / f"{name}.yaml")
    saved = save_ros_map(grid, tmp_path / f"{name}.yaml", image_format=fmt)
    assert "mode: trinary" in saved.read_text()
    again = load_ros_map(saved)
    assert again == grid
    assert again.origin == grid.origin and again.resolution == grid.resolution


# ------------------------------------------------------------------- round trips
@st.composite
def grids(draw):
    mode = draw(st.sampled_from(["trinary", "raw", "scale", None]))
    height = draw(st.integers(1, 9))
    width = draw(st.integers(1, 9))
    values = [-1, 0, 100] if mode == "trinary" else list(range(-1, 101))
    data = draw(st.lists(st.sampled_from(values), min_size=height * width, max_size=height * width))
    resolution = draw(st.floats(1e-6, 1e4, allow_nan=False, allow_infinity=False))
    finite = st.floats(-1e7, 1e7, allow_nan=False, allow_infinity=False)
    yaw = draw(st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True))
    grid = OccupancyGrid(
        np.array(data, np.int8).reshape(height, width),
        resolution=resolution,
        origin=(draw(finite), draw(finite), yaw),
    )
    return grid, mode


@settings(max_examples=150, deadline=None)
@given(grids(), st.sampled_from(["pgm", "png"]))
def test_random_grid_round_trip(case, fmt):
    grid, mode = case
    if mode == "scale" and fmt == "pgm" and (grid.data == -1).any():
        fmt = "png"  # scale needs alpha for unknown cells (tested below)
    with tempfile.TemporaryDirectory() as directory:
        saved = save_ros_map(grid, Path(directory) / "r.yaml", image_format=fmt, mode=mode)
        again = load_ros_map(saved)
        assert again == grid
        assert sorted(os.listdir(directory)) == sorted(["r.yaml", f"r.{fmt}"])


def test_default_mode_choice(tmp_path):
    trinary = OccupancyGrid(np.array([[0, 100, -1]], np.int8), resolution=1.0)
    text = save_ros_map(trinary, tmp_path / "t.yaml").read_text()
    assert "mode: trinary" in text and "occupied_thresh: 0.65" in text
    assert "free_thresh: 0.196" in text and "negate: 0" in text
    pixels = np.asarray(Image.open(tmp_path / "t.pgm"))
    np.testing.assert_array_equal(pixels, [[254, 0, 205]])
    scaled = OccupancyGrid(np.array([[0, 37, -1]], np.int8), resolution=1.0)
    assert "mode: raw" in save_ros_map(scaled, tmp_path / "s.yaml").read_text()
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "s.pgm")), [[0, 37, 255]])


def test_saved_yaml_floats_reload_exactly(tmp_path):
    grid = OccupancyGrid(np.zeros((2, 2), np.int8), resolution=1e-5, origin=(1e20, -0.1 - 0.2, 0.1))
    text = save_ros_map(grid, tmp_path / "f.yaml").read_text()
    assert "resolution: 1.0e-05" in text
    assert load_ros_map(tmp_path / "f.yaml") == grid


# ---------------------------------------------------------------- save errors
def test_save_rejects_bad_requests(tmp_path):
    grid = OccupancyGrid(np.array([[0, 50, -1]], np.int8), resolution=1.0)
    with pytest.raises(InvalidArgument, match="image_format"):
        save_ros_map(grid, tmp_path / "a.yaml", image_format="jpg")
    with pytest.raises(InvalidArgument, match="mode"):
        save_ros_map(grid, tmp_path / "a.yaml", mode="binary")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgument, match="trinary mode would lose"):
        save_ros_map(grid, tmp_path / "a.yaml", mode="trinary")
    with pytest.raises(InvalidArgument, match="alpha"):
        save_ros_map(grid, tmp_path / "a.yaml", mode="scale", image_format="pgm")
    with pytest.raises(InvalidArgument, match="120"):  # no file format holds it: refused at once
        save_ros_map(OccupancyGrid(np.array([[120]], np.int8), resolution=1.0), tmp_path / "a.yaml")
    with pytest.raises(InvalidArgument, match="overwritten"):
        save_ros_map(grid, tmp_path / "a.pgm")
    assert list(tmp_path.iterdir()) == []


def test_save_to_missing_directory(tmp_path):
    grid = OccupancyGrid(np.zeros((1, 1), np.int8), resolution=1.0)
    target = tmp_path / "nowhere" / "m.yaml"
    with pytest.raises(OutputError, match=str(target)):
        save_ros_map(grid, target)


def test_save_failure_leaves_previous_pair(tmp_path, monkeypatch):
    old = OccupancyGrid(np.zeros((2, 2), np.int8), resolution=1.0)
    path = save_ros_map(old, tmp_path / "m.yaml")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    real_replace = os.replace

    def failing_replace(src, dst):
        if str(dst).endswith(".yaml"):
            raise PermissionError(13, "Permission denied")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    new = OccupancyGrid(np.full((3, 3), 100, np.int8), resolution=0.5)
    with pytest.raises(OutputError, match=str(path)):
        save_ros_map(new, path)
    monkeypatch.setattr(os, "replace", real_replace)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert load_ros_map(path) == old


def test_save_failure_without_previous_pair_leaves_nothing(tmp_path, monkeypatch):
    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OutputError, match="No space left"):
        save_ros_map(OccupancyGrid(np.zeros((1, 1), np.int8), resolution=1.0), tmp_path / "m.yaml")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ bad input
GOOD = {
    "image": "m.png",
    "resolution": "0.05",
    "origin": "[0, 0, 0]",
    "negate": "0",
    "occupied_thresh": "0.65",
    "free_thresh": "0.196",
}


@pytest.mark.parametrize(
    ("field", "value", "needle"),
    [
        ("image", None, "required field 'image' is missing"),
        ("image", "5", "'image' must be a non-empty string, got 5"),
        ("image", '""', "'image' must be a non-empty string, got ''"),
        ("resolution", None, "required field 'resolution' is missing"),
        ("resolution", "abc", "'resolution' must be a number, got 'abc'"),
        ("resolution", "true", "'resolution' must be a number, got True"),
        ("resolution", "0", "'resolution' must be a finite number > 0, got 0"),
        ("resolution", "-0.05", "'resolution' must be a finite number > 0, got -0.05"),
        ("resolution", ".nan", "'resolution' must be a finite number > 0, got nan"),
        ("resolution", ".inf", "'resolution' must be a finite number > 0, got inf"),
        ("origin", None, "required field 'origin' is missing"),
        ("origin", "[0, 0]", "'origin' must be a list of three finite numbers"),
        ("origin", "5", "'origin' must be a list of three finite numbers [x, y, yaw], got 5"),
        ("origin", "[0, 0, a]", "got [0, 0, 'a']"),
        ("origin", "[0, .nan, 0]", "'origin' must be a list of three finite numbers"),
        ("occupied_thresh", None, "required field 'occupied_thresh' is missing"),
        ("occupied_thresh", "1.5", "'occupied_thresh' must be a number in [0, 1], got 1.5"),
        ("occupied_thresh", ".nan", "'occupied_thresh' must be a number in [0, 1], got nan"),
        ("free_thresh", "-0.1", "'free_thresh' must be a number in [0, 1], got -0.1"),
        ("free_thresh", "x", "'free_thresh' must be a number, got 'x'"),
        ("negate", None, "required field 'negate' is missing"),
        ("negate", "2", "'negate' must be 0, 1, true or false, got 2"),
        ("negate", "maybe", "'negate' must be 0, 1, true or false, got 'maybe'"),
        ("negate", "0.5", "'negate' must be 0, 1, true or false, got 0.5"),
        ("mode", "ternary", "'mode' must be one of 'trinary', 'scale', 'raw', got 'ternary'"),
        ("mode", "3", "'mode' must be one of 'trinary', 'scale', 'raw', got 3"),
    ],
)
def test_invalid_fields(tmp_path, field, value, needle):
    fields = dict(GOOD)
    fields[field] = value
    path = write_map(tmp_path, None, **fields)
    with pytest.raises(InvalidMapField) as info:
        read_map_yaml(path)
    message = str(info.value)
    assert str(path) in message and needle in message
    assert info.value.exit_code == 11


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("image: [unclosed\n", "invalid YAML"),
        ("image: a.png\n  resolution: : 1\n", "line 2"),
        ("- image\n- resolution\n", "got a list"),
        ("", "got empty"),
    ],
)
def test_malformed_yaml(tmp_path, text, needle):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(MalformedMap) as info:
        read_map_yaml(path)
    assert str(path) in str(info.value) and needle in str(info.value)
    assert info.value.exit_code == 13


def test_yaml_not_utf8(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_bytes(b"image: \xff\xfe.png\n")
    with pytest.raises(MalformedMap, match="not UTF-8"):
        read_map_yaml(path)


def test_yaml_missing_or_directory(tmp_path):
    with pytest.raises(MapNotFound, match="does not exist") as info:
        load_ros_map(tmp_path / "absent.yaml")
    assert str(tmp_path / "absent.yaml") in str(info.value)
    assert info.value.exit_code == 10
    with pytest.raises(MapNotFound, match="is a directory"):
        load_ros_map(tmp_path)


def test_image_missing(tmp_path):
    path = write_map(tmp_path, None, image="gone.png")
    with pytest.raises(InvalidMapImage) as info:
        load_ros_map(path)
    message = str(info.value)
    assert str(path) in message and str(tmp_path / "gone.png") in message
    assert "does not exist" in message and info.value.exit_code == 12


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"this is not an image\n", "not a readable image"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00", "not a readable image"),
        (None, "not a file"),
    ],
)
def test_image_not_an_image(tmp_path, content, needle):
    target = tmp_path / "m.png"
    if content is None:
        target.mkdir()
    else:
        target.write_bytes(content)
    path = write_map(tmp_path, None, name="m")
    with pytest.raises(InvalidMapImage) as info:
        load_ros_map(path)
    assert str(path) in str(info.value) and str(target) in str(info.value)
    assert needle in str(info.value)


def test_truncated_png(tmp_path):
    write_map(tmp_path, gray_image(np.zeros((64, 64), np.uint8).tolist()), name="t")
    data = (tmp_path / "t.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(InvalidMapImage, match="not a readable image"):
        load_ros_map(tmp_path / "t.yaml")


def test_error_classes_have_distinct_documented_codes():
    codes = {
        MapNotFound: 10,
        InvalidMapField: 11,
        InvalidMapImage: 12,
        MalformedMap: 13,
        InvalidArgument: 14,
        OutputError: 15,
    }
    assert {cls: cls.exit_code for cls in codes} == codes
