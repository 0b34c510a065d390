"""The paper's Table 2 rows as agent configurations.

Each row changes one thing about how the executor gets its two answers: which sub-goals
to do (the completer backend) and where the object is (the localizer model, frontier
exploration without the localizer, or the simulator's ground truth).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from thinkbot.client.schema import CompleterBackend, LocalizerModel


class LocationSource(StrEnum):
    LOCALIZER = "localizer"  # POST /localize with the row's model
    FRONTIER = "frontier"  # agent-side nearest-frontier exploration, no /localize call
    ORACLE = "oracle"  # object positions read from the simulator state


@dataclass(frozen=True)
class Ablation:
    """One evaluation row: what answers the completer and the localizer questions."""

    name: str
    label: str  # the row name in the paper's Table 2
    backend: CompleterBackend | None  # None: the server's default completer
    location: LocationSource
    model: LocalizerModel | None = None  # for LocationSource.LOCALIZER; None = server default
    in_table: bool = True  # one of the paper's Table 2 rows (what ``--ablation all`` runs)


ABLATIONS: dict[str, Ablation] = {
    a.name: a
    for a in (
        Ablation(
            "full",
            "ThinkBot",
            CompleterBackend.KNOWLEDGE,
            LocationSource.LOCALIZER,
            LocalizerModel.FULL,
        ),
        # The paper's row: FILM/Prompter's template planner (stated actions plus the task
        # type's heat/cool/clean/slice/look chains), without the recovery of unstated steps.
        Ablation(
            "no-completer",
            "w/o Instruction Completer",
            CompleterBackend.TEMPLATE,
            LocationSource.LOCALIZER,
            LocalizerModel.FULL,
        ),
        # A stricter strawman kept for comparison: one primitive per step, no chains.
        Ablation(
            "no-completer-literal",
            "w/o Instruction Completer (literal, one action per step)",
            CompleterBackend.LITERAL,
            LocationSource.LOCALIZER,
            LocalizerModel.FULL,
            in_table=False,
        ),
        Ablation(
            "no-localizer",
            "w/o Object Localizer",
            CompleterBackend.KNOWLEDGE,
            LocationSource.FRONTIER,
        ),
        Ablation(
            "no-graph",
            "w/o Object Correlation Graph",
            CompleterBackend.KNOWLEDGE,
            LocationSource.LOCALIZER,
            LocalizerModel.NO_GRAPH,
        ),
        Ablation(
            "random-location",
            "Random location",
            CompleterBackend.KNOWLEDGE,
            LocationSource.LOCALIZER,
            LocalizerModel.RANDOM,
        ),
        Ablation(
            "gt-location", "Groundtruth Location", CompleterBackend.KNOWLEDGE, LocationSource.ORACLE
        ),
    )
}


def table_rows() -> list[str]:
    """The names ``--ablation all`` runs: the paper's Table 2 rows, in its order."""
    return [name for name, a in ABLATIONS.items() if a.in_table]


def get_ablation(name: str) -> Ablation:
    """The row called ``name``; a clear error lists the valid names."""
    try:
        return ABLATIONS[name]
    except KeyError:
        raise ValueError(
            f"unknown ablation {name!r}; choose one of: {', '.join(ABLATIONS)} (or 'all')"
        ) from None
