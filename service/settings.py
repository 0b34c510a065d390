"""Service settings: every ``THINKBOT_*`` environment variable, validated at start-up.

Nested sections use ``__``: ``THINKBOT_LLM__BASE_URL``, ``THINKBOT_LIMITS__MAX_BODY_BYTES``.
The model sections are the models' own config classes, so the service never duplicates
their fields or defaults.
"""

from __future__ import annotations

from collections.abc import Mapping

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from thinkbot.models.completer import CompleterConfig, LLMConfig
from thinkbot.models.localizer import LocalizerConfig

__all__ = [
    "Backpressure",
    "Limits",
    "Settings",
    "settings_rows",
    "settings_table",
    "unknown_variables",
]


class Limits(BaseModel):
    """Request limits; exceeding any of them is a 413 ``payload-too-large``."""

    model_config = ConfigDict(extra="forbid")

    # 16 MiB holds the largest map the shape limits allow (128 x 512 x 512) as bits-b64
    # (5.6 MB) and ~12 M cells as uint8-b64, while bounding what a list-encoded body costs
    # to parse (every number becomes a Python float before any other check can run).
    max_body_bytes: int = Field(
        default=16 * 1024 * 1024, gt=0, description="Largest request body, in bytes."
    )
    max_map_height: int = Field(default=512, gt=0, description="Most map rows.")
    max_map_width: int = Field(default=512, gt=0, description="Most map columns.")
    max_map_channels: int = Field(default=128, gt=0, description="Most map categories.")
    max_text_chars: int = Field(
        default=2000, gt=0, description="Longest task, instruction or sub-goal text."
    )
    max_list_items: int = Field(
        default=256, gt=0, description="Most instructions, completed sub-goals or observed objects."
    )


class Backpressure(BaseModel):
    """Bounded queues in front of the models: past these, 503 ``overloaded`` at once."""

    model_config = ConfigDict(extra="forbid")

    localize_max_wait_ms: float = Field(
        default=150.0,
        ge=0,
        description="Most predicted queue wait a /localize request is admitted with, in ms "
        "(0 = never shed by wait).",
    )
    localize_max_queue: int = Field(
        default=64, ge=1, description="Most /localize requests in flight at once."
    )
    complete_max_wait_ms: float = Field(
        default=10000.0,
        ge=0,
        description="Most predicted queue wait a /complete request is admitted with, in ms "
        "(an LLM answer takes seconds; 0 = never shed by wait).",
    )
    complete_max_queue: int = Field(
        default=32, ge=1, description="Most /complete requests in flight at once."
    )


class Settings(BaseSettings):
    """Everything the service reads from the environment (prefix ``THINKBOT_``)."""

    model_config = SettingsConfigDict(
        env_prefix="THINKBOT_", env_nested_delimiter="__", extra="ignore"
    )

    api_key: SecretStr | None = Field(
        default=None,
        description="When set, every route but /healthz and /readyz needs 'Authorization: "
        "Bearer <key>'.",
    )
    load_before_serving: bool = Field(
        default=False,
        description="Load the models before accepting connections (`thinkbot serve --workers "
        "N` sets it: replicas on one socket cannot route around one that is still loading).",
    )
    gil_switch_interval_ms: float = Field(
        default=5.0,
        gt=0,
        le=100,
        description="How long a busy thread keeps the GIL before one that waits for it gets it "
        "(sys.setswitchinterval; 5 is Python's own): a worker finishing a localization waits "
        "up to this long behind an event loop busy answering other requests.",
    )
    localizer_process: bool = Field(
        default=True,
        description="Run the localizer in a child process of its own: in the server's process "
        "the localize work shares the GIL with the event loop and, taking it back some 150 "
        "times an answer, waits behind the loop each time it is busy (service/localize_process.py)."
        " false keeps it in a worker thread, as a test's injected localizer always is.",
    )
    localizer_processes: int = Field(
        default=1,
        ge=1,
        le=16,
        description="How many localizer child processes (with localizer_process): each "
        "answers one map at a time, each map alone (the same bytes whichever child), and a "
        "request goes to the one with the fewest in flight. More answer more maps at once on "
        "a machine with CPUs to spare; each holds its own copy of the models (~260 MB).",
    )
    completer: CompleterConfig = Field(default_factory=CompleterConfig)
    llm: LLMConfig = Field(default_factory=LLMConfig)
    localizer: LocalizerConfig = Field(default_factory=LocalizerConfig)
    limits: Limits = Field(default_factory=Limits)
    backpressure: Backpressure = Field(default_factory=Backpressure)

    @field_validator("api_key")
    @classmethod
    def _blank_key_is_no_key(cls, key: SecretStr | None) -> SecretStr | None:
        # An empty THINKBOT_API_KEY= in a compose file means "no key", not "the empty key".
        if key is not None and not key.get_secret_value().strip():
            return None
        return key


def _default_text(value: object) -> str:
    if value is None:
        return "unset"
    if isinstance(value, SecretStr):
        return "(secret)"
    return f"`{getattr(value, 'value', value)}`"


def settings_rows() -> list[tuple[str, str, str]]:
    """``(variable, default, description)`` for every ``THINKBOT_*`` setting, in order.

    The README's configuration table is generated from this, and a test keeps them equal.
    """
    rows: list[tuple[str, str, str]] = []
    for name, field in Settings.model_fields.items():
        section = field.annotation
        if isinstance(section, type) and issubclass(section, BaseModel):
            for sub, sub_field in section.model_fields.items():
                rows.append(
                    (
                        f"THINKBOT_{name.upper()}__{sub.upper()}",
                        _default_text(sub_field.get_default(call_default_factory=True)),
                        sub_field.description or "",
                    )
                )
        else:
            rows.append(
                (
                    f"THINKBOT_{name.upper()}",
                    _default_text(field.get_default(call_default_factory=True)),
                    field.description or "",
                )
            )
    return rows


def settings_table() -> str:
    """The configuration table as Markdown."""
    lines = ["| variable | default | meaning |", "|---|---|---|"]
    for variable, default, description in settings_rows():
        lines.append(f"| `{variable}` | {default} | {description.replace('|', '/')} |")
    return "\n".join(lines)


# Read by the client, not by the service.
_CLIENT_VARIABLES = frozenset({"THINKBOT_BASE_URL"})
# Read by other parts of the project (the ALFRED reader's cache, the tests' ALFRED data and
# snapshots, the scripts): set for them, not typos of a service setting.
_PROJECT_VARIABLES = frozenset(
    {
        "THINKBOT_CACHE",
        "THINKBOT_ALFRED",
        "THINKBOT_UPDATE_SNAPSHOTS",
        "THINKBOT_DEMO_PORT",
        "THINKBOT_REINSTALL",
    }
)


def unknown_variables(environ: Mapping[str, str]) -> list[str]:
    """``THINKBOT_*`` variables that are no setting: usually a typo that would otherwise be
    ignored in silence (``THINKBOT_LIMIT__MAX_BODY_BYTES``)."""
    known = {row[0] for row in settings_rows()} | _CLIENT_VARIABLES | _PROJECT_VARIABLES
    return sorted(
        name
        for name in environ
        if name.upper().startswith("THINKBOT_") and name.upper() not in known
    )
