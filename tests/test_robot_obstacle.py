"""Obstacles no demonstration saw: the scenes, the teacher told of them, the strokes that the
fine-tune bends out of them, and the runner's methods and counts."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp import CVAEDMP, DMPConfig, box_penetration
from cvae_dmp.model import Box, ModelConfig
from cvae_dmp.robot.adapters import resolve, skill_env
from cvae_dmp.robot.demos import record_many
from cvae_dmp.robot.envs.table import HAND_CLEAR, PickPlaceObstacleEnv, box_across
from cvae_dmp.robot.episodes import Episode, play, read_scenes
from cvae_dmp.robot.runner import (
    ALL_METHODS,
    OBSTACLE_METHODS,
    family_of,
    methods_of,
    run_methods,
)
from cvae_dmp.robot.skills import (
    AVOID_CLEARANCE,
    Skill,
    _box_turned,
    _timed_as,
    obstacle_boxes,
    plan_strokes,
    scene_frame,
    split_strokes,
)
from cvae_dmp.robot.tasks import SPECS, TaskSpec, spec_for
from cvae_dmp.robot.teacher import teacher_policy
from cvae_dmp.robot.workspace import PANDA, PANDA_HAND, Workspace

#: Seeds of the tests: neither the tuning seeds (>= 1000), nor the reported, nor the demos'.
SEEDS = (20000, 20001, 20002)
SCENES = {
    "reach_obstacle": "reach",
    "pick_place_obstacle": "pick_place",
    "panda-pick-place-obstacle": "pick_place",
}


@pytest.fixture(scope="module")
def model() -> CVAEDMP:
    """A small CVAE-DMP on three demonstrations of reach and of pick and place (no box)."""
    strokes = split_strokes(record_many(["reach", "pick_place"], 3, seed=100_000), SPECS)
    dmp = DMPConfig(n_dims=4, n_steps=strokes.n_steps, scaling="upright")
    return CVAEDMP(ModelConfig(epochs=4, augment_per_demo=3), dmp).fit(strokes, progress=False)


@pytest.mark.parametrize("env", list(SCENES))
def test_the_box_stands_across_the_path_clear_of_its_ends(env):
    adapter, task = resolve(env)
    scenes = read_scenes(adapter, task, SEEDS[0], range(20))
    again = read_scenes(adapter, task, SEEDS[0], range(2))
    np.testing.assert_array_equal(scenes[0]["obstacle"], again[0]["obstacle"])
    for scene in scenes:
        centre, half = scene["obstacle"][:3], scene["obstacle"][3:]
        assert 0.04 <= 2 * half[2] <= 0.12 and (half[:2] >= 0.02).all()
        assert centre[2] - half[2] >= -1e-12  # on or above the table
        for point in (scene["goal"], scene["object"], scene["ee"]):
            # no clearance box of the strokes holds a start or an end of the task
            assert (np.abs(point - centre) >= half + AVOID_CLEARANCE).any()
        # in the plane, the box lies on the segment from the path's start to its end
        start = scene["ee"] if env == "reach_obstacle" else scene["object"]
        _assert_hand_clear(start, scene["goal"], centre, half)
        line = scene["goal"][:2] - start[:2]
        offset = centre[:2] - start[:2]
        along = float(offset @ line) / float(line @ line)
        assert 0 < along < 1
        np.testing.assert_allclose(offset, along * line, atol=1e-7)  # float32 observations


@pytest.mark.parametrize("env", list(SCENES))
def test_the_plain_teacher_runs_into_the_box_and_the_told_one_does_not(env):
    adapter, task = resolve(env)
    environment = adapter.make(task)
    try:
        for plain, expect in ((SCENES[env], True), (task, False)):

            class Teacher(Episode):
                def controller(self, policy=plain):
                    return teacher_policy(policy)

            records = [
                play(Teacher(adapter, task, SEEDS[0], i), environment).record for i in (0, 1)
            ]
            assert all(r["collision"] is expect for r in records), (plain, records)
            if not expect:
                assert all(r["success"] for r in records)
    finally:
        environment.close()


def _assert_hand_clear(start, end, centre, half):
    """The Panda hand pointing down, its end effector at ``start`` or ``end``, stays
    HAND_CLEAR from the box (separated along one axis at least, every part)."""
    for point in (start, end):
        for low, high in PANDA_HAND:
            low, high = np.asarray(low), np.asarray(high)
            gap = np.abs(point + (low + high) / 2 - centre) - (high - low) / 2 - half
            assert (gap >= HAND_CLEAR - 1e-6).any(), (point, centre, half, low, high)


def test_box_across_leaves_the_hand_room_at_both_ends_or_draws_none():
    rng = np.random.default_rng(7)
    drawn = 0
    for _ in range(200):
        start, end = (np.append(rng.uniform(-0.15, 0.15, 2), 0.02) for _ in range(2))
        box = box_across(rng, start, end, PickPlaceObstacleEnv)
        if box is None:
            continue
        drawn += 1
        _assert_hand_clear(start, end, box[:3], box[3:])
    assert drawn > 20
    # a path too short for a box between the hand at its two ends
    short = box_across(rng, np.zeros(3), np.array([0.0, 0.2, 0.0]), PickPlaceObstacleEnv)
    assert short is None


def test_each_part_of_the_hand_grows_the_box_to_where_the_end_effector_meets_it():
    rng = np.random.default_rng(3)
    obstacle = np.array([0.1, -0.05, 0.2, 0.02, 0.03, 0.04])
    boxes = obstacle_boxes({"obstacle": obstacle}, PANDA_HAND)
    assert len(boxes) == len(PANDA_HAND)
    points = obstacle[:3] + rng.uniform(-0.25, 0.25, size=(4000, 3))
    for (low, high), box in zip(PANDA_HAND, boxes, strict=True):
        # the part at the end effector overlaps the obstacle (a plain reference) ...
        meets = np.all(
            (points + low < obstacle[:3] + obstacle[3:])
            & (points + high > obstacle[:3] - obstacle[3:]),
            axis=1,
        )
        # ... exactly where the end effector is in the grown box (its margin aside)
        inside = np.all(np.abs(points - box.centre) < box.half_extents, axis=1)
        np.testing.assert_array_equal(inside, meets)
        assert box.margin == AVOID_CLEARANCE
    on_table = {"obstacle": np.array([0.1, 0.0, 0.03, 0.02, 0.03, 0.03])}
    standing = obstacle_boxes(on_table, PANDA_HAND)
    for (low, _), box in zip(PANDA_HAND, standing, strict=True):
        # the part's bottom comes down on the box's top; under it there is no way through
        assert box.centre[2] + box.half_extents[2] == pytest.approx(0.06 - low[2], abs=1e-12)
        assert box.centre[2] - box.half_extents[2] == pytest.approx(-1.0, abs=1e-12)
    assert PANDA.hand == PANDA_HAND
    with pytest.raises(ValueError, match="hand"):
        Workspace(base=(0.0, 0.0), reach=1.0, hand=(((0.0, 0.0, 0.1), (0.0, 0.0, 0.0)),))


def test_a_tuned_stroke_keeps_its_path_and_is_timed_as_the_untuned_one():
    t = np.linspace(0.0, 1.0, 60)
    start, end = np.array([0.1, -0.2, 0.05, 1.0]), np.array([-0.3, 0.1, 0.25, 1.0])
    untuned = np.column_stack([t**2, np.sin(5 * t), t**3, np.zeros_like(t)])  # its own pace
    path = start + np.sqrt(t)[:, None] * (end - start)  # a straight path, another pace
    timed = _timed_as(path, untuned)
    steps = np.linalg.norm(np.diff(untuned[:, :3], axis=0), axis=1)
    fraction = np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()
    np.testing.assert_allclose(timed, start + fraction[:, None] * (end - start), atol=1e-12)


def test_a_box_that_holds_a_strokes_end_leaves_the_plan_untuned_and_not_clear(model):
    adapter, task = resolve("reach_obstacle")
    skill = Skill.learn(model.demonstrations, spec_for(adapter.skill_task(task)))
    scene = dict(read_scenes(adapter, task, SEEDS[1], range(1))[0])
    scene["obstacle"] = np.concatenate([scene["goal"], [0.02, 0.02, 0.02]])  # on the goal
    plan = plan_strokes("model", skill, [scene], model, PANDA_HAND)
    unaware = plan_strokes("model-unaware", skill, [scene], model)
    assert plan.clear.tolist() == [False]
    np.testing.assert_array_equal(plan.strokes[0], unaware.strokes[0])


def test_a_box_on_the_table_reaches_below_it_and_a_held_one_does_not():
    standing = obstacle_boxes({"obstacle": np.array([0.1, 0.0, 0.03, 0.02, 0.03, 0.03])})[0]
    assert standing.margin == AVOID_CLEARANCE
    assert standing.centre[2] + standing.half_extents[2] == pytest.approx(0.06, abs=1e-15)
    assert standing.centre[2] - standing.half_extents[2] == pytest.approx(-1.0, abs=1e-15)
    held = obstacle_boxes({"obstacle": np.array([0.1, 0.0, 0.1, 0.02, 0.03, 0.03])})[0]
    assert held.centre == (0.1, 0.0, 0.1) and held.half_extents == (0.02, 0.03, 0.03)
    assert obstacle_boxes({"ee": np.zeros(3)}) == []


@pytest.mark.parametrize("env", list(SCENES))
def test_the_model_bends_its_strokes_out_of_the_box(model, env):
    adapter, task = resolve(env)
    skill = Skill.learn(model.demonstrations, spec_for(adapter.skill_task(task)))
    scenes = read_scenes(adapter, task, SEEDS[1], range(3))
    unaware = plan_strokes("model-unaware", skill, scenes, model)
    tuned = plan_strokes("model", skill, scenes, model)
    lines = plan_strokes("straight-line-via", skill, scenes, model)
    entered = 0
    for i, scene in enumerate(scenes):
        box = obstacle_boxes(scene)[0]
        grown = [[h + box.margin for h in box.half_extents]]
        for plain, bent, line in zip(unaware.strokes, tuned.strokes, lines.strokes, strict=True):
            # every stroke keeps its start and its end: the chain holds
            for stroke in (bent, line):
                np.testing.assert_allclose(stroke[i, [0, -1]], plain[i, [0, -1]], atol=1e-6)
            before = box_penetration(plain[i], [box.centre], grown).max()
            after = box_penetration(bent[i], [box.centre], grown).max()
            if before <= model.config.finetune_tolerance:  # clear of it: left as it was
                np.testing.assert_array_equal(bent[i], plain[i])
                continue
            entered += 1
            assert after < before
            if tuned.clear[i]:  # the plan says whether the fine-tune got out of the box
                assert after <= model.config.finetune_tolerance
    assert entered  # the box is in the way of the unaware strokes
    assert unaware.clear is None and tuned.clear.shape == (3,)


def test_obstacle_scenes_play_the_plain_tasks_skills_and_count_collisions(model):
    assert skill_env("pick_place_obstacle") == "pick_place"
    assert family_of("reach_obstacle") == "table"
    assert methods_of("reach_obstacle") == ALL_METHODS + OBSTACLE_METHODS
    assert methods_of("reach") == ALL_METHODS
    results = run_methods(
        "reach_obstacle", ["model-unaware", "scripted"], 2, SEEDS[2], model, workers=1
    )
    unaware, told = results["model-unaware"], results["scripted"]
    assert unaware["collisions"] == sum(r["collision"] for r in unaware["episodes"])
    assert told["collisions"] == 0 and told["clear_success_rate"] == told["success_rate"]
    assert unaware["clear_success_rate"] <= unaware["success_rate"]


@pytest.mark.parametrize("heading", [0.0, 0.4, -1.2, np.pi / 2, 2.8])
def test_a_box_in_a_turned_spec_frame_holds_the_grown_world_box(heading):
    # strokes planned in a spec frame turned about the vertical keep out of the axis-aligned
    # box that holds the world box grown by its margin: every corner of it lies inside,
    # and a frame without a turn keeps the box as it is
    box = Box((0.4, -0.1, 0.05), (0.03, 0.05, 0.04), 0.02)
    entries = {"object": np.zeros(3), "goal": np.array([np.cos(heading), np.sin(heading), 0.0])}
    frame = scene_frame(entries, TaskSpec("t", axis=("object", "goal")))
    turned = _box_turned(box, frame.T)
    assert turned.margin == box.margin
    grown = np.array(box.half_extents) + box.margin
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = (np.array(box.centre) + signs * grown) @ frame  # F^T p, row-wise
    reach = np.array(turned.half_extents) + turned.margin
    assert (np.abs(corners - np.array(turned.centre)) <= reach + 1e-12).all()
    # the bound is tight: some corner meets each face
    np.testing.assert_allclose(np.abs(corners - np.array(turned.centre)).max(0), reach)
    if heading == 0.0:
        np.testing.assert_allclose(turned.half_extents, box.half_extents)
        np.testing.assert_allclose(turned.centre, box.centre)
