"""``socialnav demo``: the model on hand-placed scenes, drawn like the paper's Fig. 3 and 4."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from costmap.evaluate import check_path, plan_scene
from costmap.model import load_model
from costmap.scenes import Scene
from socialnav.figures import draw_scene

__all__ = ["DEMO_SCENES", "run_demo"]


def _queue(goal: tuple[float, float], direction_deg: float, n: int) -> tuple[np.ndarray, ...]:
    """A slightly irregular queue of n people behind ``goal``, extending towards ``direction``."""
    a = np.deg2rad(direction_deg)
    u = np.array([np.cos(a), np.sin(a)])
    v = np.array([-u[1], u[0]])
    s = 0.9 + np.cumsum(np.r_[0.0, np.tile([1.0, 0.8, 1.2], n)[: n - 1]])
    lateral = np.tile([0.0, 0.2, -0.15, 0.1], n)[:n]
    return np.asarray(goal, dtype=float), np.asarray(goal) + s[:, None] * u + lateral[:, None] * v


def _group(center: tuple[float, float], n: int, radius: float, phase: float) -> np.ndarray:
    ang = phase + 2 * np.pi * np.arange(n) / n
    return np.asarray(center) + radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _scenes() -> dict[str, tuple[str, Scene]]:
    out: dict[str, tuple[str, Scene]] = {}
    for key, title, goal, direction in (
        ("queue_front", "queue approached from the front", (4.0, 0.5), 0.0),
        ("queue_side", "queue approached from the side", (-3.0, 4.0), 10.0),
        ("queue_back", "queue approached from the back", (9.0, 1.0), 180.0),
    ):
        g, people = _queue(goal, direction, 6)
        out[key] = (title, Scene(people, g, tuple(range(len(people)))))
    groups = [
        _group((3.5, 0.5), 4, 0.8, 0.3),
        _group((-4.0, 5.0), 3, 0.7, 1.0),
        _group((2.0, -6.0), 2, 0.6, 0.4),
    ]
    people = np.vstack(groups)
    sizes = np.cumsum([0, *[len(g) for g in groups]])
    out["groups"] = (
        "groups talking between the robot and the goal",
        Scene(
            people,
            np.array([8.0, 1.0]),
            groups=tuple(tuple(range(sizes[i], sizes[i + 1])) for i in range(len(groups))),
        ),
    )
    g, queue = _queue((6.0, 6.0), 100.0, 5)
    grp = _group((3.0, 3.5), 3, 0.75, 0.2)
    passer = np.array([[-6.0, -3.0]])
    people = np.vstack([queue, grp, passer])
    out["mixed"] = (
        "a queue, a group in the way and a passer-by",
        Scene(people, g, tuple(range(5)), ((5, 6, 7),)),
    )
    return out


DEMO_SCENES = _scenes()


def run_demo(out_dir: Path) -> list[Path]:
    """Write one PNG per demo scene into ``out_dir`` and print what each shows."""
    model = load_model()
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    print(f"model: {model.arch} ({model.meta.get('command', 'unknown command')})")
    for key, (title, scene) in DEMO_SCENES.items():
        cost = model.predict(scene.people, scene.goal)
        social = plan_scene(cost, scene)
        plain = plan_scene(np.zeros_like(cost), scene)
        verdicts = (check_path(social, scene), check_path(plain, scene))
        png = draw_scene(
            out_dir / f"{key}.png",
            scene.people,
            scene.goal,
            cost,
            social,
            plain,
            title,
            verdicts=verdicts,
        )
        written.append(png)
        print(
            f"{png}: {title}: with social map "
            f"{verdicts[0] or 'follows the norms'}; without: {verdicts[1] or 'follows the norms'}"
        )
    return written
