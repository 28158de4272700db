"""Pictures of plans: the path over the current, obstacles, shells, and the convergence curve."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Rectangle, Wedge

from sim_ocean.model.grid import CurrentGrid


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
    for t, colour in zip(times, colours, strict=False):
        for c, r in zip(obs.centres(t), obs.keep_out_radius(t), strict=False):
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


def draw_fleet_shells(ax, fleet) -> None:
    """Each vehicle's DSSD shells (5.5): arcs from its start towards the rendezvous point."""
    spec = fleet.scenario.planner.path
    omega = spec.control_points // spec.per_shell
    g = fleet.rendezvous_point
    for vehicle in fleet.scenario.vehicles:
        s = np.asarray(vehicle.start, dtype=float)
        delta = g[:2] - s[:2]
        length = float(np.hypot(*delta))
        if length == 0.0:
            continue
        heading = np.degrees(np.arctan2(delta[1], delta[0]))
        half = np.degrees(spec.opening_angle)
        for i in range(1, omega + 1):
            ax.add_patch(Wedge((s[0] / 1e3, s[1] / 1e3), i / omega * length / 1e3, heading - half,
                               heading + half, fill=False, ec="tab:green", lw=0.5, alpha=0.6))


def draw_search_region(ax, fleet) -> None:
    """Where the optimised schemes may put the point: the ball of (5-8) or the box of (5-7)."""
    from coordinator.planning.rendezvous import RendezvousScheme, mass_centre
    scheme = fleet.scenario.rendezvous.scheme
    starts = np.array([v.start for v in fleet.scenario.vehicles], dtype=float)
    if scheme == RendezvousScheme.OPTIMIZED_MASS_CENTRE and fleet.search_radius:
        c = mass_centre(starts, np.array([v.speed for v in fleet.scenario.vehicles]))
        ax.add_patch(Circle((c[0] / 1e3, c[1] / 1e3), fleet.search_radius / 1e3, fill=False,
                            ec="purple", ls=":", lw=1.5, label="rendezvous search region"))
    elif scheme == RendezvousScheme.OPTIMIZED_FULL_SCALE:
        lo, hi = starts.min(axis=0) / 1e3, starts.max(axis=0) / 1e3
        ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False,
                               ec="purple", ls=":", lw=1.5, label="rendezvous search region"))


def draw_timeline(ax, fleet, colours) -> None:
    """Arrival timeline: one bar per vehicle from departure to arrival, the last arrival marked."""
    times = [(vid, p.travel_time) for vid, p in fleet.plans.items()]
    for k, ((_vid, t), colour) in enumerate(zip(times, colours, strict=False)):
        if np.isfinite(t):
            ax.barh(k, t / 3600.0, color=colour, alpha=0.8)
            ax.text(t / 3600.0, k, f" {t / 3600.0:.2f} h", va="center", fontsize=8)
    finite = [t for _, t in times if np.isfinite(t)]
    if finite:
        ax.axvline(max(finite) / 3600.0, color="k", ls="--", lw=1)
    ax.set_yticks(range(len(times)), [vid for vid, _ in times])
    ax.set_xlabel("time since departure (h)")
    ax.set_title(f"arrivals (S = {fleet.S:,.0f} s)" if finite else "arrivals")
    ax.grid(alpha=0.3, axis="x")


def plot_fleet(fleet, out: Path) -> Path:
    """Write a PNG: paths over the current field with obstacles and shells, and convergence;
    for a fleet also the rendezvous search region and an arrival timeline; in 3D the depth."""
    from coordinator.planning.planners import Algorithm
    world = fleet.world
    joint = fleet.joint_fitness is not None
    wanted = (("timeline", len(fleet.plans) > 1), ("depth", world.dims == 3))
    extra = [name for name, shown in wanted if shown]
    fig = plt.figure(figsize=(13, 6 if not extra else 3.6 * (len(extra) + 1)))
    grid = fig.add_gridspec(len(extra) + 1, 2, width_ratios=[1.35, 1])
    ax = fig.add_subplot(grid[:, 0])
    cx = fig.add_subplot(grid[0, 1])
    colours = plt.cm.tab10(np.arange(len(fleet.plans)) % 10)
    for row, name in enumerate(extra, start=1):
        panel = fig.add_subplot(grid[row, 1])
        if name == "timeline":
            draw_timeline(panel, fleet, colours)
        else:
            for (vid, plan), colour in zip(fleet.plans.items(), colours, strict=False):
                steps = np.linalg.norm(np.diff(plan.path, axis=0), axis=1)
                along = np.concatenate([[0.0], np.cumsum(steps)])
                panel.plot(along / 1e3, -plan.path[:, 2], color=colour, label=vid)
            panel.invert_yaxis()
            panel.set_xlabel("distance along path (km)")
            panel.set_ylabel("depth (m)")
            panel.set_title("depth profile")
            panel.grid(alpha=0.3)
    im = draw_currents(ax, world.currents)
    fig.colorbar(im, ax=ax, shrink=0.8, label="current speed (m/s)")
    arrival = max((p.travel_time for p in fleet.plans.values() if np.isfinite(p.travel_time)),
                  default=0.0)
    draw_obstacles(ax, world, (0.0, arrival / 2, arrival) if len(world.obstacles) else ())
    if joint:
        draw_fleet_shells(ax, fleet)
        draw_search_region(ax, fleet)
        if fleet.history is not None and fleet.history.size:
            cx.plot(np.arange(fleet.history.size), fleet.history, color="k", label="fleet F")
    for (vid, plan), colour in zip(fleet.plans.items(), colours, strict=False):
        if not joint:
            draw_shells(ax, plan.decomposition)
        p = plan.path / 1e3
        label = f"{vid}: {plan.travel_time:,.0f} s" if plan.feasible else f"{vid}: infeasible"
        ax.plot(p[:, 0], p[:, 1], color=colour, lw=2.0, label=label)
        ax.plot(*p[0, :2], "o", color=colour, ms=7)
        if plan.control_points.size:
            ax.plot(plan.control_points[:, 0] / 1e3, plan.control_points[:, 1] / 1e3, "x",
                    color=colour, ms=6)
        if plan.history.size and not joint:
            cx.plot(np.arange(plan.history.size), plan.history, color=colour, label=vid)
    g = fleet.rendezvous_point / 1e3
    ax.plot(g[0], g[1], "*", color="gold", mec="k", ms=16, label="goal / rendezvous")
    ax.set_xlim(world.lower[0] / 1e3, world.upper[0] / 1e3)
    ax.set_ylim(world.lower[1] / 1e3, world.upper[1] / 1e3)
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    spec = fleet.scenario.planner
    ax.set_title(f"{fleet.scenario.name}: {spec.algorithm}"
                 + (f"-{spec.path.decomposition}" if spec.algorithm == Algorithm.QPSO else ""))
    ax.legend(loc="upper left", fontsize=8)
    cx.set_xlabel("iteration")
    cx.set_ylabel("best fitness (s)")
    cx.set_title("convergence")
    cx.grid(alpha=0.3)
    if cx.lines:
        cx.legend(fontsize=8)
    else:
        cx.text(0.5, 0.5, "graph search: no iterations", ha="center", transform=cx.transAxes)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
