"""Pictures of social cost maps and planned paths, in the style of the paper's Fig. 3."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from costmap.grid import GRID, GridSpec

__all__ = ["draw_scene"]


def draw_scene(
    out: Path,
    people: np.ndarray,
    goal: np.ndarray | None,
    cost: np.ndarray,
    path_social: np.ndarray | None,
    path_plain: np.ndarray | None,
    title: str,
    spec: GridSpec = GRID,
    verdicts: tuple[str, str] | None = ("", ""),
) -> Path:
    """Write a PNG: the network input and the social cost map with both planned paths.

    Args:
        out: PNG file.
        people: (n, 2) [m], grid frame (robot at the origin).
        goal: (2,) [m] or None.
        cost: (size, size) social cost in [0, 1].
        path_social: (k, 2) path planned with the social map [m], or None.
        path_plain: (k, 2) path planned with people as obstacles only, or None.
        title: figure title.
        verdicts: what the success criteria said of each path ("" = keeps the norms); None
            when there is no ground truth to judge by (a replay).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from costmap.grid import rasterize

    half = spec.extent / 2.0
    ext = (-half, half, -half, half)
    fig = Figure(figsize=(12, 6.2), dpi=100)
    FigureCanvasAgg(fig)
    ax_in, ax_cost = fig.subplots(1, 2)
    grid = rasterize(people, goal, spec)
    rgb = np.ones((spec.size, spec.size, 3))
    rgb[..., 0] -= grid[0]  # people cyan, goal magenta, on white (the paper's input image)
    rgb[..., 1] -= grid[1]
    ax_in.imshow(np.clip(rgb, 0, 1), origin="lower", extent=ext, interpolation="nearest")
    ax_in.set_title("input grid: people (cyan), goal (magenta)")
    im = ax_cost.imshow(
        cost, origin="lower", extent=ext, cmap="magma_r", vmin=0, vmax=1, interpolation="nearest"
    )
    fig.colorbar(im, ax=ax_cost, fraction=0.046, pad=0.04, label="social cost")
    if verdicts is None:
        labels = ("with social map", "without social map")
    else:
        labels = (
            f"with social map{' — ' + verdicts[0] if verdicts[0] else ' — follows the norms'}",
            f"without social map{' — ' + verdicts[1] if verdicts[1] else ' — follows the norms'}",
        )
    for path, style, lab in ((path_social, "-", labels[0]), (path_plain, "--", labels[1])):
        if path is not None:
            ax_cost.plot(
                path[:, 0],
                path[:, 1],
                style,
                lw=2.2,
                color="tab:green" if style == "-" else "tab:red",
                label=lab,
            )
    for ax in (ax_in, ax_cost):
        if len(people):
            ax.plot(people[:, 0], people[:, 1], "o", ms=5, mfc="tab:cyan", mec="k", label="people")
        if goal is not None:
            ax.plot(goal[0], goal[1], "*", ms=14, mfc="magenta", mec="k", label="goal")
        ax.plot(0, 0, "s", ms=8, mfc="tab:blue", mec="k", label="robot")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
    ax_cost.set_title("social cost map and planned paths")
    ax_cost.legend(loc="lower left", fontsize=8, framealpha=0.85)
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out
