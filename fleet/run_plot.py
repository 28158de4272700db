"""Pictures of recorded runs: tracks over the current, obstacles at their times, the
rendezvous point and an arrival timeline per vehicle; two runs side by side."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from fleet.analysis import RunLog
from fleet.plot import draw_currents
from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS
from sim_ocean.wire import current_grid


def _draw_run(ax_map, ax_time, run: RunLog, figures: dict) -> None:
    if run.forecast is not None:
        draw_currents(ax_map, current_grid(run.forecast))
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    if run.obstacles:
        picks = sorted({0, len(run.obstacles) // 2, len(run.obstacles) - 1})
        for j, k in enumerate(picks):
            _, rep = run.obstacles[k]
            for c, s in zip(rep.positions, rep.sigmas, strict=False):
                ax_map.add_patch(Circle((c[0] / 1e3, c[1] / 1e3), KEEP_OUT_SIGMAS * s / 1e3,
                                        fill=False, ec="tab:red", lw=1.0,
                                        ls="-" if j == 0 else "--", alpha=1.0 - 0.25 * j))
    for i, (vid, track) in enumerate(sorted(run.nav.items())):
        pts = np.array([p for _, p in track])
        c = colours[i % 10]
        ax_map.plot(pts[:, 0] / 1e3, pts[:, 1] / 1e3, color=c, lw=1.4, label=vid)
        ax_map.plot(pts[0, 0] / 1e3, pts[0, 1] / 1e3, "o", color=c, ms=5)
        v = figures["vehicles"].get(vid, {})
        dep = v.get("departure_s") or 0.0
        arr = v.get("arrival_s")
        end = arr if arr is not None else figures["sim_seconds"]
        ax_time.barh(i, (end - dep) / 3600, left=dep / 3600, color=c, alpha=0.8)
        if v.get("planned_arrival_s"):
            ax_time.plot([v["planned_arrival_s"] / 3600] * 2, [i - 0.4, i + 0.4], "k--", lw=1)
    if figures.get("rendezvous_point"):
        p = figures["rendezvous_point"]
        ax_map.plot(p[0] / 1e3, p[1] / 1e3, "*", color="gold", mec="k", ms=16, zorder=5)
    ax_map.set_xlabel("x (km)")
    ax_map.set_ylabel("y (km)")
    ax_map.legend(loc="upper right", fontsize=7)
    title = f"{figures.get('scenario')}: " + ("all met" if figures["all_met"] else "NOT all met")
    if figures.get("S") is not None:
        title += f", S = {figures['S']:.0f} s ({100 * figures['S_over_M']:.2f} % of M)"
    ax_map.set_title(title, fontsize=9)
    ax_time.set_yticks(range(len(run.nav)), sorted(run.nav))
    ax_time.set_xlabel("sim time (h): travel, dashed = planned arrival")


def plot_runs(runs: list[tuple[RunLog, dict]], out: Path) -> Path:
    n = len(runs)
    fig, axes = plt.subplots(2, n, figsize=(6.5 * n, 8.5), squeeze=False,
                             gridspec_kw={"height_ratios": [4, 1]})
    for j, (run, figures) in enumerate(runs):
        _draw_run(axes[0, j], axes[1, j], run, figures)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
