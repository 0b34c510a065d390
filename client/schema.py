"""The ThinkBot wire contract: every request and response that crosses HTTP.

Coordinates, stated once for the whole project
----------------------------------------------
A map is a grid of ``height`` rows and ``width`` columns. A cell is addressed as
``(x, y)`` with **x = column** and **y = row**, origin at the **top-left** cell.
Arrays are indexed ``[channel, y, x]`` (C, H, W). Heading ``N`` faces decreasing y
(up on screen), ``E`` increasing x, ``S`` increasing y, ``W`` decreasing x.

Vocabulary
----------
Actions and object classes are ALFRED's (``GotoLocation``, ``OpenObject``, ``Fridge``,
``ButterKnife``...). Unknown names are rejected with a 422, never guessed. ``ObjectClass`` is
the project's one class list, ``thinkbot.vocabulary``'s (a standard-library leaf shipped with
the client); it is re-exported here as part of the contract.

Requests forbid unknown fields (a typo is an error, not a silently ignored option);
responses may grow new fields, so clients must ignore what they do not know.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, field_validator
from pydantic.json_schema import JsonDict

from thinkbot.vocabulary import ObjectClass


class Action(StrEnum):
    """ALFRED's high-level sub-goal actions (the completer's output vocabulary)."""

    GOTO = "GotoLocation"
    PICKUP = "PickupObject"
    PUT = "PutObject"
    OPEN = "OpenObject"
    CLOSE = "CloseObject"
    TOGGLE_ON = "ToggleObjectOn"
    TOGGLE_OFF = "ToggleObjectOff"
    SLICE = "SliceObject"


class MapChannel(StrEnum):
    """Semantic-map channels that are not object classes.

    A map's ``categories`` name each channel: one of these, or an ``ObjectClass`` value
    (a channel marking the cells where that class was seen).
    """

    OBSTACLE = "obstacle"  # cells the agent cannot enter (walls, furniture)
    EXPLORED = "explored"  # cells the agent has observed at least once
    AGENT = "agent"  # the agent's current cell
    VISITED = "visited"  # cells the agent has stood on


class Heading(StrEnum):
    N = "N"
    E = "E"
    S = "S"
    W = "W"


class RoomType(StrEnum):
    """AI2-THOR's four room types."""

    KITCHEN = "kitchen"
    LIVING_ROOM = "living_room"
    BEDROOM = "bedroom"
    BATHROOM = "bathroom"


class CompleterBackend(StrEnum):
    KNOWLEDGE = "knowledge"  # deterministic thought-chain reasoner (default)
    OPENAI = "openai"  # any OpenAI-compatible chat endpoint
    LOCAL = "local"  # causal LM in process (transformers)
    LITERAL = "literal"  # the instruction's own sub-goal, nothing recovered (ablation)
    TEMPLATE = "template"  # stated actions + the task type's template chains (ablation)


class LocalizerModel(StrEnum):
    FULL = "full"  # ThinkBot's multimodal localizer
    NO_GRAPH = "no-graph"  # same network trained without the correlation graph
    RANDOM = "random"  # uniform over unexplored free cells (baseline)
    FRONTIER = "frontier"  # nearest frontier to the agent (baseline)
    COLOCATION = "colocation"  # co-location prior over observed receptacles (baseline)
    OBSERVED_MASK = "observed-mask"  # cells where the target was already seen (stand-in)


class MapEncoding(StrEnum):
    BITS_B64 = "bits-b64"  # numpy.packbits (big bit order) of the C*H*W booleans, base64
    UINT8_B64 = "uint8-b64"  # C*H*W bytes, value/255 = confidence in [0, 1], base64
    LIST = "list"  # nested lists [C][H][W] of numbers in [0, 1]


class HeatmapEncoding(StrEnum):
    FLOAT16_B64 = "float16-b64"  # H*W little-endian float16, row-major, base64
    LIST = "list"  # nested lists [H][W]


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Response(BaseModel):
    model_config = ConfigDict(extra="ignore")


def _items_schema(
    schema: JsonDict,
    *,
    enum: list[str] | None = None,
    pattern: str | None = None,
    unique: bool = False,
) -> None:
    """States in a list-of-strings field's JSON Schema what its validator checks per item."""
    items: JsonDict = {"type": "string"}
    if enum is not None:
        items["enum"] = list(enum)
    if pattern is not None:
        items["pattern"] = pattern
    schema["items"] = items
    if unique:
        schema["uniqueItems"] = True


def _json_integer(value: object) -> object:
    # JSON Schema's "integer" is any integral number (7 and 7.0 alike) and never a string or
    # a boolean; pydantic's lax int would take "7" and true, its strict int would refuse 7.0.
    if isinstance(value, bool | str):
        raise ValueError("must be a JSON integer, not a string or a boolean")
    return value


JsonInt = Annotated[int, BeforeValidator(_json_integer)]
"""An integer field of a request: an integral JSON number (7.0 is read as 7)."""
JsonBool = Annotated[bool, Field(strict=True)]
"""A boolean field of a request: ``true`` or ``false`` only (not 0, 1 or "yes")."""
JsonFloat = Annotated[float, Field(strict=True)]
"""A number field of a request: a JSON number, never a string."""

Text = Annotated[str, Field(min_length=1)]
# The bound before the validator, so the document states it as JSON Schema's "minimum".
Coord = Annotated[int, Field(ge=0), BeforeValidator(_json_integer)]


class Point(_Request):
    """A map cell: x = column, y = row, origin top-left."""

    x: Coord
    y: Coord


class ObservedObject(_Request):
    """One object instance seen so far, at its map cell."""

    object: ObjectClass
    x: Coord
    y: Coord


class SubGoal(_Request):
    """One primitive sub-goal: ``action`` applied to ``object`` (e.g. OpenObject Fridge).

    ``receptacle`` names where an object goes for ``PutObject`` (``object`` is then what
    is put). ``recovered`` is true when the human instruction did not state the step.
    ``position`` is where the completer expects the object, when it knows.
    """

    action: Action
    object: ObjectClass
    receptacle: ObjectClass | None = None
    text: str = ""
    recovered: JsonBool = False
    position: Point | None = None


class CompleteOptions(_Request):
    backend: CompleterBackend | None = Field(
        default=None, description="Completer backend; the server's default when omitted."
    )
    max_subgoals: JsonInt = Field(default=16, ge=1, le=64)
    guard: JsonBool = Field(
        default=True,
        description="Check LLM output against the vocabulary, preconditions and observed objects.",
    )


class CompleteRequest(_Request):
    task: Text = Field(description="The goal text, e.g. 'Put a chilled mug on the table.'")
    instructions: list[str] = Field(
        default_factory=list,
        description="Step-by-step human instructions (may be empty), none blank.",
        # Python regex \S, the same test as the validator's str.strip(): not blank.
        json_schema_extra=lambda schema: _items_schema(schema, pattern=r"\S"),
    )
    current_step: JsonInt = Field(default=0, ge=0, description="Index of the step being executed.")
    completed: list[SubGoal] = Field(
        default_factory=list, description="Sub-goals already done: the task progress."
    )
    observed: list[ObservedObject] = Field(
        default_factory=list, description="Objects seen so far, with map cells."
    )
    room: RoomType | None = None
    not_found: list[ObjectClass] = Field(
        default_factory=list,
        description=(
            "Classes the agent searched for and did not find (its search gave up), each "
            "once. On this evidence only, the knowledge completer reads a step's name for "
            "furniture that is not observed as an observed piece people call by that name "
            "('the night stand' planned at the dresser). Empty: nothing is known absent."
        ),
        json_schema_extra={"uniqueItems": True},
    )
    options: CompleteOptions = Field(default_factory=CompleteOptions)

    @field_validator("not_found")
    @classmethod
    def _not_found_once(cls, classes: list[ObjectClass]) -> list[ObjectClass]:
        if len(set(classes)) != len(classes):
            raise ValueError("not_found names a class more than once")
        return classes

    @field_validator("instructions")
    @classmethod
    def _steps_not_blank(cls, steps: list[str]) -> list[str]:
        for i, step in enumerate(steps):
            if not step.strip():
                raise ValueError(f"instructions[{i}] is blank")
        return steps


class Fallback(_Response):
    used: bool = False
    reason: str | None = None


class CompleteResponse(_Response):
    thought_chain: str
    subgoals: list[SubGoal]
    backend: str = Field(
        description="Which backend answered, e.g. 'knowledge' or 'openai:<model>'."
    )
    fallback: Fallback = Field(default_factory=Fallback)
    latency_ms: float
    cached: bool = False


class SemanticMap(_Request):
    """A top-down semantic map of shape (C, H, W); see the module docstring for axes.

    ``data`` is a base64 string for the ``*-b64`` encodings and nested lists for ``list``.
    Whether ``data`` matches ``categories`` x ``height`` x ``width`` is checked when the
    map is decoded (``thinkbot.client.maps.decode_map``).
    """

    categories: list[str] = Field(
        min_length=1,
        # The accepted names are part of the schema, so a schema-valid map is a valid map.
        json_schema_extra=lambda schema: _items_schema(schema, enum=category_names(), unique=True),
        description="One name per channel: a MapChannel or an ObjectClass value, each once.",
    )
    height: JsonInt = Field(gt=0)
    width: JsonInt = Field(gt=0)
    encoding: MapEncoding = MapEncoding.BITS_B64
    data: str | list[list[list[JsonFloat]]]

    @field_validator("categories")
    @classmethod
    def _known_categories(cls, categories: list[str]) -> list[str]:
        seen: set[str] = set()
        for i, name in enumerate(categories):
            if name not in _CATEGORY_NAMES:
                raise ValueError(
                    f"categories[{i}] = {name!r} is neither a map channel "
                    f"({', '.join(c.value for c in MapChannel)}) nor an ALFRED object class"
                )
            if name in seen:
                raise ValueError(f"categories[{i}] = {name!r} is repeated")
            seen.add(name)
        return categories


def category_names() -> list[str]:
    """Every name a map channel may have: the MapChannel values, then the ObjectClass ones."""
    return [c.value for c in MapChannel] + [c.value for c in ObjectClass]


_CATEGORY_NAMES = frozenset(category_names())


class AgentPose(_Request):
    x: Coord
    y: Coord
    heading: Heading = Heading.N


class LocalizeOptions(_Request):
    model: LocalizerModel | None = Field(
        default=None, description="Localizer or baseline; the server's default when omitted."
    )
    heatmap_encoding: HeatmapEncoding = HeatmapEncoding.FLOAT16_B64


class LocalizeRequest(_Request):
    map: SemanticMap
    text: Text = Field(description="The sub-goal, e.g. 'Open the fridge'.")
    target: ObjectClass | None = Field(default=None, description="The target class, if known.")
    instruction: str | None = Field(default=None, description="The human step, for context.")
    agent: AgentPose | None = None
    top_k: JsonInt = Field(default=5, ge=1, le=100)
    options: LocalizeOptions = Field(default_factory=LocalizeOptions)


class Heatmap(_Response):
    """Per-cell probability that the target is there, in [0, 1], shape (H, W)."""

    height: int
    width: int
    encoding: HeatmapEncoding
    data: str | list[list[float]]


class ScoredCell(_Response):
    x: int
    y: int
    score: float


class LocalizeResponse(_Response):
    heatmap: Heatmap
    best: ScoredCell
    top_k: list[ScoredCell]
    uncertainty: float = Field(
        ge=0.0, le=1.0, description="Entropy of the normalised heatmap over log(H*W)."
    )
    model: str = Field(description="Which localizer answered, e.g. 'full' or 'frontier'.")
    latency_ms: float


class HealthStatus(_Response):
    """The body of ``/healthz`` and ``/readyz`` when they answer 200."""

    status: str = Field(description="'ok' (alive) or 'ready' (models loaded).")
    version: str


class FieldError(_Response):
    loc: list[str | int]
    msg: str
    type: str


class Problem(_Response):
    """RFC 9457 problem details, the body of every non-2xx response."""

    type: str = Field(description="Stable slug, e.g. 'map-shape-mismatch'.")
    title: str
    status: int
    detail: str
    request_id: str | None = None
    errors: list[FieldError] | None = None
    retry_after_ms: int | None = Field(
        default=None,
        ge=0,
        description="With 503 `overloaded`: when to retry, in ms (also the `Retry-After-Ms` "
        "header; `Retry-After` gives the same in whole seconds, rounded up). The server paces "
        "these hints so that clients honouring them come back as places free up.",
    )


ProblemType = Literal[
    "validation-error",
    "map-shape-mismatch",
    "payload-too-large",
    "unauthorized",
    "not-found",
    "method-not-allowed",
    "not-ready",
    "internal-error",
    "bad-request",
    "timeout",
    "model-unavailable",
    "overloaded",
]
