"""Training data from GridHome: ground truth, partial maps along rollouts, determinism."""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest
import torch

from thinkbot.lab.localizer_data import (
    alfred_train_dataset,
    explore_actions,
    make_dataset,
    merge,
    rollout_maps,
    subgoal_text,
    truth_mask,
)
from thinkbot.lab.localizer_train import cooccurrence_init
from thinkbot.models.localizer.common import target_from_text
from thinkbot.models.localizer.evaluate import distance_to_truth_m, score_heatmap, summarize
from thinkbot.sim.mapping import CATEGORIES
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.world import Pose, State
from thinkbot.vocabulary import LOCALIZER_TRAINING_NAMES

KITCHEN = [
    "##########",
    "#CCCC.FF.#",
    "#........#",
    "#..TT....#",
    "#..TT...S#",
    "#........#",
    "##########",
]


def kitchen_state() -> State:
    scene = from_ascii(KITCHEN)
    return build_state(
        scene,
        Pose(1, 5, "N"),
        [Placement("Mug", "CounterTop|1"), Placement("Apple", "Fridge|1")],
    )


def test_truth_covers_the_receptacle_holding_the_object() -> None:
    state = kitchen_state()
    apple = truth_mask(state, "Apple")
    assert {(int(x), int(y)) for y, x in np.argwhere(apple)} == {(6, 1), (7, 1)}  # the fridge
    counter = truth_mask(state, "CounterTop")
    assert counter[1, 1:5].all() and counter.sum() == 4
    assert not truth_mask(state, "Toilet").any()


def test_maps_grow_along_a_rollout_and_never_see_the_closed_fridge_inside() -> None:
    state = kitchen_state()
    snaps: list[np.ndarray] = []
    walk = explore_actions(random.Random(0), 60)
    rollout_maps(state, walk, {0, 30, 60}, lambda s, g, a: snaps.append(g), True)
    explored = [int(g[CATEGORIES.index("explored")].sum()) for g in snaps]
    assert len(snaps) == 3 and explored[0] <= explored[1] <= explored[2]
    assert explored[0] < 10 * 6  # partial at the start
    assert not any(g[CATEGORIES.index("Apple")].any() for g in snaps)


def test_dataset_is_deterministic_and_texts_name_their_target() -> None:
    a = make_dataset("train", 3, seed=7)
    b = make_dataset("train", 3, seed=7)
    assert len(a) > 0 and [e.text for e in a.examples] == [e.text for e in b.examples]
    assert a.categories == list(CATEGORIES)
    for i in range(len(a)):
        grid, _text, truth, _ex = a.item(i)
        assert grid.shape[0] == len(CATEGORIES) and truth.shape == grid.shape[1:]
        assert truth.any()
    named = [target_from_text(e.text) == e.target for e in a.examples]
    assert np.mean(named) > 0.6  # aliases ("counter", "sink") may map to a sibling class


def test_subgoal_texts_vary_their_phrasing() -> None:
    rng = random.Random(0)
    texts = {subgoal_text("PickupObject", "RemoteControl", rng) for _ in range(40)}
    assert len(texts) >= 4
    assert all("remote" in t for t in texts)


def test_scores_hit_within_one_metre() -> None:
    truth = np.zeros((10, 10), dtype=bool)
    truth[2, 2] = True
    assert distance_to_truth_m(6, 2, truth) == 1.0
    heat = np.zeros((10, 10), dtype=np.float32)
    heat[2, 6] = 1.0  # 4 cells = 1 m away: a hit
    heat[9, 9] = 0.5
    near = score_heatmap(heat, truth)
    assert near.top1 and near.top3 and near.dist_m == 1.0
    heat[2, 6] = 0.0
    heat[2, 7] = 0.9  # 1.25 m: a miss
    far = score_heatmap(heat, truth)
    assert not far.top1
    assert summarize([near, far]) == {"top1": 0.5, "top3": 0.5, "mean_dist_m": 1.125, "n": 2}


def test_cooccurrence_starts_the_graph_where_alfred_keeps_things() -> None:
    classes = ["Egg", "Fridge", "CounterTop", "Toilet", "Apple"]
    table = cooccurrence_init(classes)
    assert table.shape == (5, 5)
    assert torch.all(table <= 0) and torch.all(torch.diagonal(table) == 0)
    egg = table[0]
    assert egg[1] > egg[3] and egg[2] > egg[3]  # eggs start in fridges and on counters
    assert egg[3] == pytest.approx(math.log(1e-3))  # never on a toilet in ALFRED train
    # Rows are log shares: the receptacle shares of one class sum to at most 1.
    off = torch.exp(table) * (1 - torch.eye(5))
    assert torch.all(off.sum(1) <= 1 + 1e-5)


def test_merge_keeps_each_example_on_its_own_map() -> None:
    a, b = make_dataset("train", 1, seed=5), make_dataset("train", 1, seed=5, start=1)
    both = merge(a, b)
    assert len(both) == len(a) + len(b)
    for i in (0, len(a), len(both) - 1):
        grid, text, truth, _ = both.item(i)
        src, j = (a, i) if i < len(a) else (b, i - len(a))
        grid0, text0, truth0, _ = src.item(j)
        assert text == text0 and np.array_equal(grid, grid0) and np.array_equal(truth, truth0)


def test_alfred_train_scenes_give_examples_on_their_own_maps(alfred_dir: Path) -> None:
    data = alfred_train_dataset(str(alfred_dir), 3, seed=0)
    assert len(data.snapshots) == 6  # the start turn and one point of the walk, per scene
    assert data.examples and all(e.source == "alfred" for e in data.examples)
    for i in range(len(data)):
        grid, text, truth, ex = data.item(i)
        assert truth.any() and grid.shape[1:] == truth.shape
        assert target_from_text(text) == ex.target or ex.target in LOCALIZER_TRAINING_NAMES
