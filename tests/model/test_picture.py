"""The obstacle picture: tracks that age by (2-9..2-11), fusion of reports, the path test, and
``keep_out_sigmas`` reaching the compiled kernels."""

from __future__ import annotations

import numpy as np
import pytest

from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.picture import (ObstaclePicture, charted_picture, first_conflict, fuse,
                                     obstacles_at)
from sim_ocean.model.world import NO_TERRAIN, point_blocked


def _seen(t, positions, sigmas, velocities=None, growth=None, k=2.0):
    p = np.asarray(positions, float)
    v = np.zeros_like(p) if velocities is None else np.asarray(velocities, float)
    g = np.zeros(len(p)) if growth is None else np.asarray(growth, float)
    return Obstacles(p, v, np.asarray(sigmas, float), g, t, k)


def test_a_detected_obstacle_is_predicted_by_2_10_and_grows_from_when_it_was_last_seen():
    chart = Obstacles(np.array([[0.0, 5000.0]]), np.zeros((1, 2)), np.array([100.0]),
                      np.array([0.5]))
    pic = charted_picture(chart)
    pic = fuse(pic, _seen(100.0, [[1000.0, 0.0]], [50.0], [[1.0, 0.0]], [0.1]), "auv1")
    assert pic.ids == ("chart0", "track1")
    obs = obstacles_at(pic, 700.0)
    # 600 s since last seen: centre + 600 * O_V, sigma + 600 * d_U; the chart's from t = 0
    np.testing.assert_allclose(obs.position[1], [1600.0, 0.0, 0.0])
    np.testing.assert_allclose(obs.sigma, [100.0 + 700 * 0.5, 50.0 + 600 * 0.1])
    assert obs.t0 == 700.0 and obs.keep_out_sigmas == 2.0
    # Out of sensor range for a while (reports without it) and it is still there, still growing.
    pic = fuse(pic, _seen(400.0, np.zeros((0, 2)), []), "auv1")
    assert pic.ids == ("chart0", "track1")
    # Seen again at t = 800 s: the same track, its uncertainty back to the measured 50 m.
    pic = fuse(pic, _seen(800.0, [[1690.0, 5.0]], [50.0], [[1.0, 0.0]], [0.1]), "auv2")
    assert pic.ids == ("chart0", "track1")
    obs = obstacles_at(pic, 900.0)
    np.testing.assert_allclose(obs.sigma[1], 60.0)
    np.testing.assert_allclose(obs.position[1], [1790.0, 5.0, 0.0])
    assert pic.tracks[1].seen_by == ("auv1", "auv2")


def test_fusion_associates_one_detection_per_track_and_starts_new_tracks_for_the_rest():
    pic = ObstaclePicture(keep_out_sigmas=2.0)
    pic = fuse(pic, _seen(0.0, [[0.0, 0.0], [3000.0, 0.0]], [100.0, 100.0]), "auv1")
    assert pic.ids == ("track1", "track2")
    # Near track1 (overlapping discs), near track2, and one far from both.
    pic = fuse(pic, _seen(60.0, [[150.0, 0.0], [2900.0, 50.0], [9000.0, 9000.0]],
                          [80.0, 90.0, 70.0]), "auv2")
    assert pic.ids == ("track1", "track2", "track3")
    np.testing.assert_allclose([tr.position[0] for tr in pic.tracks], [150.0, 2900.0, 9000.0])
    np.testing.assert_allclose([tr.sigma for tr in pic.tracks], [80.0, 90.0, 70.0])
    # Two detections in one report that both overlap one track: one takes it, one is new.
    pic = fuse(pic, _seen(120.0, [[9000.0, 9000.0], [9100.0, 9000.0]], [70.0, 75.0]), "auv1")
    assert len(pic) == 4 and pic.tracks[3].track_id == "track4"


def test_two_vehicles_seeing_one_obstacle_at_the_same_instant_fuse_into_the_covering_region():
    pic = fuse(ObstaclePicture(), _seen(50.0, [[0.0, 0.0]], [100.0]), "auv1")
    pic = fuse(pic, _seen(50.0, [[60.0, 0.0]], [100.0]), "auv2")
    assert pic.ids == ("track1",)
    tr = pic.tracks[0]
    # Discs of radius 200 m, 60 m apart: the smallest disc covering both has radius 230 m.
    np.testing.assert_allclose(tr.position, [30.0, 0.0, 0.0])
    assert tr.sigma == pytest.approx(115.0) and tr.seen_by == ("auv1", "auv2")
    # A late report (older than the track's last sighting) changes nothing but who saw it.
    late = fuse(pic, _seen(10.0, [[40.0, 0.0]], [20.0]), "asv1")
    assert late.tracks[0].sigma == pytest.approx(115.0) and late.tracks[0].last_seen == 50.0


def test_first_conflict_finds_where_a_path_enters_a_region_and_growth_moves_it_earlier():
    # A region at x = 500 m: sigma 50 m growing 1 m/s, keep-out 2 sigma.
    obs = _seen(0.0, [[500.0, 0.0]], [50.0], growth=[1.0])
    x = np.arange(0.0, 1001.0, 100.0)
    path = np.column_stack([x, np.zeros_like(x)])
    # At 10 m/s the vehicle is at x = 400 at t = 40: radius 180 m > 100 m, first hit.
    assert first_conflict(path, x / 10.0, obs) == (4, 0)
    # 100 s later (a late vehicle, or uncertainty grown since): x = 200 at t = 120,
    # radius 340 m > 300 m.
    assert first_conflict(path, x / 10.0 + 100.0, obs) == (2, 0)
    # The same path 400 m to the side is clear until the region has grown over it.
    side = path + [0.0, 400.0]
    assert first_conflict(side, x / 10.0, obs) is None
    # 100 s later: x = 600 at t = 160, radius 420 m > 412 m; 200 s: x = 200 at t = 220,
    # radius 540 m > 500 m.
    assert first_conflict(side, x / 10.0 + 100.0, obs) == (6, 0)
    assert first_conflict(side, x / 10.0 + 200.0, obs) == (2, 0)
    assert first_conflict(path, x / 10.0, Obstacles.none()) is None


def test_keep_out_sigmas_is_the_radius_of_every_kernel_and_of_the_model():
    lower, upper = np.array([-1e4, -1e4]), np.array([1e4, 1e4])
    for k, blocked in ((2.0, False), (3.0, True)):
        obs = _seen(0.0, [[0.0, 0.0]], [100.0], growth=[0.0], k=k)
        # 250 m from a 100 m-sigma obstacle: outside 2 sigma, inside 3 sigma.
        assert point_blocked(250.0, 0.0, 0.0, 0.0, False, obs.kernel_args(), NO_TERRAIN, False,
                             lower, upper, 0.0) is blocked
        assert bool(obs.contains(np.array([[250.0, 0.0]]), 0.0)[0]) is blocked
        assert obs.keep_out_radius(0.0)[0] == pytest.approx(100.0 * k)
    growing = _seen(0.0, [[0.0, 0.0]], [100.0], growth=[1.0], k=3.0)
    # By t = 20 s the 3-sigma radius is 360 m: 350 m is inside.
    assert point_blocked(350.0, 0.0, 0.0, 20.0, False, growing.kernel_args(), NO_TERRAIN, False,
                         lower, upper, 0.0)
    with pytest.raises(ValueError, match="keep_out_sigmas"):
        _seen(0.0, [[0.0, 0.0]], [100.0], k=0.0)


def test_clearance_is_the_one_inside_test_of_a_point_at_its_time():
    # sigma 50 m growing 1 m/s from t0 = 10 s, moving +x at 2 m/s; keep-out 3 sigma
    obs = _seen(10.0, [[0.0, 0.0]], [50.0], velocities=[[2.0, 0.0]], growth=[1.0], k=3.0)
    pts = np.array([[0.0, 200.0], [100.0, 0.0], [300.0, 0.0]])
    # one time for all: at t = 10 the centre is at 0, radius 150 m
    np.testing.assert_allclose(obs.clearance(pts, 10.0)[:, 0], [50.0, -50.0, 150.0])
    # each point its own time: t = 0 (before t0: no shrinking), 30 and 110 s
    times = np.array([0.0, 30.0, 110.0])
    np.testing.assert_allclose(obs.clearance(pts, times)[:, 0],
                               [np.hypot(20.0, 200.0) - 150.0, 60.0 - 210.0, 100.0 - 450.0])
    assert obs.contains(pts, 10.0).tolist() == [False, True, False]
    assert first_conflict(pts, times, obs) == (1, 0)
    assert obs.clearance(pts, 0.0).shape == (3, 1)
    assert Obstacles.none().clearance(pts, times).shape == (3, 0)
    assert not Obstacles.none().contains(pts, 0.0).any()


def test_metres_inside_takes_the_obstacles_own_keep_out_factor():
    from sim_ocean.model.obstacles import metres_inside
    pts, times = np.array([[-1000.0, 0.0], [1000.0, 0.0]]), np.array([0.0, 100.0])
    for k in (2.0, 3.0):
        obs = _seen(0.0, [[0.0, 0.0]], [100.0], k=k)
        assert metres_inside(pts, times, obs) == pytest.approx(2 * 100.0 * k)
        assert metres_inside(pts, times, obs, 2.0) == pytest.approx(400.0)   # given: the log's


def test_first_conflict_leaving_excuses_only_the_way_out_of_a_region_the_path_starts_in():
    # A disc of radius 2 x 50 = 100 m at the origin; the path starts at its centre and runs
    # east at 10 m/s, a point every 20 m.
    x = np.arange(0.0, 401.0, 20.0)
    path = np.column_stack([x, np.zeros_like(x)])
    disc = Obstacles(np.zeros((1, 2)), np.zeros((1, 2)), np.array([50.0]), np.zeros(1))
    assert first_conflict(path, x / 10.0, disc) == (0, 0)
    assert first_conflict(path, x / 10.0, disc, leaving=True) is None
    # Coming back in after leaving counts: out to 200 m, back to 60 m (inside again).
    back = np.vstack([path[:11], [[140.0, 0.0], [60.0, 0.0]]])
    times = np.concatenate([x[:11] / 10.0, [28.0, 36.0]])
    assert first_conflict(back, times, disc, leaving=True) == (12, 0)
    # A second region on the way out is not excused: one 40 m in radius at x = 300 m.
    two = Obstacles(np.array([[0.0, 0.0], [300.0, 0.0]]), np.zeros((2, 2)),
                    np.array([50.0, 20.0]), np.zeros(2))
    assert first_conflict(path, x / 10.0, two, leaving=True) == (14, 1)     # x = 280 m
    # A growing disc the vehicle leaves too slowly: growth 4 m/s of radius (sigma 2 m/s)
    # against 1 m/s out: still inside at every point, so the whole run is the way out...
    slow = Obstacles(np.zeros((1, 2)), np.zeros((1, 2)), np.array([50.0]), np.array([2.0]))
    assert first_conflict(path, x, slow, leaving=True) is None
    # ...but a path that gets out and is caught again by the growth is not.
    caught = np.array([[0.0, 0.0], [120.0, 0.0], [120.0, 0.0]])
    assert first_conflict(caught, np.array([0.0, 1.0, 20.0]), slow, leaving=True) == (2, 0)
