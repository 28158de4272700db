"""The plots of `fleet plan --plot` and `fleet analyze --plot`, checked on their figure objects:
the colour bar in m/s, the obstacle legend, a legend clear of the starts, shells in lighter
vehicle colours, the depth layer and depth panel of 3D plots. Small seeded inputs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

from fleet.analysis import RunLog
from fleet.offline import plan_scenario
from fleet.plot import (OBSTACLE_STYLES, depth_layer, fleet_figure, lighter,
                        place_legend, plot_fleet, speed_label)
from fleet.run_plot import obstacle_snapshots, plot_runs, runs_figure
from fleet.scenario.reader import load_scenario
from protocols.messages import CurrentForecast, ObstacleReport
from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS

DATA = Path(__file__).resolve().parents[1] / "data"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# The mini fleet with its obstacle drifting and spreading, so that the three snapshots differ;
# auv2 starts at (1.5, 7) km of an 8 km square: under a legend in the upper left corner.
MOVING = (DATA / "mini-fleet.toml").read_text().replace(
    "velocity = [0.0, 0.0]", "velocity = [0.15, -0.1]").replace(
    "sigma_growth = 0.0", "sigma_growth = 0.02")

DEEP = """
name = "deep-test"
seed = 14
dims = 3

[ocean]
size = [6000.0, 6000.0, 400.0]
grid = [25, 25, 5]
vortices = 6
vertical_scale = 0.01

[[obstacles]]
position = [3000.0, 3000.0, -150.0]
sigma = 250.0

[[vehicles]]
id = "auv1"
kind = "auv"
start = [500.0, 500.0, -50.0]
speed = 1.5

[rendezvous]
scheme = "fixed"
point = [5500.0, 5000.0, -250.0]

[planner]
algorithm = "qpso"
decomposition = "ssd"
population = 40
iterations = 12
control_points = 6
samples = 288
"""


def _plan(tmp_path_factory, name: str, text: str):
    path = tmp_path_factory.mktemp(name) / f"{name}.toml"
    path.write_text(text)
    return plan_scenario(load_scenario(path))


@pytest.fixture(scope="module")
def moving(tmp_path_factory):
    return _plan(tmp_path_factory, "moving", MOVING)


@pytest.fixture(scope="module")
def static(tmp_path_factory):
    return plan_scenario(load_scenario(DATA / "mini-fleet.toml"))


@pytest.fixture(scope="module")
def deep(tmp_path_factory):
    return _plan(tmp_path_factory, "deep", DEEP)


@pytest.fixture(autouse=True)
def _close_figures():
    """Every figure a test drew is closed after it, whether its assertions held or not."""
    yield
    plt.close("all")


def _map(fig):
    return fig.axes[0]


def _colourbars(fig):
    every = list(fig.axes) + [c for a in fig.axes for c in a.child_axes]
    return [a for a in every if hasattr(a, "_colorbar")]


def _legend_entries(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()], legend.legend_handles


def _obstacle_entries(ax):
    texts, handles = _legend_entries(ax)
    return [(t, h) for t, h in zip(texts, handles, strict=True) if t.startswith("obstacles")]


def _display(ax, points_km) -> np.ndarray:
    return ax.transData.transform(np.asarray(points_km, dtype=float).reshape(-1, 2))


def _covered(box, points) -> np.ndarray:
    return ((points[:, 0] >= box.x0) & (points[:, 0] <= box.x1)
            & (points[:, 1] >= box.y0) & (points[:, 1] <= box.y1))


# --------------------------------------------------------------------------- plan plot

def test_plan_map_has_a_speed_colour_bar_in_m_s(moving):
    fig = fleet_figure(moving)
    bars = _colourbars(fig)
    assert len(bars) == 1
    assert bars[0].get_ylabel() == "current speed (m/s)"
    currents = moving.world.currents
    speed = np.hypot(currents.u[0, -1], currents.v[0, -1])
    lo, hi = bars[0]._colorbar.mappable.get_clim()
    assert lo == pytest.approx(speed.min()) and hi == pytest.approx(speed.max())


def test_plan_obstacle_snapshots_have_three_legend_entries(moving):
    fig = fleet_figure(moving)
    ax = _map(fig)
    entries = _obstacle_entries(ax)
    arrival = max(p.travel_time for p in moving.plans.values()) / 3600
    assert [t for t, _ in entries] == [
        "obstacles at t = 0", f"obstacles mid-run (t = {arrival / 2:.2f} h)",
        f"obstacles at arrival (t = {arrival:.2f} h)"]
    for (_, handle), (_, colour, ls) in zip(entries, OBSTACLE_STYLES, strict=True):
        assert handle.get_linestyle() == ls
        assert to_rgba(handle.get_color()) == to_rgba(colour)
    # one circle per obstacle and snapshot, each in its snapshot's style, at its radius
    circles = [p for p in ax.patches if type(p).__name__ == "Circle"
               and p.get_label() != "rendezvous search region"]
    assert len(circles) == 3 * len(moving.world.obstacles)
    radii = [moving.world.obstacles.keep_out_radius(t)[0] / 1e3
             for t in (0.0, arrival * 1800, arrival * 3600)]
    assert [c.get_radius() for c in circles] == pytest.approx(radii)
    assert radii[0] < radii[1] < radii[2]


def test_static_obstacles_are_drawn_once_and_say_so(static):
    fig = fleet_figure(static)
    entries = _obstacle_entries(_map(fig))
    assert [t for t, _ in entries] == ["obstacles (static, t = 0 to arrival)"]


def test_plan_legend_covers_no_start_nor_the_goal(moving):
    fig = fleet_figure(moving)
    ax = _map(fig)
    starts = _display(ax, [p.path[0, :2] / 1e3 for p in moving.plans.values()])
    goal = _display(ax, moving.rendezvous_point[:2] / 1e3)
    box = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    assert not _covered(box, starts).any()
    assert not _covered(box, goal).any()
    # the control: the old fixed corner, upper left, hides auv2's start
    old = ax.legend(loc="upper left", fontsize=8).get_window_extent(fig.canvas.get_renderer())
    assert _covered(old, starts).any()


def test_shells_are_lighter_shades_of_each_vehicle_colour(moving):
    fig = fleet_figure(moving)
    ax = _map(fig)
    colour = {line.get_label().split(":")[0]: to_rgba(line.get_color())
              for line in ax.lines if ":" in line.get_label()}
    assert sorted(colour) == sorted(moving.plans)
    shells = [p for p in ax.patches if p.get_gid() == "shell"]
    spec = moving.scenario.planner.path
    omega = spec.control_points // spec.per_shell
    assert len(shells) == omega * len(moving.plans)
    for vid, c in colour.items():
        shade = lighter(c)
        mine = [p for p in shells if np.allclose(p.get_edgecolor(), shade)]
        assert len(mine) == omega, vid
        assert all(s >= v for s, v in zip(shade[:3], c[:3], strict=True))
        assert sum(shade[:3]) > sum(c[:3]) + 0.3       # visibly lighter, not the same
    # the shells do not share one colour any more
    assert len({tuple(np.round(p.get_edgecolor(), 3)) for p in shells}) == len(moving.plans)


def test_3d_plan_maps_the_vehicles_layer_and_has_a_depth_panel(deep):
    fig = fleet_figure(deep)
    currents = deep.world.currents
    path = deep.plans["auv1"].path
    layer = int(np.argmin(np.abs(currents.z - np.median(path[:, 2]))))
    assert layer != currents.z.size - 1            # not the surface layer of before
    (bar,) = _colourbars(fig)
    assert bar.get_ylabel() == f"current speed at {abs(currents.z[layer]):.0f} m depth (m/s)"
    speed = np.hypot(currents.u[0, layer], currents.v[0, layer])
    assert bar._colorbar.mappable.get_clim() == pytest.approx((speed.min(), speed.max()))
    (panel,) = [a for a in fig.axes if a.get_ylabel() == "depth (m)"]
    (line,) = [ln for ln in panel.lines if ln.get_label() == "auv1"]
    np.testing.assert_allclose(line.get_ydata(), -path[:, 2])
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    np.testing.assert_allclose(line.get_xdata(), along / 1e3)
    (mark,) = [ln for ln in panel.lines if ln.get_gid() == "map-layer"]
    assert mark.get_ydata()[0] == pytest.approx(-currents.z[layer])


def test_plot_fleet_writes_a_png(moving, tmp_path):
    out = plot_fleet(moving, tmp_path / "plan.png")
    assert out.read_bytes()[:8] == PNG_SIGNATURE


# --------------------------------------------------------------------------- helpers

def test_depth_layer_and_label():
    z = np.array([-400.0, -300.0, -200.0, -100.0, 0.0])
    u = np.zeros((1, 5, 2, 2))
    grid = CurrentGrid(np.array([0.0, 1.0]), np.array([0.0, 1.0]), z, np.array([0.0]), u, u, u)
    assert depth_layer(grid, [-50.0, -260.0, -280.0]) == 1        # median -260 -> -300
    assert depth_layer(grid, []) == 4
    assert speed_label(grid, 1) == "current speed at 300 m depth (m/s)"
    flat = CurrentGrid(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.0]),
                       np.array([0.0]), u[:, :1], u[:, :1], u[:, :1])
    assert depth_layer(flat, [-100.0]) == 0
    assert speed_label(flat, 0) == "current speed (m/s)"


def test_lighter_mixes_with_white():
    assert lighter("black", 0.5) == pytest.approx((0.5, 0.5, 0.5, 1.0))
    assert lighter((0.2, 0.4, 1.0, 0.3), 0.25) == pytest.approx((0.4, 0.55, 1.0, 1.0))


def test_place_legend_goes_below_the_figure_when_every_corner_holds_a_start():
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    grid = np.array([(x, y) for x in np.linspace(0.2, 9.8, 25)
                     for y in np.linspace(0.2, 9.8, 25)])
    ax.plot(*grid.T, "o", label="starts")
    fig.tight_layout()
    fig.draw_without_rendering()
    legend = place_legend(ax, grid)
    renderer = fig.canvas.get_renderer()
    box = legend.get_window_extent(renderer)
    assert box.y1 <= ax.get_window_extent(renderer).y0
    assert not _covered(box, _display(ax, grid)).any()
    # and with room in one corner, it takes that corner
    clear = grid[~((grid[:, 0] > 6) & (grid[:, 1] < 4))]
    box = place_legend(ax, clear).get_window_extent(renderer)
    frame = ax.get_window_extent(renderer)
    assert box.x0 > 0.5 * (frame.x0 + frame.x1) and box.y1 < 0.5 * (frame.y0 + frame.y1)
    assert not _covered(box, _display(ax, clear)).any()


# --------------------------------------------------------------------------- analysis plot

def _forecast(dims: int) -> CurrentForecast:
    rng = np.random.default_rng(14)
    x = np.linspace(0.0, 8000.0, 17)
    y = np.linspace(0.0, 8000.0, 17)
    z = np.array([-300.0, -200.0, -100.0, 0.0]) if dims == 3 else np.array([0.0])
    shape = (1, z.size, y.size, x.size)
    # a smooth cellular flow, its phase and strength per layer drawn from the seed
    phase = rng.uniform(0.0, 2 * np.pi, (z.size, 2))
    strength = rng.uniform(0.1, 0.5, z.size)
    xx, yy = np.meshgrid(2 * np.pi * x / 8000.0, 2 * np.pi * y / 8000.0)
    u = np.stack([a * np.sin(yy + p[0]) for a, p in zip(strength, phase, strict=True)])
    v = np.stack([a * np.cos(xx + p[1]) for a, p in zip(strength, phase, strict=True)])
    u, v = u[None].astype("<f4"), v[None].astype("<f4")
    return CurrentForecast(0, x, y, z, np.array([0.0]), u, v, np.zeros(shape, "<f4"))


def _run(dims: int) -> tuple[RunLog, dict]:
    """Two vehicles from (1, 7) km and (7.5, 7.6) km to (4, 4) km in 3600 s, one obstacle
    moving east and spreading; in 3D the vehicles dive to 200 m."""
    run = RunLog("synthetic.mcap", {})
    run.forecast = _forecast(dims)
    times = np.linspace(0.0, 3600.0, 61)
    goal = np.array([4000.0, 4000.0])
    for vid, start in (("auv1", (1000.0, 7000.0)), ("auv2", (7500.0, 7600.0))):
        s = np.array(start)
        for t in times:
            xy = s + (goal - s) * t / 3600.0
            z = -200.0 * min(1.0, t / 900.0) if dims == 3 else 0.0
            run.nav[vid].append((float(t), np.array([xy[0], xy[1], z])))
    for t in np.arange(0.0, 4200.0, 600.0):
        run.obstacles.append((float(t), ObstacleReport(
            ("o1",), np.array([[2000.0 + 0.5 * t, 3000.0, 0.0]]),
            np.array([[0.5, 0.0, 0.0]]), np.array([200.0 + 0.05 * t]), np.array([0.05]))))
    figures = {"scenario": "synthetic", "all_met": True, "S": 60.0, "S_over_M": 60.0 / 7140,
               "sim_seconds": 3900.0, "rendezvous_point": [4000.0, 4000.0],
               "vehicles": {"auv1": {"departure_s": 0.0, "arrival_s": 3540.0,
                                     "planned_arrival_s": 3500.0},
                            "auv2": {"departure_s": 0.0, "arrival_s": 3600.0,
                                     "planned_arrival_s": 3580.0}}}
    return run, figures


def test_analysis_plot_has_a_speed_colour_bar_in_m_s():
    run, figures = _run(2)
    fig = runs_figure([(run, figures)])
    (bar,) = _colourbars(fig)
    assert "m/s" in bar.get_ylabel()
    speed = np.hypot(run.forecast.u[0, 0], run.forecast.v[0, 0])
    assert bar._colorbar.mappable.get_clim() == pytest.approx((speed.min(), speed.max()))


def test_analysis_obstacles_at_start_mid_run_and_last_arrival():
    run, figures = _run(2)
    picks = obstacle_snapshots(run, figures)
    # reports every 600 s; the last arrival is 3600 s: the reports at 0, 1800 and 3600 s
    assert [(k, t) for k, t, _, _ in picks] == [("t = 0", 0.0), ("mid-run", 1800.0),
                                                ("arrival", 3600.0)]
    assert picks[2][3] == pytest.approx([KEEP_OUT_SIGMAS * (200.0 + 0.05 * 3600)])
    fig = runs_figure([(run, figures)])
    entries = _obstacle_entries(_map(fig))
    assert [t for t, _ in entries] == ["obstacles at t = 0", "obstacles mid-run (t = 0.50 h)",
                                       "obstacles at arrival (t = 1.00 h)"]
    assert [h.get_linestyle() for _, h in entries] == [ls for _, _, ls in OBSTACLE_STYLES]
    # nobody arrived: the last snapshot is the end of the log
    for v in figures["vehicles"].values():
        v["arrival_s"] = None
    assert obstacle_snapshots(run, figures)[-1][:2] == ("end of log", 3600.0)


def test_analysis_legend_covers_no_start_in_either_of_two_runs():
    runs = [_run(2), _run(2)]
    fig = runs_figure(runs)
    maps = [a for a in fig.axes if a.get_ylabel() == "y (km)"]
    assert len(maps) == 2
    renderer = fig.canvas.get_renderer()
    for ax in maps:
        starts = _display(ax, [(1.0, 7.0), (7.5, 7.6), (4.0, 4.0)])
        assert not _covered(ax.get_legend().get_window_extent(renderer), starts).any()
    # the control: the old fixed corner, upper right, hides auv2's start
    old = maps[0].legend(loc="upper right", fontsize=7).get_window_extent(renderer)
    assert _covered(old, _display(maps[0], [(7.5, 7.6)])).any()


def test_3d_analysis_has_a_depth_panel_and_maps_the_travel_layer(tmp_path):
    run, figures = _run(3)
    fig = runs_figure([(run, figures)])
    (bar,) = _colourbars(fig)
    # the tracks spend most samples at 200 m: the map shows that layer
    assert bar.get_ylabel() == "current speed at 200 m depth (m/s)"
    speed = np.hypot(run.forecast.u[0, 1], run.forecast.v[0, 1])
    assert bar._colorbar.mappable.get_clim() == pytest.approx((speed.min(), speed.max()))
    (panel,) = [a for a in fig.axes if a.get_ylabel() == "depth (m)"]
    assert panel.get_xlabel() == "sim time (h)"
    (line,) = [ln for ln in panel.lines if ln.get_label() == "auv1"]
    np.testing.assert_allclose(line.get_xdata(), [t / 3600 for t, _ in run.nav["auv1"]])
    np.testing.assert_allclose(line.get_ydata(), [-p[2] for _, p in run.nav["auv1"]])
    assert panel.get_ylim()[0] > panel.get_ylim()[1]       # depth grows downwards
    # a 2D run has no depth panel
    fig = runs_figure([_run(2)])
    assert not [a for a in fig.axes if a.get_ylabel() == "depth (m)"]
    out = plot_runs([_run(3)], tmp_path / "run.png")
    assert out.read_bytes()[:8] == PNG_SIGNATURE
