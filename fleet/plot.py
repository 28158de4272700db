"""Pictures of plans: the path over the current, obstacles, shells, and the convergence curve."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Wedge  # noqa: E402

from sim_ocean.model.grid import CurrentGrid  # noqa: E402


def draw_currents(ax, currents: CurrentGrid, t: float = 0.0, layer: int = -1):
    """Speed as colour and direction as a stream plot, in km."""
    k = int(np.argmin(np.abs(currents.t - t)))
    u = currents.u[k, layer]
    v = currents.v[k, layer]
    speed = np.hypot(u, v)
    extent = [currents.x[0] / 1e3, currents.x[-1] / 1e3, currents.y[0] / 1e3, currents.y[-1] / 1e3]
    im = ax.imshow(speed, origin="lower", extent=extent, cmap="Blues", alpha=0.85, aspect="equal")
    ax.streamplot(currents.x / 1e3, currents.y / 1e3, u, v, color="0.35", linewidth=0.5,
                  density=1.4, arrowsize=0.6)
    return im


def draw_obstacles(ax, world, times: tuple[float, ...]):
    obs = world.obstacles
    colours = plt.cm.autumn(np.linspace(0, 0.8, max(len(times), 1)))
    for t, colour in zip(times, colours):
        for c, r in zip(obs.centres(t), obs.keep_out_radius(t)):
            ax.add_patch(Circle((c[0] / 1e3, c[1] / 1e3), r / 1e3, fill=False, lw=1.0,
                                ec=colour, ls="-" if t == times[0] else "--"))
    if world.terrain is not None and world.dims == 2:
        tr = world.terrain
        ax.contourf(tr.x / 1e3, tr.y / 1e3, tr.elevation, levels=[0.0, np.inf], colors=["#b59b6b"])


def draw_shells(ax, decomposition):
    if decomposition is None:
        return
    s = decomposition.start / 1e3
    lo = decomposition.lower[:, 1].min()
    hi = decomposition.upper[:, 1].max()
    for r in decomposition.radii[1:]:
        ax.add_patch(Wedge((s[0], s[1]), r / 1e3, np.degrees(lo), np.degrees(hi), width=None,
                           fill=False, ec="tab:green", lw=0.6, alpha=0.7))


def plot_fleet(fleet, out: Path) -> Path:
    """Write a PNG: paths over the current field with obstacles and shells, and convergence."""
    world = fleet.world
    if world.dims == 3:
        fig = plt.figure(figsize=(13, 7.5))
        grid = fig.add_gridspec(2, 2, width_ratios=[1.35, 1], height_ratios=[1, 1])
        ax = fig.add_subplot(grid[:, 0])
        cx = fig.add_subplot(grid[0, 1])
        dx = fig.add_subplot(grid[1, 1])
        for (vid, plan) in fleet.plans.items():
            along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(plan.path, axis=0), axis=1))])
            dx.plot(along / 1e3, -plan.path[:, 2], label=vid)
        dx.invert_yaxis()
        dx.set_xlabel("distance along path (km)")
        dx.set_ylabel("depth (m)")
        dx.set_title("depth profile")
        dx.grid(alpha=0.3)
    else:
        fig, (ax, cx) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.35, 1]})
    im = draw_currents(ax, world.currents)
    fig.colorbar(im, ax=ax, shrink=0.8, label="current speed (m/s)")
    arrival = max((p.travel_time for p in fleet.plans.values() if np.isfinite(p.travel_time)),
                  default=0.0)
    draw_obstacles(ax, world, (0.0, arrival / 2, arrival) if len(world.obstacles) else ())
    colours = plt.cm.tab10(np.arange(len(fleet.plans)) % 10)
    for (vid, plan), colour in zip(fleet.plans.items(), colours):
        draw_shells(ax, plan.decomposition)
        p = plan.path / 1e3
        label = f"{vid}: {plan.travel_time:,.0f} s" if plan.feasible else f"{vid}: infeasible"
        ax.plot(p[:, 0], p[:, 1], color=colour, lw=2.0, label=label)
        ax.plot(*p[0, :2], "o", color=colour, ms=7)
        if plan.control_points.size:
            ax.plot(plan.control_points[:, 0] / 1e3, plan.control_points[:, 1] / 1e3, "x",
                    color=colour, ms=6)
        if plan.history.size:
            cx.plot(np.arange(plan.history.size), plan.history, color=colour, label=vid)
    g = fleet.rendezvous_point / 1e3
    ax.plot(g[0], g[1], "*", color="gold", mec="k", ms=16, label="goal / rendezvous")
    ax.set_xlim(world.lower[0] / 1e3, world.upper[0] / 1e3)
    ax.set_ylim(world.lower[1] / 1e3, world.upper[1] / 1e3)
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    spec = fleet.scenario.planner
    ax.set_title(f"{fleet.scenario.name}: {spec.algorithm}"
                 + (f"-{spec.path.decomposition}" if spec.algorithm == "qpso" else ""))
    ax.legend(loc="upper left", fontsize=8)
    cx.set_xlabel("iteration")
    cx.set_ylabel("best fitness (s)")
    cx.set_title("convergence")
    cx.grid(alpha=0.3)
    if any(p.history.size for p in fleet.plans.values()):
        cx.legend(fontsize=8)
    else:
        cx.text(0.5, 0.5, "graph search: no iterations", ha="center", transform=cx.transAxes)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
