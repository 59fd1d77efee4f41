"""Task outlines found in the demonstrations (:mod:`cvae_dmp.robot.outline`): on demos made
here with a known outline, and on recorded ones against the hand-written specs."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp.data import Dataset
from cvae_dmp.robot.outline import find_events, infer_specs, spec_of
from cvae_dmp.robot.skills import split_strokes
from cvae_dmp.robot.tasks import SPECS, TaskSpec, Waypoint

#: Samples per synthetic demonstration; its ticks; the sample of each event.
LAST, STEPS = 40, 40.0


def _path(points: list[tuple[int, np.ndarray]], grips: list[tuple[int, float]]) -> np.ndarray:
    """A (LAST + 1, 4) path through ``points`` (sample, xyz), piecewise linear, with the grip
    of ``grips`` (sample from which it holds, value)."""
    samples, places = [s for s, _ in points], np.array([p for _, p in points])
    xyz = np.column_stack([np.interp(np.arange(LAST + 1), samples, places[:, k]) for k in range(3)])
    grip = np.zeros(LAST + 1)
    for start, value in grips:
        grip[start:] = value
    return np.column_stack([xyz, grip])


def _synthetic(n: int = 8, seed: int = 0) -> Dataset:
    """Two tasks with a known outline, ``n`` demos each.

    ``slide``: the hand goes to 3 cm behind the object on its line to the goal (the object
    starts to move at sample 20) and ends 3 cm behind the goal, open throughout: a push.
    ``pick``: the fingers close 1 cm over the object (sample 10), the object leaves as the
    hand is 3 cm over it (sample 20), the hand ends 3 cm over the goal. The goal of ``pick``
    is rigidly 10 cm beside its object, so the two tie as anchors.
    """
    rng = np.random.default_rng(seed)
    names = ("object", "goal", "object_moves", "grip_changes", "steps")
    paths, labels, context = [], [], {name: [] for name in names}
    for label in (0, 1):
        for _ in range(n):
            start = np.array([0.0, 0.0, 0.3])
            obj = np.array([*rng.uniform(0.2, 0.5, 2), 0.02])
            angle = rng.uniform(0, 2 * np.pi)
            if label == 0:
                goal = obj + np.array([0.2 * np.cos(angle), 0.2 * np.sin(angle), 0.0])
                line = (goal - obj) / np.linalg.norm(goal - obj)
                noise = rng.normal(0, 0.001, (2, 3))
                behind = [(20, obj - 0.03 * line + noise[0]), (LAST, goal - 0.03 * line + noise[1])]
                path = _path([(0, start), *behind], [])
                events = (0.5, 1.0)
            else:
                goal = obj + np.array([0.1, 0.0, 0.0])
                up = np.array([0.0, 0.0, 1.0])
                noise = rng.normal(0, 0.001, (3, 3))
                over = [
                    (10, obj + 0.01 * up + noise[0]),
                    (20, obj + 0.03 * up + noise[1]),
                    (LAST, goal + 0.03 * up + noise[2]),
                ]
                path = _path([(0, start), *over], [(11, 1.0)])
                events = (0.5, 10 / LAST)
            paths.append(path)
            labels.append(label)
            for key, value in zip(
                context, (obj, goal, [events[0]], [events[1]], [STEPS]), strict=True
            ):
                context[key].append(np.asarray(value, dtype=np.float64))
    return Dataset(
        np.stack(paths),
        np.array(labels),
        ("slide", "pick"),
        {key: np.stack(values) for key, values in context.items()},
    )


def test_the_outline_of_demos_with_a_known_one():
    specs = infer_specs(_synthetic())
    assert specs["slide"] == TaskSpec(
        "slide", (Waypoint("object", "moves"), Waypoint("goal")), ("object", "goal"), follow=True
    )
    # rotation-invariant offsets: no axis; the tie of the rigid goal goes to the object where
    # the hand meets it, and to the goal at the end
    assert specs["pick"] == TaskSpec(
        "pick", (Waypoint("object", "grip"), Waypoint("object", "moves"), Waypoint("goal"))
    )


def test_the_outline_is_found_again_in_its_strokes():
    demos = _synthetic()
    specs = infer_specs(demos)
    strokes = split_strokes(demos, specs)
    for task in demos.task_names:
        assert spec_of(strokes, task) == specs[task]
    np.testing.assert_array_equal(
        strokes.context["cut"][strokes.labels == strokes.task_index("pick:1")],
        np.tile([10 / LAST, 0.5], (8, 1)),
    )


def _with(data: Dataset, **context: np.ndarray) -> Dataset:
    """``data`` with its context entries replaced (``None`` drops one)."""
    merged = {**data.context, **context}
    kept = {name: values for name, values in merged.items() if values is not None}
    return Dataset(data.trajectories, data.labels, data.task_names, kept)


def test_events_kept_where_most_demos_have_them_and_apart():
    demos = _synthetic()
    assert find_events(demos, "pick") == (("grip", None), ("moves", "object"))
    rows = demos.labels == 1
    late = demos.context["grip_changes"].copy()
    late[np.flatnonzero(rows)[:4]] = 1.0  # half of the demos never close: no grip event
    assert find_events(_with(demos, grip_changes=late), "pick") == (("moves", "object"),)
    close = demos.context["grip_changes"].copy()
    close[rows] = 0.5 - 0.5 / STEPS  # half a tick before the object moves: one event
    assert find_events(_with(demos, grip_changes=close), "pick") == (("grip", None),)


def test_outlines_refuse_demos_they_cannot_read():
    demos = _synthetic()
    with pytest.raises(ValueError, match="context entries"):
        infer_specs(_with(demos, object=None, goal=None))
    with pytest.raises(ValueError, match=r"context entries \['steps'\]"):
        infer_specs(_with(demos, steps=None))
    strokes = split_strokes(demos, infer_specs(demos))
    old = _with(strokes, cut=None)
    with pytest.raises(ValueError, match="record the demonstrations again"):
        spec_of(old, "pick")
    with pytest.raises(ValueError, match="no strokes of task 'push'"):
        spec_of(strokes, "push")


@pytest.fixture(scope="module")
def table_demos() -> Dataset:
    pytest.importorskip("pybullet")
    from cvae_dmp.robot.demos import record_many

    return record_many(["reach", "push", "pick_place"], 10, seed=100_000)


def test_our_tasks_outlines_are_the_hand_written_ones(table_demos):
    specs = infer_specs(table_demos)
    assert specs["reach"] == SPECS["reach"] and specs["push"] == SPECS["push"]
    # pick and place: the same waypoints; its offsets turn with no axis (measured as good)
    assert specs["pick_place"].waypoints == SPECS["pick_place"].waypoints
    assert specs["pick_place"].axis is None and SPECS["pick_place"].axis is not None


def test_mt10_outlines_are_the_hand_written_ones():
    pytest.importorskip("metaworld")
    from cvae_dmp.robot.demos import record_many

    tasks = ("reach-v3", "push-v3", "door-open-v3", "drawer-close-v3", "peg-insert-side-v3")
    specs = infer_specs(record_many(tasks, 3, seed=100_000))
    assert specs == {task: SPECS[task] for task in tasks}
