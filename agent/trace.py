"""Per-episode traces: what the agent saw, asked, was told and did, step by step.

The episode loop calls one ``EpisodeObserver`` (passed in, never global) at the few points
that matter: the start, every ``/complete`` exchange, every ``/localize`` answer, every
low-level action with its result, every note the executor logs, the end of each human step
and the end of the episode. ``TraceRecorder`` turns those calls into one JSON document
(``Trace``) that ``thinkbot view`` plays back and that names why a failed episode failed.

Kept small so hundreds fit in a folder: an action is a few dozen bytes (pose, and only the
objects it changed), heatmaps are stored only at ``/localize`` calls, quantised to uint8 and
base64, and what the agent had explored is one array of "first seen at step" per cell
rather than a mask per step.

The trace records the world's truth (object states, the walls) for the viewer, as the GIF
renderer does; nothing in it flows back into the agent's decisions.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any, NotRequired, TypedDict

import numpy as np

from thinkbot.client.schema import (
    CompleteRequest,
    CompleteResponse,
    LocalizeRequest,
    LocalizeResponse,
)

TRACE_VERSION = 1
TOP_K_KEPT = 5  # localizer candidates kept per call: the viewer lists a few, not twenty
# Object state flags, one letter each in a trace ("os" = open and sliced).
FLAGS: tuple[tuple[str, str], ...] = (
    ("is_open", "o"),
    ("is_on", "n"),
    ("is_sliced", "s"),
    ("is_hot", "h"),
    ("is_cold", "c"),
    ("is_clean", "w"),
)


class EpisodeObserver:
    """What the episode loop reports while it runs; this base ignores it all, a subclass
    overrides what it watches. Every method returns nothing: an observer never steers."""

    def on_start(self, state: Any, goal: str, steps: list[str], explored: np.ndarray) -> None:
        """The episode begins: the body's world record (GridHome: the first state), the
        instructions and the explored cells (H, W)."""

    def on_complete(self, request: CompleteRequest, response: CompleteResponse) -> None:
        """One ``/complete`` exchange."""

    def on_localize(
        self, request: LocalizeRequest, response: LocalizeResponse, heat: np.ndarray
    ) -> None:
        """One ``/localize`` answer; ``heat`` (H, W) in [0, 1] as the executor reads it."""

    def on_action(
        self,
        kind: str,
        object_id: str | None,
        result: Any,
        state: Any,
        explored: np.ndarray,
    ) -> None:
        """One low-level action, its result (``embodiment.ActionResult``), the body's world
        record after it (GridHome: the state) and the explored cells."""

    def on_note(self, text: str) -> None:
        """A line of the executor's log (a failure, a re-ask, why the episode stopped)."""

    def on_step(self, step_idx: int, done: bool) -> None:
        """A human step ended: done, or given up once its asks were spent."""

    def on_end(self, run: Any) -> None:
        """The episode was scored (``EpisodeRun``)."""


NO_OBSERVER = EpisodeObserver()


# -- the document -----------------------------------------------------------------------


class ObjectRow(TypedDict):
    id: str
    cls: str
    cell: list[int] | None
    parent: str | None
    flags: str  # letters from FLAGS


class ObjectChange(TypedDict):
    i: int  # index into scene.objects
    cell: list[int] | None
    parent: str | None
    flags: str


class SceneRecord(TypedDict):
    width: int
    height: int
    room: str
    walls: list[str]  # one string per row, '#' for a wall
    fixtures: list[dict[str, Any]]  # {id, cls, cells: [[x, y], ...]}
    objects: list[ObjectRow]  # the initial state, fixtures included
    fixture_classes: list[str]
    openable: list[str]  # classes whose closed instances hide what is inside
    start: list[Any]  # [x, y, heading]


class SubGoalRow(TypedDict):
    action: str
    object: str
    receptacle: str | None
    text: str
    recovered: bool


class CompleteEvent(TypedDict):
    kind: str  # "complete"
    t: int  # actions taken before the call
    step: int  # the human step asked about
    peek: bool  # a look-ahead at the next step, not the step being executed
    completed: list[str]
    observed: list[list[Any]]  # the request's observed objects: [class, x, y]
    thought: str
    subgoals: list[SubGoalRow]
    backend: str
    fallback: dict[str, Any]
    latency_ms: float


class LocalizeEvent(TypedDict):
    kind: str  # "localize"
    t: int
    text: str
    target: str | None
    model: str
    uncertainty: float
    best: list[int]
    top_k: list[list[float]]  # [x, y, score]
    heat: str  # base64 of H*W uint8, row-major (row = y), peak = 255


class ActionEvent(TypedDict):
    kind: str  # "action"
    t: int  # actions taken, this one included
    action: str
    object: NotRequired[str]  # left out when the action takes none (moves, turns)
    ok: bool
    message: NotRequired[str]
    pose: list[Any]  # [x, y, heading] after the action
    holding: NotRequired[str]  # the object in hand after it; left out when none
    changes: NotRequired[list[ObjectChange]]


class NoteEvent(TypedDict):
    kind: str  # "note"
    t: int
    text: str


class StepEvent(TypedDict):
    kind: str  # "step"
    t: int
    step: int
    done: bool  # False: the step gave up after its asks


class EndRecord(TypedDict):
    success: bool
    gc: list[int]  # [satisfied, total]
    path_len: int
    complete_calls: int
    localize_calls: int
    failed_actions: int
    failure: str | None


class Trace(TypedDict):
    version: int
    episode: dict[str, Any]  # id, task_type, split, ablation, hard, expert_len, goal, steps
    scene: SceneRecord
    explored_at: list[int]  # per cell (row-major): the action count when first seen, -1 never
    events: list[Any]  # CompleteEvent | LocalizeEvent | ActionEvent | NoteEvent | StepEvent
    end: EndRecord


def _flags(o: Any) -> str:
    return "".join(letter for attr, letter in FLAGS if getattr(o, attr))


def _cell(c: tuple[int, int] | None) -> list[int] | None:
    return None if c is None else [int(c[0]), int(c[1])]


def encode_heat(heat: np.ndarray) -> str:
    """(H, W) in [0, 1] -> base64 of uint8, row-major."""
    q = np.round(np.clip(np.asarray(heat, dtype=np.float32), 0.0, 1.0) * 255.0).astype(np.uint8)
    return base64.b64encode(q.tobytes()).decode("ascii")


def decode_heat(data: str, height: int, width: int) -> np.ndarray:
    """The inverse of ``encode_heat``: (H, W) float32 in [0, 1]."""
    raw = np.frombuffer(base64.b64decode(data), dtype=np.uint8)
    if raw.size != height * width:
        raise ValueError(f"heatmap has {raw.size} cells, expected {height}x{width}")
    return raw.reshape(height, width).astype(np.float32) / 255.0


# -- the recorder -----------------------------------------------------------------------


class TraceRecorder(EpisodeObserver):
    """An ``EpisodeObserver`` that builds one ``Trace``; ``episode`` is the header
    (id, task type, split, ablation, ...), copied into the trace as is."""

    def __init__(self, episode: dict[str, Any]) -> None:
        self.episode = dict(episode)
        self.events: list[Any] = []
        self.t = 0
        self.scene: SceneRecord | None = None
        self._objects: tuple[Any, ...] = ()
        self._index: dict[str, int] = {}
        self._explored_at: np.ndarray = np.zeros((0, 0), dtype=np.int32)
        self._steps: list[str] = []
        self._current = 0  # the human step being executed (steps ended so far)
        self._asks: dict[int, int] = {}  # human step -> /complete calls made for it
        self._problems: list[str] = []  # notes since the last /complete: that attempt's trouble
        self._gave_up: list[tuple[int, int, str]] = []  # (step, asks, last problem)
        self._last_note = ""
        self.trace: Trace | None = None

    def on_start(self, state: Any, goal: str, steps: list[str], explored: np.ndarray) -> None:
        sc = state.scene
        walls = [
            "".join("#" if (x, y) in sc.walls else "." for x in range(sc.width))
            for y in range(sc.height)
        ]
        from thinkbot.sim.capabilities import CLASSES  # the vocabulary leaf: what hides things

        classes = {o.cls for o in state.objects}
        self.scene = SceneRecord(
            width=int(sc.width),
            height=int(sc.height),
            room=str(sc.room_type),
            walls=walls,
            fixtures=[
                {"id": f.id, "cls": f.cls, "cells": [list(c) for c in f.cells]} for f in sc.fixtures
            ],
            objects=[
                ObjectRow(id=o.id, cls=o.cls, cell=_cell(o.cell), parent=o.parent, flags=_flags(o))
                for o in state.objects
            ],
            fixture_classes=sorted(c for c in classes if CLASSES[c].fixture),
            openable=sorted(c for c in classes if CLASSES[c].openable),
            start=[int(state.agent.x), int(state.agent.y), state.agent.heading],
        )
        self._objects = state.objects
        self._index = {o.id: i for i, o in enumerate(state.objects)}
        self._explored_at = np.full(explored.shape, -1, dtype=np.int32)
        self._mark_explored(explored)
        self._steps = list(steps)
        self.episode.setdefault("goal", goal)
        self.episode["steps"] = list(steps)

    def _mark_explored(self, explored: np.ndarray) -> None:
        new = np.asarray(explored, dtype=bool) & (self._explored_at < 0)
        self._explored_at[new] = self.t

    def on_complete(self, request: CompleteRequest, response: CompleteResponse) -> None:
        step = int(request.current_step)
        peek = step != self._current
        if not peek:
            self._asks[step] = self._asks.get(step, 0) + 1
            self._problems = []
        self.events.append(
            CompleteEvent(
                kind="complete",
                t=self.t,
                step=step,
                peek=peek,
                completed=[f"{s.action.value} {s.object.value}" for s in request.completed],
                observed=[[o.object.value, o.x, o.y] for o in request.observed],
                thought=response.thought_chain,
                subgoals=[
                    SubGoalRow(
                        action=s.action.value,
                        object=s.object.value,
                        receptacle=None if s.receptacle is None else s.receptacle.value,
                        text=s.text,
                        recovered=bool(s.recovered),
                    )
                    for s in response.subgoals
                ],
                backend=response.backend,
                fallback={"used": response.fallback.used, "reason": response.fallback.reason},
                latency_ms=round(float(response.latency_ms), 2),
            )
        )

    def on_localize(
        self, request: LocalizeRequest, response: LocalizeResponse, heat: np.ndarray
    ) -> None:
        self.events.append(
            LocalizeEvent(
                kind="localize",
                t=self.t,
                text=request.text,
                target=None if request.target is None else request.target.value,
                model=response.model,
                uncertainty=round(float(response.uncertainty), 4),
                best=[response.best.x, response.best.y],
                top_k=[[c.x, c.y, round(float(c.score), 4)] for c in response.top_k[:TOP_K_KEPT]],
                heat=encode_heat(heat),
            )
        )

    def on_action(
        self,
        kind: str,
        object_id: str | None,
        result: Any,
        state: Any,
        explored: np.ndarray,
    ) -> None:
        self.t += 1
        event = ActionEvent(
            kind="action",
            t=self.t,
            action=kind,
            ok=bool(result.success),
            pose=[int(state.agent.x), int(state.agent.y), state.agent.heading],
        )
        if object_id is not None:
            event["object"] = object_id
        if state.holding is not None:
            event["holding"] = state.holding
        if not result.success and result.reason:
            event["message"] = str(result.reason)
        # The dynamics replace only the objects an action touched: compare by identity.
        changes = [
            ObjectChange(i=i, cell=_cell(new.cell), parent=new.parent, flags=_flags(new))
            for i, (old, new) in enumerate(zip(self._objects, state.objects, strict=True))
            if new is not old and new != old
        ]
        if changes:
            event["changes"] = changes
        self._objects = state.objects
        self._mark_explored(explored)
        self.events.append(event)

    def on_note(self, text: str) -> None:
        self.events.append(NoteEvent(kind="note", t=self.t, text=text))
        self._last_note = text
        if not text.startswith("complete step"):  # the executor's echo of each /complete
            self._problems.append(text)

    def on_step(self, step_idx: int, done: bool) -> None:
        self.events.append(StepEvent(kind="step", t=self.t, step=step_idx, done=done))
        if not done:
            problem = self._problems[-1] if self._problems else "no sub-goals to try"
            self._gave_up.append((step_idx, self._asks.get(step_idx, 0), problem))
        self._current = step_idx + 1

    def on_end(self, run: Any) -> None:
        if self.scene is None:
            raise ValueError("on_end before on_start: the episode never started")
        end = EndRecord(
            success=bool(run.success),
            gc=[int(run.gc_satisfied), int(run.gc_total)],
            path_len=int(run.path_len),
            complete_calls=int(run.complete_calls),
            localize_calls=int(run.localize_calls),
            failed_actions=int(run.failed_actions),
            failure=None if run.success else self.failure_reason(run),
        )
        self.trace = Trace(
            version=TRACE_VERSION,
            episode=self.episode,
            scene=self.scene,
            explored_at=[int(v) for v in self._explored_at.ravel()],
            events=self.events,
            end=end,
        )

    def failure_reason(self, run: Any) -> str:
        """One line: the first human step that gave up and its last trouble; else what
        stopped the episode mid-step; else which goal conditions the finished steps left."""
        n = len(self._steps)
        stopped = self._current < n  # the episode ended inside a step (a budget ran out)
        parts: list[str] = []
        if self._gave_up:
            step, asks, problem = self._gave_up[0]
            parts.append(f"step {step + 1}/{n} gave up after {asks} asks: {problem}")
        if stopped:
            over = self._last_note.removeprefix("episode over: ")
            parts.append(f"{over} during step {self._current + 1}/{n}")
        if not parts:
            parts.append(
                f"all {n} steps done, {run.gc_satisfied}/{run.gc_total} goal conditions met"
            )
        return "; ".join(parts)


# -- reading a trace back ---------------------------------------------------------------

NAV_ACTIONS = frozenset({"MoveAhead", "RotateLeft", "RotateRight"})


def plan_at_each_step(trace: Trace) -> list[tuple[CompleteEvent | None, int]]:
    """For every step 0..path_len: the ``/complete`` exchange in force then and the index
    of the sub-goal being worked on (walks belong to the GotoLocation before the next
    interaction; an interaction done moves past its sub-goal)."""
    n = int(trace["end"]["path_len"])
    at: list[tuple[CompleteEvent | None, int] | None] = [None] * (n + 1)
    at[0] = (None, 0)
    exchange: CompleteEvent | None = None
    pointer = 0
    for e in trace["events"]:
        if e["kind"] == "complete" and not e["peek"]:
            exchange, pointer = e, 0
        elif (
            e["kind"] == "action"
            and e["ok"]
            and e["action"] not in NAV_ACTIONS
            and exchange is not None
        ):
            for k in range(pointer, len(exchange["subgoals"])):
                if exchange["subgoals"][k]["action"] == e["action"]:
                    pointer = k + 1
                    break
        if 0 <= e["t"] <= n:
            at[e["t"]] = (exchange, pointer)
    filled: list[tuple[CompleteEvent | None, int]] = []
    for item in at:
        filled.append(item if item is not None else filled[-1])
    return filled


# -- files ------------------------------------------------------------------------------


def trace_filename(episode_id: str) -> str:
    """A file name for an episode id (ALFRED's ids hold slashes)."""
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in episode_id)
    return f"{safe}.json"


def write_trace(trace: Trace, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / trace_filename(str(trace["episode"]["id"]))
    path.write_text(json.dumps(trace, separators=(",", ":")) + "\n")
    return path


def read_trace(path: Path) -> Trace:
    """One trace file; ValueError naming the file when it is not one."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable trace ({exc})") from exc
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: not a ThinkBot trace (not a JSON object)")
    missing = {"version", "episode", "scene", "events", "end"} - set(doc)
    if missing:
        raise ValueError(f"{path}: not a ThinkBot trace (missing {', '.join(sorted(missing))})")
    if doc["version"] != TRACE_VERSION:
        raise ValueError(f"{path}: trace version {doc['version']}, this viewer reads 1")
    trace: Trace = doc  # type: ignore[assignment]
    return trace


def find_traces(root: Path) -> list[Path]:
    """Every trace file under ``root`` (one folder per ablation row, or flat), sorted."""
    if root.is_file():
        return [root]
    return sorted(p for p in root.rglob("*.json") if p.is_file())
