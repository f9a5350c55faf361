"""Recorded crowds in the closed loop: the replay, its episodes and runs with it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from crowdplan.core import InvalidArgument
from crowdplan.humans.datasets import SCENES, load_trajectories
from crowdplan.humans.episodes import EpisodeFileError, EpisodeSet, make_episodes
from crowdplan.humans.replay import Recording, Replay, ReplayCrowd, room_around
from crowdplan.sim import SimConfig, simulate
from crowdplan.sim.replay import replay_config, scene_episodes

DATA = Path(__file__).parent / "data" / "pedestrians"
ZARA1 = DATA / "zara1" / "test" / "crowds_zara01.txt"
ETH = DATA / "eth" / "test" / "biwi_eth.txt"


@pytest.mark.parametrize("path", [ZARA1, ETH], ids=["zara1", "eth"])
def test_replay_gives_the_recorded_rows_exactly_at_frame_times(path):
    rows = np.loadtxt(path)  # an independent read of the file: frame, id, x, y
    rec = Recording.from_file(path)
    step = 0.4 / 6 if path == ETH else 0.04  # s per frame number (ETH resampled from 2.5 fps)
    frames = np.unique(rows[:, 0])
    for frame in frames[:: max(1, len(frames) // 40)]:
        t = (frame - frames[0]) * step
        got = rec.positions_at(t)
        here = rows[rows[:, 0] == frame]
        idx = np.searchsorted(rec.ped_ids, here[:, 1].astype(int))
        np.testing.assert_array_equal(got[idx], here[:, 2:4])
        others = np.setdiff1d(np.arange(rec.n), idx)
        assert np.isnan(got[others]).all()  # nobody else is in the scene


def test_replay_interpolates_within_a_track_and_never_across_its_gap():
    # Person 1 at frames 0, 10 and (after a gap) 40, 50; person 2 from frame 20 to 30.
    rec = Recording.from_arrays(
        [0, 10, 40, 50, 20, 30],
        [1, 1, 1, 1, 2, 2],
        [[0, 0], [1, 0], [4, 0], [5, 2], [9, 9], [8, 9]],
        seconds_per_frame=0.1,  # 1 s between grid frames
    )
    assert rec.frame_dt == 1.0 and rec.duration == 5.0
    np.testing.assert_allclose(rec.positions_at(0.25), [[0.25, 0], [np.nan, np.nan]])
    np.testing.assert_allclose(rec.velocities_at(0.25)[0], [1.0, 0.0])
    # Between frames 10 and 40 person 1 is gone (no interpolation over the gap).
    assert np.isnan(rec.positions_at(1.5)[0]).all() and np.isnan(rec.positions_at(3.2)[0]).all()
    # Person 2 enters at 2 s and leaves after 3 s.
    assert not rec.present(1.9)[1] and rec.present(2.0)[1] and rec.present(2.5)[1]
    assert not rec.present(3.1)[1]
    np.testing.assert_allclose(rec.positions_at(4.5), [[4.5, 1.0], [np.nan, np.nan]])
    # At a person's last frame the velocity is the previous segment's.
    np.testing.assert_allclose(rec.velocities_at(3.0)[1], [-1.0, 0.0])
    assert np.isnan(rec.positions_at(5.01)).all() and np.isnan(rec.positions_at(-0.01)).all()


def test_replay_crowd_roster_and_present_people():
    rec = Recording.from_arrays(
        [0, 10, 20, 20, 30, 60], [1, 1, 1, 2, 2, 3], np.arange(12.0).reshape(6, 2), 0.04
    )
    crowd = ReplayCrowd(rec, t0=0.4, duration=0.8)  # frames 10..30: persons 1 and 2, not 3
    assert crowd.n == 2 and crowd.people.ids.tolist() == [1]
    before, after = crowd.step(0.4)
    assert np.isnan(before[1]).all() and not np.isnan(after).any()
    assert crowd.people.ids.tolist() == [1, 2]
    crowd.step(0.4)
    assert crowd.people.ids.tolist() == [2]
    with pytest.raises(InvalidArgument, match="outside recording"):
        ReplayCrowd(rec, t0=99.0)


def test_the_room_holds_every_recorded_position_with_its_margin():
    rec = Recording.from_file(ZARA1)
    room = room_around(rec, margin=2.0, resolution=0.1)
    xy = rec.positions.reshape(-1, 2)
    xy = xy[~np.isnan(xy[:, 0])]
    cells = room.world_to_cell(xy)
    assert room.cells_in_bounds(cells).all()
    assert not room.obstacle_mask()[cells[:, 1], cells[:, 0]].any()
    xmin, ymin, xmax, ymax = rec.extent()
    bx0, by0, bx1, by1 = room.bounds()
    assert bx0 <= xmin - 2.0 and by0 <= ymin - 2.0 and bx1 >= xmax + 2.0 and by1 >= ymax + 2.0


@pytest.mark.parametrize("scene", SCENES)
def test_every_scene_has_forty_episodes_that_start_clear_of_people(scene):
    every = scene_episodes(DATA, scene)
    assert len(every) >= 40
    kinds = [e.episode.kind for e in every]
    assert {kinds.count(k) for k in ("with", "against", "across")} <= set(range(13, 30))
    for item in every[::5]:
        ep = item.episode
        tf = load_trajectories(item.recording)
        spf = item.episodes.seconds_per_frame
        frame = tf.frames.min() + round(ep.t0 / spf)
        here = tf.positions[tf.frames == frame]
        assert len(here) >= 3
        assert np.hypot(*(here - ep.start[:2]).T).min() >= 1.5
        assert 6.0 - 2e-3 <= ep.length <= 10.0 + 2e-3  # ends stored to the millimetre


def test_episode_files_round_trip_and_refuse_bad_fields(tmp_path):
    rec = Recording.from_file(ZARA1)
    eps = make_episodes(rec, 3, seed=1, sha256="abc")
    path = eps.save(tmp_path / "e.json")
    again = EpisodeSet.load(path)
    assert again == eps
    raw = json.loads(path.read_text())
    bad = [
        ({"version": 2}, "version"),
        ({"format": "x"}, "format"),
        ({"episodes": []}, "episodes"),
    ]
    for change, field in bad:
        (tmp_path / "bad.json").write_text(json.dumps({**raw, **change}))
        with pytest.raises(EpisodeFileError, match=rf"bad\.json: {field}"):
            EpisodeSet.load(tmp_path / "bad.json")
    raw["episodes"][1]["start"] = [1.0, "x", 0.0]
    (tmp_path / "bad.json").write_text(json.dumps(raw))
    with pytest.raises(EpisodeFileError, match=r"episodes\[1\]\.start\[1\]"):
        EpisodeSet.load(tmp_path / "bad.json")
    # Episodes made on other bytes are refused.
    with pytest.raises(EpisodeFileError, match="not that file"):
        eps.check_recording(ZARA1)


def test_replay_config_refuses_what_the_episode_sets():
    with pytest.raises(InvalidArgument, match="sets map from the episode"):
        replay_config(DATA, "zara1", 0, map="station")
    with pytest.raises(InvalidArgument, match=r"0 \.\. 39"):
        replay_config(DATA, "zara1", 40)
    with pytest.raises(InvalidArgument, match="scenes in"):
        replay_config(DATA, "nowhere", 0)
    replay = Replay(Recording.from_file(ZARA1), 10.0)
    with pytest.raises(InvalidArgument, match="scenario=None"):
        SimConfig(replay=replay, people_see_robot=False)
    with pytest.raises(InvalidArgument, match="people_see_robot=False"):
        SimConfig(replay=replay, scenario=None)


def test_a_replayed_run_handles_people_entering_and_leaving(tmp_path):
    from crowdplan.sim.outputs import animate_run, write_outputs

    cfg = replay_config(DATA, "zara1", 0, tracker="pure_pursuit", time_limit=12.0)
    r = simulate(cfg, progress=False)
    present = (~np.isnan(r.people[:, :, 0])).sum(axis=1)
    assert r.people.shape == (len(r.t), r.metrics["n_people"], 2)
    assert present.min() < present.max() <= r.metrics["n_people"]  # the population changes
    # The run's people are the recording's, moved on the run's clock from t0.
    rec, t0 = cfg.replay.recording, cfg.replay.t0
    crowd = ReplayCrowd(rec, t0)
    for k in (0, len(r.t) // 2, len(r.t) - 1):
        expect = rec.positions_at(t0 + r.t[k])
        np.testing.assert_allclose(
            r.people[k][~np.isnan(r.people[k, :, 0])],
            expect[crowd.rows][~np.isnan(expect[crowd.rows][:, 0])],
            atol=1e-12,
        )
    m = r.metrics
    assert m["min_distance_to_people"] is not None and np.isfinite(m["min_distance_to_people"])
    paths = write_outputs(r, tmp_path / "run", animate=False)
    assert json.loads(paths["metrics"].read_text())["run"]["replay"] == {
        "recording": "crowds_zara01",
        "t0": t0,
    }
    assert animate_run(r, tmp_path / "run.gif", fps=4).stat().st_size > 1000
