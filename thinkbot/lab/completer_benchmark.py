"""The completer's external benchmark: real human step-by-step instructions from ALFRED.

Protocol (issue 4). For each annotation whose step count matches its plan, every step is one
request: the goal text, the steps with the current one marked, the gold sub-goals of the
earlier steps as the task progress, and as observed objects every receptacle and every object
not inside a closed container, at their grid cells. As the room is observed whole, the request
also names every piece of furniture the room does not have as searched for and not found
(``not_found``): what an agent that had looked everywhere would know (the completer reads a
step's "side table" as the dresser only on that evidence). The answer is scored against the gold
sub-goals of that step (``thinkbot.alfred.reader.gold_subgoals``): an Open counts only with the
right receptacle class in the right step.

The same scorer runs on GridHome's generated instructions when no ALFRED path is given.
This module reads the simulator's data (an evaluation harness, like training-data
generation), so it lives in ``thinkbot.lab``; the completer itself never imports ``thinkbot.sim``.
"""

from __future__ import annotations

import asyncio
import math
import statistics
import time
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from thinkbot.client.schema import (
    Action,
    CompleteOptions,
    CompleterBackend,
    CompleteRequest,
    CompleteResponse,
    ObjectClass,
    ObservedObject,
    RoomType,
    SubGoal,
)
from thinkbot.models.completer.base import Completer
from thinkbot.vocabulary import SLICED, WIRE_NAMES, Cap, has, piece_of, whole_of

Gold = tuple[str, str, str | None]  # (action, object class, receptacle class or None)

# What things are put on or in and nobody carries: the classes an agent searches a room for.
_FURNITURE: Final = tuple(
    c for c in ObjectClass if has(c, Cap.RECEPTACLE) and not has(c, Cap.PICKUP)
)

# Containers whose contents are hidden until opened (ALFRED's closed openables).
_CLOSED_KINDS = frozenset({"Fridge", "Cabinet", "Drawer", "Microwave", "Safe", "Box"})
_INSIDE_M = 0.45  # an object this close (3D) to a closed container's centre is inside it


@dataclass(frozen=True, slots=True)
class Episode:
    """One annotation: its requests (one per step) and the gold sub-goals of each step."""

    id: str
    task: str
    steps: list[str]
    gold: list[list[Gold]]
    observed: list[ObservedObject]
    room: RoomType | None

    @property
    def absent(self) -> list[ObjectClass]:
        """The furniture classes the room does not have (its observed list is the room)."""
        here = {o.object for o in self.observed}
        return [c for c in _FURNITURE if c not in here]


@dataclass(slots=True)
class Score:
    """Running counts; ``summary`` turns them into the issue's fractions."""

    annotations: int = 0
    steps: int = 0
    exact_steps: int = 0
    exact_plans: int = 0
    gold_opens: int = 0
    pred_opens: int = 0
    hit_opens: int = 0
    unsaid_gold_opens: int = 0
    unsaid_hit_opens: int = 0
    fallbacks: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    tokens: list[int] = field(default_factory=list)
    misses: Counter[str] = field(default_factory=Counter)

    def add(
        self, ep: Episode, answers: list[CompleteResponse], elapsed_ms: list[float]
    ) -> list[dict[str, Any]]:
        self.annotations += 1
        unsaid = not any("open" in s.lower() for s in [ep.task, *ep.steps])
        all_ok = True
        wrong: list[dict[str, Any]] = []
        for i, (gold, ans) in enumerate(zip(ep.gold, answers, strict=True)):
            pred = [_as_gold(sg) for sg in ans.subgoals]
            self.steps += 1
            ok = pred == gold
            self.exact_steps += ok
            all_ok &= ok
            if not ok:
                wrong.append(
                    {"id": ep.id, "step": i, "text": ep.steps[i], "gold": gold, "pred": pred}
                )
                self.misses[_kind(gold)] += 1
            g_open = Counter(g[1] for g in gold if g[0] == Action.OPEN.value)
            p_open = Counter(p[1] for p in pred if p[0] == Action.OPEN.value)
            hit = sum((g_open & p_open).values())
            self.gold_opens += sum(g_open.values())
            self.pred_opens += sum(p_open.values())
            self.hit_opens += hit
            if unsaid:
                self.unsaid_gold_opens += sum(g_open.values())
                self.unsaid_hit_opens += hit
            self.fallbacks += ans.fallback.used
        self.exact_plans += all_ok
        self.latencies_ms.extend(elapsed_ms)
        return wrong

    def summary(self) -> dict[str, Any]:
        def frac(a: int, b: int) -> float | None:
            return round(a / b, 4) if b else None  # null in the JSON: nothing to count

        lat = sorted(self.latencies_ms)
        return {
            "annotations": self.annotations,
            "steps": self.steps,
            "open_recall": frac(self.hit_opens, self.gold_opens),
            "open_precision": frac(self.hit_opens, self.pred_opens),
            "open_recall_unsaid": frac(self.unsaid_hit_opens, self.unsaid_gold_opens),
            "step_exact": frac(self.exact_steps, self.steps),
            "plan_exact": frac(self.exact_plans, self.annotations),
            "p50_ms": round(statistics.median(lat), 4) if lat else None,
            "p95_ms": round(lat[int(0.95 * (len(lat) - 1))], 4) if lat else None,
            "fallback_rate": frac(self.fallbacks, self.steps),
            "gold_opens": self.gold_opens,
        }


def _as_gold(sg: SubGoal) -> Gold:
    rec = sg.receptacle.value if sg.action is Action.PUT and sg.receptacle is not None else None
    return (sg.action.value, sg.object.value, rec)


def _kind(gold: list[Gold]) -> str:
    return " ".join(g[0].removesuffix("Object").removesuffix("Location") for g in gold)


# ------------------------------------------------------------------------------- ALFRED


def alfred_episodes(path: str | Path, split: str, limit: int | None = None) -> Iterator[Episode]:
    """Episodes of ALFRED ``split`` (the first ``limit`` trajectories), via the shared reader."""
    from thinkbot.alfred.reader import GridFrame, gold_subgoals, open_alfred, parse_object_id

    source = open_alfred(path)
    if split not in source.splits():
        raise ValueError(f"split {split!r} not in {source.description}: {source.splits()}")
    for traj in source.trajectories(split, limit):
        steps_n = sum(1 for h in traj.high_pddl if h.action != "NoOp")
        try:
            gold_all = gold_subgoals(traj)[:steps_n]
            gold = [
                [(a, ObjectClass(o).value, r and ObjectClass(r).value) for a, o, r in g]
                for g in gold_all
            ]
        except ValueError:
            continue  # a class outside the wire vocabulary: not a fair question
        layout = source.layout(traj.floor_plan)
        frame = GridFrame.from_layout(layout)
        observed = _alfred_observed(traj, layout, frame, parse_object_id)
        room = _room(traj.room_type)
        for k, ann in enumerate(traj.annotations):
            if len(ann.high_descs) != steps_n or not all(s.strip() for s in ann.high_descs):
                continue
            yield Episode(
                id=f"{traj.id}#{k}",
                task=ann.task_desc.strip() or "do the task",
                steps=[s.strip() for s in ann.high_descs],
                gold=gold,
                observed=observed,
                room=room,
            )


def _room(name: str) -> RoomType | None:
    try:
        return RoomType(name)
    except ValueError:
        return None


def _alfred_observed(traj: Any, layout: Any, frame: Any, parse: Any) -> list[ObservedObject]:
    """Every receptacle, every object the plan touches and every object pose, minus those
    inside a closed container: the ones the expert takes right after opening, and those whose
    nearest receptacle is a closed container close enough to hold them."""
    out: dict[tuple[str, int, int], ObservedObject] = {}
    containers: list[tuple[str, float, float, float]] = []

    def add(cls: str, x: float, z: float) -> None:
        if cls not in WIRE_NAMES:
            return
        col, row = frame.world_to_cell(x, z)
        col, row = max(col, 0), max(row, 0)
        out.setdefault((cls, col, row), ObservedObject(object=ObjectClass(cls), x=col, y=row))

    for rid in layout.receptacles:
        ref = parse(rid)
        add(ref.cls, ref.x, ref.z)
        containers.append((ref.cls, ref.x, ref.y, ref.z))
    hidden: list[tuple[float, float, float]] = []
    by_idx: dict[int, list[Any]] = {}
    for a in traj.low_actions:
        by_idx.setdefault(a.high_idx, []).append(a)
    touched: list[Any] = []
    for acts in by_idx.values():
        opened = False
        for a in acts:
            if a.api_action == "OpenObject":
                opened = True
            if a.object_id and a.api_action != "PutObject":
                ref = parse(a.object_id)
                if (
                    a.api_action in ("PickupObject", "SliceObject")
                    and opened
                    and not _touched_has(touched, ref)
                ):
                    hidden.append((ref.x, ref.y, ref.z))
                touched.append(ref)
            if a.receptacle_object_id:
                touched.append(parse(a.receptacle_object_id))
    for ref in touched:
        if (ref.x, ref.y, ref.z) in hidden or whole_of(ref.cls)[1]:  # a piece, made by slicing
            continue
        add(ref.cls, ref.x, ref.z)
    for pose in traj.object_poses:
        if any(_d3((pose.x, pose.y, pose.z), h) < 0.05 for h in hidden):
            continue
        nearest = min(containers, key=lambda c: _d3((pose.x, pose.y, pose.z), c[1:]), default=None)
        if (
            nearest is not None
            and nearest[0] in _CLOSED_KINDS
            and _d3((pose.x, pose.y, pose.z), nearest[1:]) < _INSIDE_M
        ):
            continue
        add(pose.cls, pose.x, pose.z)
    return sorted(out.values(), key=lambda o: (o.object.value, o.x, o.y))


def _touched_has(touched: list[Any], ref: Any) -> bool:
    return any((t.x, t.y, t.z) == (ref.x, ref.y, ref.z) for t in touched)


def _d3(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return math.dist(a, b)


# ------------------------------------------------------------------------------ GridHome


def gridhome_episodes(
    split: str, n: int, start: int = 0, instructions: str = "full"
) -> Iterator[Episode]:
    """Episodes of GridHome ``split`` with their generated instructions (3 per task), in
    the ``full`` or ``goal-only`` mode (``thinkbot.sim.instructions.InstructionMode``).

    Gold: the expert's primitive sub-goals per high-level step, in ALFRED's vocabulary
    (a piece of a sliced X is ``XSliced``, as ALFRED's objectIds name it) and conventions
    (``in_alfred_conventions``). Observed: every
    object not inside a closed container, at its cell (a held or contained object at its
    container's cell).
    """
    from thinkbot.sim.capabilities import CLASSES
    from thinkbot.sim.instructions import InstructionMode
    from thinkbot.sim.splits import SPLITS, episodes

    if split not in SPLITS:
        raise ValueError(f"unknown GridHome split {split!r}; choose one of {', '.join(SPLITS)}")
    for ep in episodes(split, n, start=start, instructions=InstructionMode(instructions)):
        steps_n = sum(1 for h in ep.plan.high_pddl if h.action != "NoOp")
        gold: list[list[Gold]] = [[] for _ in range(steps_n)]
        sliced: set[str] = set()
        for sg in ep.plan.subgoals:
            if sg.high_idx >= steps_n:
                continue
            obj = sg.object_cls
            if obj in sliced and sg.action != "SliceObject":
                obj = piece_of(obj)
            if sg.action == "SliceObject" and obj in SLICED:
                sliced.add(obj)
            rec = sg.receptacle_cls if sg.action == Action.PUT.value else None
            gold[sg.high_idx].append((sg.action, obj, rec))
        gold = in_alfred_conventions(gold)
        state = ep.state
        by_id = {o.id: o for o in state.objects}

        observed: dict[tuple[str, int, int], ObservedObject] = {}
        for o in state.objects:
            c = _grid_cell(o, by_id)
            if c is None or _grid_hidden(o, by_id, CLASSES) or o.cls not in WIRE_NAMES:
                continue
            observed.setdefault(
                (o.cls, c[0], c[1]), ObservedObject(object=ObjectClass(o.cls), x=c[0], y=c[1])
            )
        room = _room(state.scene.room_type)
        for k, ann in enumerate(ep.annotations):
            if len(ann.steps) != steps_n:
                continue
            yield Episode(
                id=f"{ep.id}#{k}",
                task=ann.goal,
                steps=list(ann.steps),
                gold=gold,
                observed=sorted(observed.values(), key=lambda o: (o.object.value, o.x, o.y)),
                room=room,
            )


def in_alfred_conventions(gold: list[list[Gold]]) -> list[list[Gold]]:
    """GridHome's gold sub-goals as ALFRED's expert would name them, where the two differ.

    Two conventions, both measured on ALFRED's own plans (``gold_subgoals``):

    - **A GotoLocation before a slice or a movable put.** GridHome's expert names the fixture
      where the thing lies for every GotoLocation (its instruction writer needs that place for
      the step's words: "walk to the counter"). ALFRED's names the thing itself when the next
      step slices it (674 of 674 such GotoLocations in ALFRED train, 28 of 28 in valid_seen)
      and the movable receptacle when the next step puts into one (778 of 778, 24 of 24),
      while its annotators still say "walk to the counter". Every other GotoLocation keeps the
      fixture (ALFRED names the receptacle before 7,163 of 7,672 pickups).
    - **A box's lid.** GridHome's expert opens and closes a Box; ALFRED's never does (124 puts
      into a box in train, no OpenObject Box), so the completer plans none and GridHome's
      executor lifts a shut lid itself (``thinkbot.vocabulary.GRIDHOME_DIFFERS``). Open and
      Close of a class ALFRED cannot open are dropped.

    The completer answers in ALFRED's conventions, which is what the ALFRED rows measure; before
    this, the GridHome rows scored it against GridHome's own (README, issue 13, both rows).
    """
    out: list[list[Gold]] = []
    for step in gold:
        out.append([g for g in step if g[0] not in _LIDS or has(ObjectClass(g[1]), Cap.OPENABLE)])
    for i in range(len(out) - 1):
        if len(out[i]) != 1 or out[i][0][0] != Action.GOTO.value:
            continue
        acts = [g for g in out[i + 1] if g[0] != Action.OPEN.value]
        if not acts:
            continue
        action, obj, rec = acts[0]
        if action == Action.SLICE.value:
            out[i] = [(Action.GOTO.value, obj, None)]
        elif action == Action.PUT.value and rec is not None and _movable(rec):
            out[i] = [(Action.GOTO.value, rec, None)]
    return out


_LIDS: Final = frozenset({Action.OPEN.value, Action.CLOSE.value})


def _movable(cls: str) -> bool:
    return cls in WIRE_NAMES and has(ObjectClass(cls), Cap.PICKUP)


def _grid_hidden(o: Any, by_id: dict[str, Any], classes: dict[str, Any]) -> bool:
    """Whether a GridHome object is inside a closed container (at any depth)."""
    parent = by_id.get(o.parent) if o.parent else None
    while parent is not None:
        info = classes.get(parent.cls)
        if info is not None and info.openable and not parent.is_open:
            return True
        parent = by_id.get(parent.parent) if parent.parent else None
    return False


def _grid_cell(o: Any, by_id: dict[str, Any]) -> tuple[int, int] | None:
    """A GridHome object's cell, or its container's when it has none of its own."""
    while o is not None and o.cell is None:
        o = by_id.get(o.parent) if o.parent else None
    return None if o is None else tuple(o.cell)


# ------------------------------------------------------------------------------- runner


def requests_of(
    ep: Episode, backend: CompleterBackend | None, guard: bool
) -> Iterator[CompleteRequest]:
    done: list[SubGoal] = []
    for i, gold in enumerate(ep.gold):
        yield CompleteRequest(
            task=ep.task,
            instructions=ep.steps,
            current_step=i,
            completed=list(done),
            observed=ep.observed,
            room=ep.room,
            not_found=ep.absent,
            options=CompleteOptions(backend=backend, guard=guard),
        )
        for a, o, r in gold:
            done.append(
                SubGoal(
                    action=Action(a),
                    object=ObjectClass(o),
                    receptacle=ObjectClass(r) if r else None,
                )
            )


async def run(
    completer: Completer,
    episodes: Iterable[Episode],
    backend: CompleterBackend | None = None,
    guard: bool = True,
    keep_misses: int = 200,
    progress: Any = None,
) -> dict[str, Any]:
    """Scores ``completer`` on ``episodes``; returns the JSON document the CLI writes."""
    score = Score()
    misses: list[dict[str, Any]] = []
    for ep in episodes:
        answers: list[CompleteResponse] = []
        elapsed: list[float] = []
        for req in requests_of(ep, backend, guard):
            t0 = time.perf_counter()
            answers.append(await completer.complete(req))
            elapsed.append((time.perf_counter() - t0) * 1000)
            tok = getattr(completer, "last_tokens", None)
            if isinstance(tok, int) and not answers[-1].cached:
                score.tokens.append(tok)
        wrong = score.add(ep, answers, elapsed)
        if len(misses) < keep_misses:
            misses.extend(wrong[: keep_misses - len(misses)])
        if progress is not None:
            progress()
    summary = score.summary()
    if score.tokens:
        summary["tokens_per_request"] = round(statistics.mean(score.tokens), 1)
    return {
        "summary": summary,
        "misses_by_gold_kind": dict(score.misses.most_common(20)),
        "misses": misses,
    }


def run_sync(completer: Completer, episodes: Iterable[Episode], **kw: Any) -> dict[str, Any]:
    return asyncio.run(run(completer, episodes, **kw))
