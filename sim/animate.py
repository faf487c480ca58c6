"""Episodes as pictures: an animated GIF of the floor from above, one or more conditions side by
side (matplotlib, Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from costmap.grid import GRID
from sim.episode import ROBOT_RADIUS, Episode
from sim.world import PERSON_RADIUS

__all__ = ["animate"]

COLOURS = {"queue": "tab:blue", "group": "tab:orange", "passer-by": "tab:green"}


def animate(episodes: list[Episode], path: Path, *, every: int = 2, fps: int = 10) -> Path:
    """Write a GIF of recorded ``episodes`` (``run_episode(record=True)``) side by side, one
    frame per ``every`` steps (shown at ``fps``: real time for every = 1). Returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    if not episodes or any(ep.world is None or not ep.steps for ep in episodes):
        msg = "animate: every episode must be recorded (run_episode(..., record=True))"
        raise ValueError(msg)
    fig, axes = plt.subplots(1, len(episodes), figsize=(5.2 * len(episodes), 4.4), squeeze=False)
    n = max(len(ep.steps) for ep in episodes)
    artists = []
    for ax, ep in zip(axes[0], episodes):
        w = ep.world
        assert w is not None
        for a, b in w.walls:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="k", lw=2)
        ax.plot(*w.goal, marker="*", ms=14, color="gold", mec="k", zorder=5)
        lo, hi = w.walls.reshape(-1, 2).min(0) - 0.3, w.walls.reshape(-1, 2).max(0) + 0.3
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        m = ep.metrics
        ax.set_title(
            f"{m.condition}: {'reached its turn' if m.success else 'failed'}"
            + (", cut in" if m.cut_in else "")
            + (", entered a group" if m.group_intrusion else "")
            + (f", {m.collisions} collision(s)" if m.collisions else ""),
            fontsize=10,
        )
        ax.tick_params(labelsize=7)
        half = GRID.extent / 2
        img = ax.imshow(
            np.zeros((GRID.size, GRID.size)),
            extent=(-half, half, -half, half),
            origin="lower",
            cmap="Reds",
            vmin=0,
            vmax=1,
            alpha=0.55,
            zorder=0,
        )
        (path_line,) = ax.plot([], [], color="tab:purple", lw=1.5, zorder=3)
        robot = Circle((0, 0), ROBOT_RADIUS, color="k", zorder=6)
        ax.add_patch(robot)
        (heading,) = ax.plot([], [], color="w", lw=2, zorder=7)
        people = ax.scatter([], [], s=1, zorder=4)
        tracks = ax.scatter([], [], s=30, marker="x", color="tab:red", zorder=5)
        clock = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, va="top")
        artists.append((ep, img, path_line, robot, heading, people, tracks, clock, ax))
    fig.tight_layout()
    scale = (fig.dpi * 4.4 / 14) ** 2  # marker area for a person's disc, about to scale

    def frame(i: int) -> list:
        out = []
        for ep, img, path_line, robot, heading, people, tracks, clock, _ax in artists:
            k = min(i * every, len(ep.steps) - 1)
            s = ep.steps[k]
            cost = next(
                (ep.steps[j]["cost"] for j in range(k, -1, -1) if "cost" in ep.steps[j]), None
            )
            x, y, yaw = s["robot"]
            half = GRID.extent / 2
            if cost is not None:
                img.set_data(cost)
                img.set_extent((x - half, x + half, y - half, y + half))
            p = s["path"] or []
            path_line.set_data([q[0] for q in p], [q[1] for q in p])
            robot.center = (x, y)
            heading.set_data([x, x + 0.3 * np.cos(yaw)], [y, y + 0.3 * np.sin(yaw)])
            if s["people"]:
                people.set_offsets([[q[2], q[3]] for q in s["people"]])
                people.set_color([COLOURS.get(q[1], "grey") for q in s["people"]])
                people.set_sizes([scale * (2 * PERSON_RADIUS) ** 2] * len(s["people"]))
            else:
                people.set_offsets(np.zeros((0, 2)))
            tr = s.get("tracks") or []
            tracks.set_offsets([[q[2], q[3]] for q in tr] if tr else np.zeros((0, 2)))
            clock.set_text(f"t = {s['t']:.1f} s")
            out += [img, path_line, robot, heading, people, tracks, clock]
        return out

    frames = (n + every - 1) // every
    anim = FuncAnimation(fig, frame, frames=frames, blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial.gif")
    anim.save(str(tmp), writer=PillowWriter(fps=fps))
    plt.close(fig)
    tmp.replace(path)
    return path
