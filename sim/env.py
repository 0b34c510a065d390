"""A thin gymnasium shell over GridHome's pure dynamics.

Observation (``Dict``), padded to ``EnvParams.max_size`` so every scene fits one space:

- ``view`` (S, S) uint8: what is seen this step; 0 unseen, 1 floor, 2 wall, 3 + i a fixture of
  class ``MAP_CLASSES[i]``;
- ``objects`` (S, S) uint8: 0 none, 1 + i a visible object of class ``MAP_CLASSES[i]``;
- ``agent`` (3,) int64: x, y, heading index (N, E, S, W);
- ``holding`` Discrete: 0 empty hands, 1 + i holding class ``MAP_CLASSES[i]``.

Action (``MultiDiscrete([len(KINDS), max_objects])``): the kind index into ``dynamics.KINDS`` and
an object slot (index into ``state.objects``; ignored by navigation). A slot past the objects of
the scene is a legal action that fails. ``step`` also accepts a ``LowAction`` directly.
``info`` carries the rich ``Observation`` (for ``MapAccumulator``), the action result, the goal
conditions and the episode. Reward is the change in the satisfied fraction of goal conditions,
so a solved episode sums to 1. ``terminated``: goal met or 10 failures; ``truncated``: 1000 steps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from thinkbot.sim.capabilities import MAP_CLASSES
from thinkbot.sim.dynamics import KINDS, MAX_FAILURES, MAX_STEPS, LowAction, step
from thinkbot.sim.perception import NoiseParams, Observation, observe
from thinkbot.sim.splits import SPLITS, Episode, make_episode
from thinkbot.sim.tasks import goal_conditions
from thinkbot.sim.world import HEADINGS, State

_CODE = {c: i for i, c in enumerate(MAP_CLASSES)}


@dataclass(frozen=True)
class EnvParams:
    """How a GridHomeEnv draws and presents its episodes.

    ``split``/``hard``/``task_type`` pick the episode stream; ``reset(seed=k)`` plays episode k
    of it, a plain ``reset()`` the next one after the last. ``noise`` turns on seeded detection
    noise. ``max_size`` pads observations (scenes are at most 40x40 cells).
    """

    split: str = "train"
    hard: bool = False
    task_type: str | None = None
    first_index: int = 0
    max_size: int = 40
    max_objects: int = 96
    noise: NoiseParams | None = None
    render_cell_px: int = 12

    def __post_init__(self) -> None:
        if self.split not in SPLITS:
            raise ValueError(f"unknown split {self.split!r}")
        if self.max_size < 10 or self.max_objects < 1:
            raise ValueError("max_size must be >= 10 and max_objects >= 1")


class GridHomeEnv(gym.Env[dict[str, Any], np.ndarray]):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium's API)

    def __init__(self, params: EnvParams | None = None, render_mode: str | None = None) -> None:
        self.params = params or EnvParams()
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unsupported render_mode {render_mode!r}")
        self.render_mode = render_mode
        s = self.params.max_size
        n = len(MAP_CLASSES)
        self.observation_space = spaces.Dict(
            {
                "view": spaces.Box(0, 3 + n, shape=(s, s), dtype=np.uint8),
                "objects": spaces.Box(0, 1 + n, shape=(s, s), dtype=np.uint8),
                "agent": spaces.Box(0, max(s - 1, 3), shape=(3,), dtype=np.int64),
                "holding": spaces.Discrete(n + 1),
            }
        )
        self.action_space = spaces.MultiDiscrete([len(KINDS), self.params.max_objects])
        self._next_index = self.params.first_index
        self.episode: Episode | None = None
        self.state: State | None = None
        self._sat = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """``seed`` (or ``options["index"]``) selects the episode; otherwise the next one."""
        super().reset(seed=seed)
        options = options or {}
        if "episode" in options:
            ep = options["episode"]
            if not isinstance(ep, Episode):
                raise TypeError("options['episode'] must be a thinkbot.sim.splits.Episode")
        else:
            index = options.get("index", seed if seed is not None else self._next_index)
            if not isinstance(index, int) or index < 0:
                raise ValueError(f"episode index must be a non-negative int, got {index!r}")
            p = self.params
            ep = make_episode(p.split, index, p.hard, p.task_type)
            self._next_index = index + 1
        if len(ep.state.objects) > self.params.max_objects:
            raise ValueError(f"{ep.id} has {len(ep.state.objects)} objects > max_objects")
        if max(ep.state.scene.width, ep.state.scene.height) > self.params.max_size:
            raise ValueError(f"{ep.id} is larger than max_size {self.params.max_size}")
        self.episode = ep
        self.state = ep.state
        self._sat = goal_conditions(self.state, ep.task)[0]
        obs = observe(self.state, self.params.noise)
        return self._encode(obs), self._info(obs, True, "")

    def step(
        self, action: np.ndarray | LowAction | Any
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self.state is None or self.episode is None:
            raise RuntimeError("call reset() before step()")
        if isinstance(action, LowAction):
            low = action
        else:
            kind_i, slot = (int(v) for v in np.asarray(action).reshape(-1)[:2])
            if not 0 <= kind_i < len(KINDS):
                raise ValueError(f"action kind index {kind_i} outside 0..{len(KINDS) - 1}")
            kind = KINDS[kind_i]
            if kind in ("MoveAhead", "RotateLeft", "RotateRight"):
                low = LowAction(kind)
            elif 0 <= slot < len(self.state.objects):
                low = LowAction(kind, self.state.objects[slot].id)
            else:
                # A valid point of the action space that names no object: a failed action.
                s = self.state
                self.state = replace(s, step=s.step + 1, failures=s.failures + 1)
                return self._after(f"no object in slot {slot}", False)
        self.state, res = step(self.state, low)
        return self._after(res.message, res.success)

    def _after(
        self, message: str, success: bool
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self.state is None or self.episode is None:
            raise RuntimeError("no episode")
        sat, total = goal_conditions(self.state, self.episode.task)
        reward = (sat - self._sat) / total
        self._sat = sat
        terminated = sat == total or self.state.failures >= MAX_FAILURES
        truncated = not terminated and self.state.step >= MAX_STEPS
        obs = observe(self.state, self.params.noise)
        info = self._info(obs, success, message, (sat, total))
        return self._encode(obs), float(reward), terminated, truncated, info

    def _info(
        self, obs: Observation, success: bool, message: str, gc: tuple[int, int] | None = None
    ) -> dict[str, Any]:
        if self.state is None or self.episode is None:
            raise RuntimeError("no episode")
        sat, total = gc if gc is not None else goal_conditions(self.state, self.episode.task)
        return {
            "observation": obs,
            "action_success": success,
            "message": message,
            "goal_conditions": (sat, total),
            "success": sat == total,
            "episode_id": self.episode.id,
            "steps": self.state.step,
            "failures": self.state.failures,
        }

    def _encode(self, obs: Observation) -> dict[str, Any]:
        if self.state is None:
            raise RuntimeError("no state")
        scene = self.state.scene
        key = ("env-view", obs.pose.x, obs.pose.y, obs.pose.heading, self.params.max_size)
        view = scene.cache.get(key)
        if view is None:
            view = np.zeros((self.params.max_size, self.params.max_size), dtype=np.uint8)
            for c in obs.cells:
                view[c.y, c.x] = (
                    1 if c.kind == "floor" else 2 if c.kind == "wall" else 3 + _CODE[c.cls or ""]
                )
            view.setflags(write=False)
            scene.cache[key] = view
        objects = np.zeros(view.shape, dtype=np.uint8)
        for o in obs.objects:
            if o.parent is not None:
                objects[o.y, o.x] = 1 + _CODE[o.cls]
        held = 0 if obs.holding_cls is None else 1 + _CODE[obs.holding_cls]
        agent = np.array([obs.pose.x, obs.pose.y, HEADINGS.index(obs.pose.heading)], dtype=np.int64)
        # A fresh copy each step: callers may keep or modify what they are given.
        return {"view": view.copy(), "objects": objects, "agent": agent, "holding": held}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.state is None:
            return None
        from thinkbot.sim.render import render_state

        return np.asarray(render_state(self.state, cell_px=self.params.render_cell_px))
