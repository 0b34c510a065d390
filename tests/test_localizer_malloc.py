"""keep_freed_memory (models/localizer/malloc.py): freed blocks stay in the process, so the
next forward does not fault its pages in again; the service's localizer applies it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from thinkbot.client.schema import LocalizerModel
from thinkbot.models.localizer import malloc
from thinkbot.models.localizer.base import LocalizerConfig
from thinkbot.models.localizer.factory import ThinkBotLocalizer

# A forward's pattern in miniature, straight through libc so numpy's own caching plays no
# part: one 4 MB block (glibc's first mmap, which raises its adaptive threshold to 4 MB and
# the trim threshold to 8 MB), then rounds of four 3 MB blocks written and freed together:
# from the heap, and 12 MB free at its top, past the trim threshold, so by default each
# round hands them back and the next one faults them in again.
_PATTERN = """
import ctypes, ctypes.util, json, resource, sys
if sys.argv[1] == "keep":
    from thinkbot.models.localizer.malloc import keep_freed_memory
    assert keep_freed_memory()
libc = ctypes.CDLL(ctypes.util.find_library("c"))
libc.malloc.restype = ctypes.c_void_p
libc.malloc.argtypes = [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]
def touch(size):
    p = libc.malloc(size)
    ctypes.memset(p, 1, size)
    return p
libc.free(touch(4 << 20))
def round_():
    blocks = [touch(3 << 20) for _ in range(4)]
    for p in blocks:
        libc.free(p)
round_()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    round_()
print(json.dumps((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 10))
"""


def _faults_per_round(mode: str) -> float:
    out = subprocess.run(
        [sys.executable, "-c", _PATTERN, mode], capture_output=True, text=True, check=True
    )
    return float(json.loads(out.stdout))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_kept_memory_is_not_faulted_in_again() -> None:
    default = _faults_per_round("default")
    kept = _faults_per_round("keep")
    # 12 MB is 3,072 pages of 4 KB: glibc's default faults most of them in every round.
    assert default > 1000, default
    assert kept < 50, kept


def test_the_service_localizer_keeps_freed_memory_unless_told_not_to(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[bool] = []
    monkeypatch.setattr(malloc, "keep_freed_memory", lambda: calls.append(True) or True)
    # An empty weights folder and a baseline default: no network to load.
    base = {"weights_dir": str(tmp_path), "default_model": LocalizerModel.RANDOM}
    ThinkBotLocalizer(LocalizerConfig(**base))
    assert calls == [True]
    ThinkBotLocalizer(LocalizerConfig(**base, keep_freed_memory=False))
    assert calls == [True]
