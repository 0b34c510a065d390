"""The one vocabulary ties the wire enum, GridHome's classes, the completer's knowledge and the
names people use: every class has a capability row, every GridHome difference is listed (and
real), and every name a generator writes reads back as the class it names."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from thinkbot.vocabulary import (
    CAPABILITIES,
    GRIDHOME_CLASSES,
    GRIDHOME_DIFFERS,
    LOCALIZER_TRAINING_NAMES,
    PHRASES,
    SLICED,
    WRITTEN_NAMES,
    Cap,
    ObjectClass,
    camel_words,
    caps,
    gridhome_caps,
    has,
    piece_of,
    whole_of,
    written_names,
)

# The capabilities GridHome's class table reads (ClassInfo field -> flag). LID, STARTS_OPEN and
# WASHER are the expert's habits, which only the completer reads.
SIM_FIELDS = {
    "pickupable": Cap.PICKUP,
    "receptacle": Cap.RECEPTACLE,
    "openable": Cap.OPENABLE,
    "toggleable": Cap.TOGGLE,
    "sliceable": Cap.SLICEABLE,
    "slicer": Cap.KNIFE,
    "heat_source": Cap.HEATER,
    "cold_source": Cap.COOLER,
    "water_source": Cap.WATER,
    "light_source": Cap.LIGHT,
}
SIM_READS = Cap.NONE
for _flag in SIM_FIELDS.values():
    SIM_READS |= _flag


def test_the_vocabulary_is_a_leaf_that_imports_nothing_heavy() -> None:
    code = "import sys, json, thinkbot.vocabulary; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    loaded = json.loads(out)
    ours = [m for m in loaded if m.startswith("thinkbot") and m != "thinkbot.vocabulary"]
    assert ours == ["thinkbot"], ours
    assert not [m for m in loaded if m.split(".")[0] in ("numpy", "pydantic", "torch")]


def test_the_wire_enum_is_the_vocabulary_and_every_class_has_a_capability_row() -> None:
    from thinkbot.client.schema import ObjectClass as WireClass

    assert WireClass is ObjectClass
    assert set(CAPABILITIES) == set(ObjectClass)
    assert caps(ObjectClass.Window) == Cap.NONE  # scenery affords nothing, by its own row


def test_every_gridhome_difference_is_real_and_says_why() -> None:
    for cls, d in GRIDHOME_DIFFERS.items():
        assert len(d.why) > 20, cls
        if d.absent:
            assert d.adds == d.drops == Cap.NONE, cls
            with pytest.raises(KeyError, match=cls.value):
                gridhome_caps(cls)
            continue
        assert d.adds | d.drops != Cap.NONE, f"{cls}: a row that changes nothing"
        assert not d.adds & caps(cls), f"{cls} already affords {d.adds & caps(cls)}"
        assert d.drops & caps(cls) == d.drops, f"{cls} does not afford {d.drops}"
    # The case the issue names: a box opens in GridHome, and is a lid to ALFRED's expert.
    assert has(ObjectClass.Box, Cap.LID) and not has(ObjectClass.Box, Cap.OPENABLE)
    assert gridhome_caps(ObjectClass.Box) & Cap.OPENABLE
    assert not gridhome_caps(ObjectClass.Box) & Cap.LID


def test_gridhome_builds_exactly_its_classes_and_every_difference_is_listed() -> None:
    from thinkbot.sim.capabilities import CLASSES

    assert set(CLASSES) == set(GRIDHOME_CLASSES)
    differs = set()
    for name, info in CLASSES.items():
        cls = ObjectClass(name)
        sim = Cap.NONE
        for field_name, flag in SIM_FIELDS.items():
            if getattr(info, field_name):
                sim |= flag
        assert sim == gridhome_caps(cls) & SIM_READS, name
        if sim != caps(cls) & SIM_READS:
            differs.add(cls)
    listed = {
        c for c, d in GRIDHOME_DIFFERS.items() if not d.absent and (d.adds | d.drops) & SIM_READS
    }
    assert differs == listed
    assert CLASSES["Box"].openable and CLASSES["Box"].movable_receptacle


def _names_class(text: str, cls: str) -> bool:
    """Whether some phrase inside ``text`` (whole words) has ``cls`` among its candidates."""
    padded = f" {text.lower()} "
    return any(
        cls in candidates and re.search(rf"(?<= ){re.escape(phrase)}(?= )", padded)
        for phrase, candidates in PHRASES.items()
    )


def test_every_phrase_resolves_to_wire_classes_and_every_written_name_reads_back() -> None:
    for phrase, candidates in PHRASES.items():
        assert phrase == phrase.lower().strip() and candidates, phrase
        assert all(isinstance(c, ObjectClass) for c in candidates), phrase
    assert PHRASES["lamp"] == (ObjectClass.DeskLamp, ObjectClass.FloorLamp)
    assert PHRASES["butter knives"] == (ObjectClass.ButterKnife,)
    for table in (WRITTEN_NAMES, LOCALIZER_TRAINING_NAMES):
        for cls, names in table.items():
            assert cls in GRIDHOME_CLASSES, cls
            for name in names:
                assert _names_class(name, cls), f"{name!r} does not read as {cls}"
    for cls in GRIDHOME_CLASSES:
        assert _names_class(written_names(cls)[0], cls), cls
    # "X of Y" is read by its head noun X unless the whole phrase is in the table: "a bottle
    # of soap" was a wine bottle (GridHome valid_seen 108, "a pair of bottles of soap").
    for cls, names in WRITTEN_NAMES.items():
        for name in names:
            if " of " in name:
                assert cls in PHRASES.get(name.lower(), ()), name


def test_camel_words_and_sliced_pieces() -> None:
    assert camel_words("ButterKnife") == "butter knife"
    assert camel_words("CounterTop") == "counter top"
    assert camel_words("TVStand") == "tvstand"  # a run of capitals stays one word
    for whole, piece in SLICED.items():
        assert piece_of(whole) == piece.value
        assert whole_of(piece.value) == (whole.value, True)
        assert has(whole, Cap.SLICEABLE) and has(piece, Cap.PICKUP)
    assert whole_of("Apple") == ("Apple", False)
    assert whole_of("MugSliced") == ("MugSliced", False)  # no such piece
    with pytest.raises(KeyError, match="Mug"):
        piece_of("Mug")
    gridhome_sliceable = {c for c in GRIDHOME_CLASSES if gridhome_caps(c) & Cap.SLICEABLE}
    assert gridhome_sliceable == set(SLICED) - {ObjectClass.Egg}
