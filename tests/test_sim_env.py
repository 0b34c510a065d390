"""The gymnasium shell, noise, rendering: check_env, lock-step determinism, PNG and GIF output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec
from gymnasium.utils.env_checker import check_env
from PIL import Image

from thinkbot.sim.dynamics import step
from thinkbot.sim.env import EnvParams, GridHomeEnv
from thinkbot.sim.perception import CONFUSABLE, NoiseParams, observe
from thinkbot.sim.render import render_state, save_gif
from thinkbot.sim.splits import make_episode


def test_gymnasium_check_env() -> None:
    env = GridHomeEnv(EnvParams(split="valid_unseen"), render_mode="rgb_array")
    # GridHome registers nothing with gymnasium (no import-time side effects), so the env has
    # no spec; one given here lets check_env also build it for every declared render mode
    # (without a spec it warns that it cannot).
    env.spec = EnvSpec(
        "GridHome-v0",
        entry_point="thinkbot.sim.env:GridHomeEnv",
        kwargs={"params": EnvParams(split="valid_unseen")},
    )
    check_env(env, skip_render_check=False)


def test_expert_through_env_earns_reward_one_and_terminates() -> None:
    env = GridHomeEnv(EnvParams(split="test_seen"))
    obs, info = env.reset(seed=4)
    assert env.observation_space.contains(obs) and not info["success"]
    ep = env.episode
    assert ep is not None and ep.id == "test_seen-000004"
    total = 0.0
    for i, a in enumerate(ep.plan.low_actions):
        obs, r, term, trunc, info = env.step(a)
        total += r
        assert info["action_success"], info["message"]
        assert term == (i == len(ep.plan.low_actions) - 1) and not trunc
    assert total == pytest.approx(1.0) and info["success"]
    # The rich observation rides along for the mapper.
    assert info["observation"].pose == env.state.agent


def test_same_seed_lock_step_rollouts_match() -> None:
    a, b = GridHomeEnv(EnvParams()), GridHomeEnv(EnvParams())
    oa, _ = a.reset(seed=11)
    b.reset(seed=11)
    a.action_space.seed(5)
    for _ in range(300):
        act = a.action_space.sample()
        ra, rb = a.step(act), b.step(act.copy())
        for x, y in zip(ra[0].values(), rb[0].values(), strict=True):
            assert np.array_equal(x, y)
        assert ra[1:4] == rb[1:4] and ra[4]["message"] == rb[4]["message"]
        assert a.state == b.state
        if ra[2] or ra[3]:
            a.reset(seed=12)
            b.reset(seed=12)
    # A different episode is a different world.
    oc, _ = GridHomeEnv(EnvParams()).reset(seed=12)
    assert not all(np.array_equal(oa[k], oc[k]) for k in ("view", "objects"))


def test_bad_env_inputs() -> None:
    with pytest.raises(ValueError, match="unknown split"):
        EnvParams(split="dev")
    env = GridHomeEnv(EnvParams())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0, 0]))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="kind index"):
        env.step(np.array([99, 0]))
    _, _, _, _, info = env.step(np.array([3, 95]))  # slot past the objects: a failed action
    assert not info["action_success"] and info["failures"] == 1


def test_noise_is_seeded_and_off_by_default() -> None:
    ep = make_episode("train", 2)
    clean = observe(ep.state)
    assert clean == observe(ep.state)
    noisy = NoiseParams(seed=3, miss_prob=1.0, confuse_prob=0.0)
    seen = observe(ep.state, noisy)
    assert all(o.parent is None for o in seen.objects)  # every pickupable missed, fixtures stay
    half = NoiseParams(seed=3, miss_prob=0.5, confuse_prob=0.5)
    assert observe(ep.state, half) == observe(ep.state, half)
    confused = observe(ep.state, NoiseParams(seed=3, miss_prob=0.0, confuse_prob=1.0))
    truth = {o.id: o.cls for o in clean.objects}
    assert [o.id for o in confused.objects] == [o.id for o in clean.objects]
    for o in confused.objects:
        if o.parent is not None:
            assert o.cls != truth[o.id]
            if truth[o.id] in CONFUSABLE:
                assert o.cls in CONFUSABLE[truth[o.id]]
    with pytest.raises(ValueError):
        NoiseParams(miss_prob=1.5)


def test_render_png_and_gif(tmp_path: Path) -> None:
    ep = make_episode("train", 1)
    h, w = ep.state.scene.height, ep.state.scene.width
    heat = np.zeros((h, w))
    heat[h // 2, w // 2] = 1.0
    img = render_state(ep.state, heatmap=heat, cell_px=10)
    assert img.size == (w * 10, h * 10)
    arr = np.asarray(img)
    assert len(np.unique(arr.reshape(-1, 3), axis=0)) > 8  # walls, floor, fixtures, agent...
    # The heatmap tints its cell magenta.
    cell = arr[(h // 2) * 10 + 5, (w // 2) * 10 + 5]
    assert cell[1] < 100 and cell[0] > 100 and cell[2] > 100
    png = tmp_path / "scene.png"
    img.save(png)
    with Image.open(png) as saved:  # closed: an open file would be a ResourceWarning
        assert png.stat().st_size > 500 and saved.size == img.size
    frames = []
    s = ep.state
    for a in ep.plan.low_actions[:6]:
        s, _ = step(s, a)
        frames.append(render_state(s, cell_px=8))
    gif = save_gif(frames, tmp_path / "ep.gif", fps=5)
    with Image.open(gif) as g:
        assert getattr(g, "n_frames", 1) == len(frames) >= 2
    with pytest.raises(ValueError, match="heatmap shape"):
        render_state(ep.state, heatmap=np.zeros((3, 3)))
