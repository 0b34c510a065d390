"""The committed placement priors are exactly what thinkbot.alfred.priors derives from ALFRED."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from thinkbot.alfred.priors import derive

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_committed_priors_are_reproducible_from_alfred_train(alfred_tarball: Path) -> None:
    committed = json.loads((REPO / "sim" / "data" / "alfred_priors.json").read_text())
    derived = json.loads(json.dumps(derive(alfred_tarball)))
    assert derived == committed
    assert set(derived["receptacles"]) == {"kitchen", "living_room", "bedroom", "bathroom"}
    # Only train went in: one count per train trajectory (the lite data has 6,574), none of
    # valid_seen's 251.
    assert sum(row[-1] for rows in derived["tasks"].values() for row in rows) == 6574
