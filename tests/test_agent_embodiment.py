"""The executor reaches the world only through the embodiment protocol.

- Which agent modules may import the simulator, and which of its modules (one allowlist);
- GridHome's adapter reports what a camera sees and nothing hidden;
- the executor's limits are ALFRED's, as GridHome enforces them.
"""

from __future__ import annotations

import ast
from pathlib import Path

from thinkbot.agent.embodiment import ALFRED_MAX_ACTIONS, ALFRED_MAX_FAILURES, SeenObject
from thinkbot.agent.gridhome import GridHomeBody
from thinkbot.sim.dynamics import MAX_FAILURES, MAX_STEPS
from thinkbot.sim.perception import observe
from thinkbot.sim.scenes import Placement, build_state, from_ascii
from thinkbot.sim.world import Pose

AGENT = Path(__file__).resolve().parents[1] / "agent"
ANY = "*"
# Agent module -> the simulator modules it may import. GridHome's adapter is the one that
# reads the simulator's state; episode construction and scoring build and score GridHome
# episodes; the trace and its viewer record and draw the world's truth for people (never
# read back by the agent). ``capabilities`` is the vocabulary leaf (what a class can do);
# ``mapping`` is the semantic map shared with the localizer's training data.
SIM_IMPORTS: dict[str, set[str]] = {
    "gridhome": {ANY},
    "episodes": {ANY},
    "evaluation": {"thinkbot.sim.metrics"},
    "trace": {"thinkbot.sim.capabilities"},
    "viewer": {"thinkbot.sim.render"},
    "executor": {"thinkbot.sim.capabilities"},
    "subgoal_handlers": {"thinkbot.sim.capabilities"},
    "mapper": {"thinkbot.sim.mapping"},
}
# The CLI, the demo and the service runner wire everything; they are leaving agent/.
WIRING = ("cli", "demo", "service_runner")


def _sim_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found |= {n for n in names if n == "thinkbot.sim" or n.startswith("thinkbot.sim.")}
    return found


def test_only_the_allowlisted_agent_modules_import_the_simulator() -> None:
    checked = 0
    for path in sorted(AGENT.rglob("*.py")):
        rel = path.relative_to(AGENT)
        name = rel.parts[0].removesuffix(".py")
        if name.startswith(WIRING):
            continue
        imports = _sim_imports(path)
        allowed = SIM_IMPORTS.get(name, set())
        extra = imports if ANY not in allowed else set()
        extra = {m for m in extra if m not in allowed}
        assert not extra, f"agent/{rel} imports {sorted(extra)}; allowed: {sorted(allowed)}"
        checked += 1
    assert checked >= 10


def test_the_protocol_modules_import_nothing_of_the_simulator() -> None:
    for name in ("embodiment", "beliefs", "navigation"):
        assert not _sim_imports(AGENT / f"{name}.py"), name


def test_limits_are_the_ones_gridhome_enforces() -> None:
    assert (ALFRED_MAX_ACTIONS, ALFRED_MAX_FAILURES) == (MAX_STEPS, MAX_FAILURES)


def test_gridhome_reports_what_is_seen_and_nothing_hidden() -> None:
    scene = from_ascii(["#######", "#CC..F#", "#.....#", "#.....#", "#######"])
    state = build_state(scene, Pose(3, 3, "N"), [Placement("Apple", "CounterTop|1")])
    body = GridHomeBody(state)
    obs = body.observe()
    raw = observe(state)
    assert {o.id for o in obs.objects} == {o.id for o in raw.objects}
    assert [(c.x, c.y, c.kind) for c in obs.cells] == [(c.x, c.y, c.kind) for c in raw.cells]
    hidden = {"is_hot", "is_cold", "is_clean"}
    assert not hidden & set(SeenObject.__slots__), "a camera does not see hot, cold or clean"
    fridge = next(o for o in obs.objects if o.cls == "Fridge")
    apple = next(o for o in obs.objects if o.cls == "Apple")
    assert fridge.is_open is False and apple.is_open is None  # only what can open says so
    assert body.act("OpenObject", "Fridge|1").success
    assert next(o for o in body.observe().objects if o.id == "Fridge|1").is_open is True
    again = body.act("OpenObject", "Fridge|1")
    assert not again.success and "already open" in again.reason
