"""Obstacles no demonstration saw: the scenes, the teacher told of them, the strokes that the
fine-tune bends out of them, and the runner's methods and counts."""

from __future__ import annotations

import numpy as np
import pytest
from cvae_dmp import CVAEDMP, DMPConfig, box_penetration
from cvae_dmp.model import Box, ModelConfig
from cvae_dmp.robot.adapters import resolve, skill_env
from cvae_dmp.robot.demos import record_many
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
    obstacle_boxes,
    plan_strokes,
    scene_frame,
    split_strokes,
)
from cvae_dmp.robot.tasks import SPECS, TaskSpec, spec_for
from cvae_dmp.robot.teacher import teacher_policy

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
