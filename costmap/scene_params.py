"""The parameters of the scene generators (``costmap.generators``) and the tables built from them:
the test sets (``TEST_SETS``: stored in ``costmap/testsets/``, a test checks they match the
generator), their groups for ``socialnav eval --set``, and the training mixtures."""

from __future__ import annotations

from dataclasses import dataclass, field

from costmap.scenes import LabelConfig

__all__ = [
    "DEFAULT_MIXTURE",
    "MIXTURES",
    "SET_GROUPS",
    "TEST_SETS",
    "GroupParams",
    "QueueParams",
    "SceneParams",
]


@dataclass(frozen=True)
class QueueParams:
    """A queue behind the goal.

    Attributes:
        n_people: inclusive range of queued people.
        spacing: range of the distance between neighbours, and from the goal to the first [m].
        lateral: maximal deviation of each person from the queue's axis, to each side [m].
        bend: range of the sideways drift of a curved queue's axis, 10 m along it [m]; the axis
            is then a circular arc (smooth, one way, to either side), ``(0, 0)`` is straight.
        bend_at_tail: the earlier curved queues (the shipped weights' training): a sideways
            drift of at most ``bend[1]`` at the tail whatever the queue's length, growing with
            the square of the distance along the axis.
    """

    n_people: tuple[int, int] = (2, 15)
    spacing: tuple[float, float] = (0.5, 1.5)
    lateral: float = 0.5
    bend: tuple[float, float] = (0.0, 0.0)
    bend_at_tail: bool = False


@dataclass(frozen=True)
class GroupParams:
    """Groups talking in F-formations around a shared centre.

    Attributes:
        n_groups: inclusive range of groups per scene.
        n_people: inclusive range of members per group.
        neighbour_gap: range of the distance between neighbouring members [m].
    """

    n_groups: tuple[int, int] = (1, 5)
    n_people: tuple[int, int] = (2, 7)
    neighbour_gap: tuple[float, float] = (0.7, 1.5)


@dataclass(frozen=True)
class SceneParams:
    """What a scene holds and where things may stand.

    Attributes:
        queue: the queue, or None.
        groups: the groups, or None.
        goal: whether the scene has a goal (a queue always has one).
        goal_crosses_group: put the goal so that the straight line from the robot crosses the
            middle half of a group.
        baseline_crosses_group: also demand that the planner with no social map crosses that
            group (8-connected shortest paths need not follow the straight line).
        passers_by: inclusive range of isolated people (never labelled).
        min_goal_distance: least distance of the goal from the robot [m].
        goal_group_clearance: least distance from the goal to any group's hull [m].
        group_near_goal: when set, the first group's hull is at most this far from the goal [m]
            (beside the head of a queue, where the U is closed); the other clearances still hold.
        group_near_tail: when set (with a queue), the first group's hull is at most this far
            from the last queued person [m]; with ``group_near_goal`` too, head or tail by chance.
        goal_near_group: with groups and no queue, the goal is put this far (range, [m]) from
            the hull of one of the groups, on any side (a group beside the goal).
        passer_gap: least distance of a passer-by from anyone else, the goal and the queue's line
            and approach [m]: farther than a queue's largest gap, so it never reads as queued.
        passer_path_gap: least distance of a passer-by from the straight line robot → goal [m].
        edge_margin: least distance of people and goal from the grid's edge [m].
        robot_clearance: least distance from the robot to any queue or group label [m].
        label: label shapes (used to keep scenes from overlapping).
    """

    queue: QueueParams | None = None
    groups: GroupParams | None = None
    goal: bool = True
    goal_crosses_group: bool = False
    baseline_crosses_group: bool = False
    passers_by: tuple[int, int] = (0, 0)
    min_goal_distance: float = 3.0
    goal_group_clearance: float = 1.3
    group_near_goal: float | None = None
    group_near_tail: float | None = None
    goal_near_group: tuple[float, float] | None = None
    passer_gap: float = 3.5
    passer_path_gap: float = 0.0
    edge_margin: float = 1.0
    robot_clearance: float = 0.6
    label: LabelConfig = field(default_factory=LabelConfig)


TEST_SETS: dict[str, tuple[SceneParams, int, int]] = {
    # name: (parameters, number of scenes, seed) — the paper's Table 1, then past its limits
    "queue": (SceneParams(queue=QueueParams(n_people=(2, 15))), 400, 1001),
    "groups": (
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 7)),
            goal_crosses_group=True,
            baseline_crosses_group=True,
        ),
        300,
        1002,
    ),
    "mixed": (
        SceneParams(
            queue=QueueParams(n_people=(2, 9)), groups=GroupParams(n_groups=(1, 3), n_people=(2, 4))
        ),
        300,
        1003,
    ),
    # sparse queues: people keep 1.5–3 m apart (the paper's queues fail at ≈ 3 m)
    "spacing-1.5-2.0": (
        SceneParams(queue=QueueParams(n_people=(2, 8), spacing=(1.5, 2.0))),
        200,
        1011,
    ),
    "spacing-2.0-2.5": (
        SceneParams(queue=QueueParams(n_people=(2, 7), spacing=(2.0, 2.5))),
        200,
        1012,
    ),
    "spacing-2.5-3.0": (
        SceneParams(queue=QueueParams(n_people=(2, 6), spacing=(2.5, 3.0))),
        200,
        1013,
    ),
    # queues along a curved counter or wall: the line drifts 0.5–2.5 m sideways over 10 m
    "curved": (
        SceneParams(queue=QueueParams(n_people=(3, 12), lateral=0.3, bend=(0.5, 2.5))),
        200,
        1014,
    ),
    # the goal 0.45–1 m from a group (the paper: "groups near the goal mistaken for a queue")
    "goal-groups": (
        SceneParams(
            groups=GroupParams(n_groups=(1, 4), n_people=(2, 5)), goal_near_group=(0.45, 1.0)
        ),
        200,
        1015,
    ),
    # a group within 2.5 m of the queue's head or of its last person
    "queue-groups": (
        SceneParams(
            queue=QueueParams(n_people=(2, 9)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 4)),
            group_near_goal=2.5,
            group_near_tail=2.5,
            goal_group_clearance=1.0,
        ),
        200,
        1016,
    ),
    # a goal alone, with 0–5 people passing by (at least 0.8 m off the straight line to it)
    "passers-by": (SceneParams(passers_by=(0, 5), passer_path_gap=0.8), 400, 1017),
}

#: Named selections of test sets (``socialnav eval --set``).
SET_GROUPS: dict[str, tuple[str, ...]] = {
    "paper": ("queue", "groups", "mixed"),
    "sparse": ("spacing-1.5-2.0", "spacing-2.0-2.5", "spacing-2.5-3.0"),
    "all-limits": (
        "spacing-1.5-2.0",
        "spacing-2.0-2.5",
        "spacing-2.5-3.0",
        "curved",
        "goal-groups",
        "queue-groups",
        "passers-by",
    ),
}
SET_GROUPS["all"] = SET_GROUPS["paper"] + SET_GROUPS["all-limits"]


# The paper's mixture (``--mixture paper``; the weights before the limits'): the test families with
# wider ranges and distractors (passers-by 2.5 m clear, curved queues drifting at most 1.2 m at
# their tail).
_PAPER: tuple[tuple[float, SceneParams], ...] = (
    (
        0.22,
        SceneParams(
            queue=QueueParams(n_people=(1, 15)),
            passers_by=(0, 3),
            passer_gap=2.5,
            min_goal_distance=1.5,
        ),
    ),
    (
        0.10,
        SceneParams(
            queue=QueueParams(
                n_people=(2, 12),
                spacing=(0.5, 2.2),
                lateral=0.6,
                bend=(0.0, 1.2),
                bend_at_tail=True,
            ),
            passers_by=(0, 2),
            passer_gap=2.5,
            min_goal_distance=1.5,
        ),
    ),
    (
        0.18,
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 7)),
            goal_crosses_group=True,
            passers_by=(0, 3),
            passer_gap=2.5,
            goal_group_clearance=1.0,
        ),
    ),
    (
        0.20,
        SceneParams(
            queue=QueueParams(n_people=(1, 10)),
            groups=GroupParams(n_groups=(1, 4), n_people=(2, 7)),
            passers_by=(0, 2),
            passer_gap=2.5,
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
        ),
    ),
    (
        # a group beside the head of the queue, where the U is closed; goals up to the grid's edge
        0.15,
        SceneParams(
            queue=QueueParams(n_people=(1, 10)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(0, 2),
            passer_gap=2.5,
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
            group_near_goal=3.0,
            edge_margin=0.6,
        ),
    ),
    (0.05, SceneParams(passers_by=(0, 4), passer_gap=2.5, min_goal_distance=1.0)),
    (
        0.05,
        SceneParams(
            groups=GroupParams(n_groups=(0, 3), n_people=(2, 7)),
            goal=False,
            passers_by=(1, 4),
            passer_gap=2.5,
        ),
    ),
    (
        0.05,
        SceneParams(
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(1, 5),
            passer_gap=2.5,
            goal_group_clearance=1.0,
            min_goal_distance=1.5,
        ),
    ),
)


# The mixture for the limits (weights in %; the shipped weights): the paper's families with
# sparse and curved queues, groups by the goal and by a queue's tail added (costmap/MODEL.md).
_LIMITS: tuple[tuple[float, SceneParams], ...] = (
    (
        # the paper's queues
        12,
        SceneParams(queue=QueueParams(n_people=(1, 15)), passers_by=(0, 3), min_goal_distance=1.5),
    ),
    (
        # short queues (1-3) alone: two people in line at the goal are a queue, not a pair
        5,
        SceneParams(queue=QueueParams(n_people=(1, 3)), passers_by=(0, 2), min_goal_distance=1.5),
    ),
    (
        # short queues (1-4) with small groups by the head: the shape of a pair or a trio at the
        # goal decides queue or group
        6,
        SceneParams(
            queue=QueueParams(n_people=(1, 4), spacing=(0.5, 2.0)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 3)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
            group_near_goal=3.0,
        ),
    ),
    (
        # sparse queues: gaps up to 3 m are one queue (passers-by keep 3.5 m from everyone)
        7,
        SceneParams(
            queue=QueueParams(n_people=(2, 9), spacing=(1.4, 3.0), lateral=0.5),
            passers_by=(0, 2),
            min_goal_distance=1.5,
        ),
    ),
    (
        # curved queues, drifting up to 3 m sideways over 10 m, a little wider
        5,
        SceneParams(
            queue=QueueParams(n_people=(2, 14), spacing=(0.5, 2.2), lateral=0.4, bend=(0.0, 3.0)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
        ),
    ),
    (
        # groups, the goal behind one of them
        15,
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 7)),
            goal_crosses_group=True,
            passers_by=(0, 3),
            goal_group_clearance=1.0,
        ),
    ),
    (
        # pairs talking, the goal behind one of them: a pair in line with the goal beyond 1 m
        # is a group, not a queue of two
        5,
        SceneParams(
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 2)),
            goal_crosses_group=True,
            passers_by=(0, 2),
            goal_group_clearance=1.0,
        ),
    ),
    (
        # groups, the goal right beside one of them (not a queue)
        6,
        SceneParams(
            groups=GroupParams(n_groups=(1, 5), n_people=(2, 6)),
            goal_near_group=(0.4, 1.2),
            passers_by=(0, 2),
            min_goal_distance=1.5,
        ),
    ),
    (
        # queues and groups anywhere
        12,
        SceneParams(
            queue=QueueParams(n_people=(1, 10), spacing=(0.5, 2.0)),
            groups=GroupParams(n_groups=(1, 4), n_people=(2, 7)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
        ),
    ),
    (
        # a group beside the head (where the U is closed) or the tail of the queue; goals up to
        # the grid's edge
        22,
        SceneParams(
            queue=QueueParams(n_people=(1, 10), spacing=(0.5, 2.5), bend=(0.0, 1.5)),
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(0, 2),
            min_goal_distance=1.5,
            goal_group_clearance=1.0,
            group_near_goal=3.0,
            group_near_tail=3.0,
            edge_margin=0.6,
        ),
    ),
    (2, SceneParams(passers_by=(0, 5), min_goal_distance=1.0)),
    (
        2,
        SceneParams(
            groups=GroupParams(n_groups=(0, 3), n_people=(2, 7)), goal=False, passers_by=(1, 4)
        ),
    ),
    (
        1,
        SceneParams(
            groups=GroupParams(n_groups=(1, 3), n_people=(2, 5)),
            passers_by=(1, 5),
            goal_group_clearance=1.0,
            min_goal_distance=1.5,
        ),
    ),
)


#: Training mixtures by name (``socialnav train --mixture``): ``limits`` made the shipped weights.
MIXTURES: dict[str, tuple[tuple[float, SceneParams], ...]] = {"paper": _PAPER, "limits": _LIMITS}

#: The mixture of the shipped weights, the default of ``socialnav train --mixture``.
DEFAULT_MIXTURE = "limits"
