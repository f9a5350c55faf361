"""ETH/UCY loading, Social-GAN windows, and the real-data prediction table.

Results on the five test splits (8 observed + 12 predicted steps of 0.4 s, the
standard Social-GAN windows; ETH is reported with dt = 0.4 s like every
benchmark although its resampled steps span about 0.67 s, see
``tests/data/pedestrians/SOURCES.md``). ADE / FDE in metres:

==========================  ===========  ===========  ===========  ===========  ===========
model                       ETH          HOTEL        UNIV         ZARA1        ZARA2
==========================  ===========  ===========  ===========  ===========  ===========
(a) source, 1.2 m/s         1.347/2.254  0.668/1.256  1.248/2.469  0.779/1.544  0.492/1.007
(b) source, observed speed  0.995/2.234  0.323/0.617  0.524/1.165  0.431/0.960  0.326/0.728
(c) constant velocity       0.995/2.234  0.323/0.617  0.524/1.165  0.431/0.960  0.326/0.728
S-GAN "Linear" (published)  1.33/2.94    0.39/0.72    0.82/1.59    0.62/1.21    0.77/1.48
==========================  ===========  ===========  ===========  ===========  ===========

AVG: (a) 0.907/1.706, (b) = (c) 0.520/1.141, S-GAN "Linear" 0.79/1.59.

(b) and (c) have the same means by construction (velocity from the last
displacement; the lateral noise has zero mean); they differ in covariance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdplan.core import CrowdplanError, InvalidArgument
from crowdplan.humans import DatasetFormatError, load_scene, load_trajectories
from crowdplan.humans.datasets import SCENES, TrajectoryFile, social_gan_windows
from crowdplan.humans.evaluate import (
    COMPUTED_CVM,
    PUBLISHED_LINEAR,
    EvaluationTable,
    evaluate,
    format_table,
)

# data/SOURCES.md section 1: windows (trajectories) of the standard loader per test set.
EXPECTED_WINDOWS = {
    "eth": (70, 181),
    "hotel": (301, 1053),
    "univ": (947, 24334),
    "zara1": (602, 2253),
    "zara2": (921, 5833),
}

# Measured with crowdplan (see the module docstring); a change may improve them,
# but none may make one worse by more than REGRESSION_SLACK metres.
MEASURED_ADE_FDE = {
    "(a) source, 1.2 m/s": {
        "eth": (1.3474, 2.2540),
        "hotel": (0.6682, 1.2562),
        "univ": (1.2480, 2.4695),
        "zara1": (0.7790, 1.5439),
        "zara2": (0.4922, 1.0066),
        "avg": (0.9070, 1.7060),
    },
    "(b) source, observed speed": {
        "eth": (0.9954, 2.2344),
        "hotel": (0.3227, 0.6169),
        "univ": (0.5242, 1.1651),
        "zara1": (0.4313, 0.9604),
        "zara2": (0.3257, 0.7285),
        "avg": (0.5199, 1.1411),
    },
    "(c) constant velocity": {
        "eth": (0.9954, 2.2344),
        "hotel": (0.3227, 0.6169),
        "univ": (0.5242, 1.1651),
        "zara1": (0.4313, 0.9604),
        "zara2": (0.3257, 0.7285),
        "avg": (0.5199, 1.1411),
    },
}
REGRESSION_SLACK = 0.005


@pytest.fixture(scope="module")
def pedestrians_dir(data_dir: Path) -> Path:
    return data_dir / "pedestrians"


@pytest.fixture(scope="module")
def table(pedestrians_dir: Path) -> EvaluationTable:
    return evaluate(pedestrians_dir)


# ---------------------------------------------------------------------------- windows


def sgan_loop_windows(data: TrajectoryFile, seq_len: int = 20) -> set[tuple[int, int]]:
    """(start frame, ped) pairs, following the loop of sgan's TrajectoryDataset literally."""
    frames = np.unique(data.frames).tolist()
    frame_rows = [np.flatnonzero(data.frames == f) for f in frames]
    pairs: set[tuple[int, int]] = set()
    for idx in range(len(frames) - seq_len + 2):  # sgan also visits one short window
        rows = np.concatenate(frame_rows[idx : idx + seq_len])
        considered = []
        for ped in np.unique(data.ped_ids[rows]):
            ped_frames = data.frames[rows][data.ped_ids[rows] == ped]
            pad_front = frames.index(ped_frames[0]) - idx
            pad_end = frames.index(ped_frames[-1]) - idx + 1
            if pad_end - pad_front == seq_len and ped_frames.size == seq_len:
                considered.append(int(ped))
        if len(considered) > 1:
            pairs.update((frames[idx], p) for p in considered)
    return pairs


@pytest.mark.parametrize("scene", SCENES)
def test_window_counts_match_the_social_gan_loader(pedestrians_dir, scene):
    windows = load_scene(pedestrians_dir, scene, "test")
    assert (windows.num_windows, windows.num_trajectories) == EXPECTED_WINDOWS[scene]
    assert windows.observed.shape == (8, EXPECTED_WINDOWS[scene][1], 2)
    assert windows.future.shape == (12, EXPECTED_WINDOWS[scene][1], 2)


def test_windows_equal_a_literal_port_of_the_sgan_loop(pedestrians_dir):
    data = load_trajectories(pedestrians_dir / "eth" / "test" / "biwi_eth.txt")
    windows = social_gan_windows(data)
    got = set(zip(windows.start_frames.tolist(), windows.ped_ids.tolist(), strict=True))
    assert got == sgan_loop_windows(data)
    # Each trajectory is that pedestrian's rows at 20 consecutive frame ids (step 10).
    i = 57
    rows = (data.ped_ids == windows.ped_ids[i]) & (data.frames >= windows.start_frames[i])
    expected = data.positions[rows][:20]
    got_track = np.concatenate([windows.observed[:, i], windows.future[:, i]])
    np.testing.assert_allclose(got_track, np.round(expected, 4))


def test_windows_on_a_hand_made_file():
    # Frames present: 0, 10, 20, 30, 90. Peds 1 and 2 are in 0..30, ped 3 from 10, and
    # peds 1 and 3 again at 90. Windows of 4 run over the *list* of frames, as in sgan,
    # so 10, 20, 30, 90 is a window, and peds 1 and 3 are "fully present" in it.
    frames = [0, 0, 10, 10, 10, 20, 20, 20, 30, 30, 30, 90, 90]
    peds = [1, 2, 1, 2, 3, 1, 2, 3, 1, 2, 3, 1, 3]
    data = TrajectoryFile(
        np.array(frames), np.array(peds), np.arange(26.0).reshape(13, 2), Path("toy")
    )
    w = social_gan_windows(data, obs_len=2, pred_len=2)
    pairs = list(zip(w.start_frames.tolist(), w.ped_ids.tolist(), strict=True))
    assert pairs == [(0, 1), (0, 2), (10, 1), (10, 3)]
    assert w.num_windows == 2 and w.window.tolist() == [0, 0, 1, 1]
    assert pairs == sorted(sgan_loop_windows(data, seq_len=4))
    # Ped 3's rows at frames 10, 20 (observed) and 30, 90 (future).
    np.testing.assert_array_equal(w.observed[:, 3], [[8.0, 9.0], [14.0, 15.0]])
    np.testing.assert_array_equal(w.future[:, 3], [[20.0, 21.0], [24.0, 25.0]])
    # With only one fully present pedestrian a window is dropped.
    alone = TrajectoryFile(np.array([0, 10, 20, 30]), np.ones(4, int), np.zeros((4, 2)), Path("x"))
    assert social_gan_windows(alone, obs_len=2, pred_len=2).num_windows == 0


# ---------------------------------------------------------------------------- real data


def test_cvm_reproduces_the_computed_reference_row(table):
    for scene, (ref_ade, ref_fde) in COMPUTED_CVM.items():
        row = table.get("(c) constant velocity", scene)
        assert abs(row.ade - ref_ade) <= 0.01, scene
        assert abs(row.fde - ref_fde) <= 0.01, scene


def test_ade_fde_do_not_regress(table):
    print("\n" + format_table(table))
    worse = []
    for model, scenes in MEASURED_ADE_FDE.items():
        for scene, (ade, fde) in scenes.items():
            row = table.get(model, scene)
            if row.ade > ade + REGRESSION_SLACK or row.fde > fde + REGRESSION_SLACK:
                worse.append(f"{model} {scene}: {row.ade:.4f}/{row.fde:.4f} vs {ade}/{fde}")
    assert not worse, "\n".join(worse)


def test_observed_speed_beats_the_published_linear_baseline(table):
    # A fact worth keeping: (b) beats S-GAN's "Linear" on every scene, (a) on none but
    # zara2 (1.2 m/s is too slow for ETH's resampled time base and too fast for the rest).
    for scene, (ade, fde) in PUBLISHED_LINEAR.items():
        b = table.get("(b) source, observed speed", scene)
        assert b.ade < ade and b.fde < fde, scene


def test_calibration_values_are_fractions_and_show_overconfidence(table):
    for row in table.rows:
        cal = row.calibration
        one, two = np.array(cal.inside_1sigma), np.array(cal.inside_2sigma)
        assert one.shape == two.shape == (12,)
        assert np.all((0 <= one) & (one <= two) & (two <= 1))
        assert np.all(np.isfinite(cal.nll))
    # Without longitudinal noise the source's model is overconfident at 4.8 s on every scene:
    # far fewer than 86.5 % of the true positions fall inside its 2-sigma ellipse.
    for scene in SCENES:
        for model in ("(a) source, 1.2 m/s", "(b) source, observed speed"):
            assert table.get(model, scene).calibration.inside_2sigma[-1] < 0.6


# ---------------------------------------------------------------------------- fitted noise


@pytest.mark.slow
def test_noise_fitted_on_train_splits(shared_data_dir: Path, pedestrians_dir: Path):
    fitted = evaluate(pedestrians_dir, train_root=shared_data_dir / "pedestrians")
    print("\n" + format_table(fitted))
    for scene in SCENES:
        source = fitted.get("(b) source, observed speed", scene)
        fit = fitted.get("(b) fitted sigma_lat+speed", scene)
        assert fit.ade == source.ade  # the noise does not move the means
        assert fit.calibration.mean_nll < source.calibration.mean_nll
        assert 0.2 < fit.predictor.sigma_lat < 0.5 and 0.1 < fit.predictor.sigma_speed < 0.3
    avg = fitted.get("(b) fitted sigma_lat+speed", "avg").calibration
    assert 0.75 < np.mean(avg.inside_2sigma) < 0.95


# ---------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("text", "line", "reason"),
    [
        ("0\t1\t1.0\t2.0\n10\t1\t1.5\n", 2, "expected 4 columns"),
        ("0\t1\t1.0\t2.0\n10\t1\t1.5\t2.0\t3\n", 2, "expected 4 columns"),
        ("0\t1\t1.0\t2.0\n\n10\t1\tabc\t2.0\n", 3, "not a number"),
        ("0\t1\tnan\t2.0\n", 1, "NaN or infinite"),
        ("0\t1\t1.0\tinf\n", 1, "NaN or infinite"),
        ("0.5\t1\t1.0\t2.0\n", 1, "whole numbers"),
        ("0\t1\t1.0\t2.0\n0\t2\t1.0\t2.0\n\n0\t1\t3.0\t2.0\n", 4, "appears twice in frame 0"),
    ],
)
def test_malformed_line_names_file_and_line(tmp_path, text, line, reason):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(DatasetFormatError, match=reason) as err:
        load_trajectories(path)
    assert f"{path}:{line}:" in str(err.value)
    assert err.value.exit_code == 16 and isinstance(err.value, CrowdplanError)


def test_blank_lines_and_spaces_are_accepted(tmp_path):
    path = tmp_path / "ok.txt"
    path.write_text("780 1 8.46 3.59\n\n790.0\t1.0\t9.57\t3.79\n")
    data = load_trajectories(path)
    assert data.frames.tolist() == [780, 790] and data.ped_ids.tolist() == [1, 1]
    np.testing.assert_allclose(data.positions, [[8.46, 3.59], [9.57, 3.79]])


def test_empty_or_missing_files(tmp_path):
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(DatasetFormatError, match="no trajectory rows"):
        load_trajectories(empty)
    with pytest.raises(InvalidArgument, match="cannot read"):
        load_trajectories(tmp_path / "missing.txt")
    with pytest.raises(InvalidArgument, match="no ETH/UCY"):
        load_scene(tmp_path, "eth")
