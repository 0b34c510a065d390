"""The README's examples, run as written against a real ``thinkbot serve`` on 127.0.0.1.

Everything is read from README.md itself, so the test follows the README as it changes: the
``thinkbot serve`` command of the Quick start, every fenced ``bash`` block that calls ``curl``,
and every ``python`` block. The only change made to them is the port: README's 8000 becomes a
free one, since other services may hold 8000. What each answer must show is also the README's:
the ``# {...}`` comment after a command, the fields the "The answer has ..." sentence after a
block names, the metric names the sentence before a block names, how many cells an example
"returns", and the ``text`` block a Python example prints (numbers with decimals compare
loosely: scores and latencies vary in their last digits).
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
README_URL = "http://127.0.0.1:8000"
_FENCE = re.compile(r"^( *)```(\w*)\n(.*?)^\1```$", re.S | re.M)  # also indented, in lists
_FLOAT = re.compile(r"\d+\.\d+(?:e-?\d+)?")
_NUMBERS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5}


@dataclass
class Block:
    lang: str
    code: str
    before: str  # the prose paragraph just above the block
    after: str  # the prose (and shown output) up to the next example to run or heading


def readme_blocks(text: str) -> list[Block]:
    blocks: list[Block] = []
    matches = list(_FENCE.finditer(text))
    for i, m in enumerate(matches):
        start_prev = matches[i - 1].end() if i else 0
        before = text[start_prev : m.start()].rstrip().split("\n\n")[-1]
        # up to the next example to run: a ```text block between is this one's output
        runnable = [n for n in matches[i + 1 :] if n.group(2) in ("bash", "python")]
        end_next = runnable[0].start() if runnable else len(text)
        after = re.split(r"^#", text[m.end() : end_next], maxsplit=1, flags=re.M)[0]
        blocks.append(Block(m.group(2), textwrap.dedent(m.group(3)), before, after))
    return blocks


BLOCKS = readme_blocks(README.read_text())


def curl_commands(code: str) -> list[str]:
    """One command per line that starts with ``curl``, with the lines that continue it."""
    commands: list[str] = []
    for line in code.splitlines(keepends=True):
        if line.startswith("curl "):
            commands.append(line)
        elif commands:
            commands[-1] += line
    return commands


def _serve_command() -> list[str]:
    text = README.read_text()
    found = re.search(r"`((?:\S*/)?thinkbot serve [^`]*)`", text)
    assert found is not None, "README.md no longer says how to run `thinkbot serve`"
    args = shlex.split(found.group(1))
    # .venv/bin/thinkbot in the README; the one of the interpreter running the tests here
    # (CI may use another venv through $VIRTUAL_ENV).
    args[0] = str(Path(sys.executable).parent / "thinkbot")
    return args


@pytest.fixture(scope="module")
def readme_server(
    start_server: Callable[[list[str]], AbstractContextManager[str]],
) -> Iterator[str]:
    args = _serve_command()
    assert args[-2:] == ["--port", "8000"] and "127.0.0.1" in args, args
    with start_server([*args[:-1], "{port}"]) as url:
        yield url


def _keys_and_strings(doc: Any) -> set[str]:
    found: set[str] = set()
    if isinstance(doc, dict):
        for k, v in doc.items():
            found.add(k)
            found |= _keys_and_strings(v)
    elif isinstance(doc, list):
        for v in doc:
            found |= _keys_and_strings(v)
    elif isinstance(doc, str):
        found.add(doc)
    return found


def promised_fields(after: str) -> list[str]:
    """The field names the "The answer has ..." sentence promises (not the optional ones)."""
    m = re.search(r"The answer has (.*?)\.(?:\s|$)", after, re.S)
    if m is None:
        return []
    sentence = m.group(1)
    return [
        name
        for name in re.findall(r"(?<!optional )`([a-z_]+)`", sentence)
        if not re.search(rf"optional `{name}`", sentence)
    ]


def _run(command: str, url: str) -> str:
    done = subprocess.run(
        ["bash", "-c", command.replace(README_URL, url)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert done.returncode == 0, (command, done.stderr)
    assert done.stdout.strip(), f"no output from: {command}"
    return done.stdout


CURL_BLOCKS = [b for b in BLOCKS if b.lang == "bash" and curl_commands(b.code)]
PYTHON_BLOCKS = [b for b in BLOCKS if b.lang == "python"]


def test_the_readme_has_examples_to_run() -> None:
    assert len(CURL_BLOCKS) >= 4 and PYTHON_BLOCKS
    assert "/complete" in " ".join(b.code for b in CURL_BLOCKS)


@pytest.mark.slow  # the first one starts the server (about 10 s)
@pytest.mark.skipif(shutil.which("curl") is None, reason="needs curl (Debian package curl)")
@pytest.mark.parametrize(
    "block",
    CURL_BLOCKS,
    ids=[curl_commands(b.code)[0].split()[2].removeprefix(README_URL) for b in CURL_BLOCKS],
)
def test_curl_example_answers_as_the_readme_says(block: Block, readme_server: str) -> None:
    for command in curl_commands(block.code):
        out = _run(command, readme_server)
        try:
            doc = json.loads(out)
        except json.JSONDecodeError:
            doc = None
        if doc is None:  # a text answer (Prometheus): it has the names the README lists
            names = re.findall(r"`(thinkbot_[a-z_]+)", block.before)
            assert names, "a text answer without the names it should carry in the README"
            for name in names:
                assert name in out, (name, out[:500])
            continue
        # a problem document (RFC 9457) has an integer status; /healthz's is a word
        status = doc.get("status") if isinstance(doc, dict) else None
        assert not (isinstance(status, int) and status >= 400), doc
        first = command.splitlines()[0]
        if "#" in first:  # `curl ... # {"status":"ok", ...}`: exactly that answer
            assert doc == json.loads(first.split("#", 1)[1]), (first, doc)
        present = _keys_and_strings(doc)
        for name in promised_fields(block.after):
            assert name in present, (name, doc)
        cells = re.search(r"the example above returns (\w+) cells?", block.after)
        if cells is not None:
            assert len(doc["top_k"]) == _NUMBERS.get(cells.group(1), -1), doc["top_k"]


def _loosely(text: str) -> list[str]:
    return [_FLOAT.sub("<num>", line.rstrip()) for line in text.strip().splitlines()]


@pytest.mark.slow
@pytest.mark.parametrize("block", PYTHON_BLOCKS)
def test_python_example_prints_what_the_readme_shows(block: Block, readme_server: str) -> None:
    done = subprocess.run(
        [sys.executable, "-c", block.code.replace(README_URL, readme_server)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == "", done.stderr  # no warnings either
    shown = next((b for b in BLOCKS if b.lang == "text" and b.before in block.after), None)
    assert shown is not None, "the README shows no output (a ```text block) for this example"
    assert _loosely(done.stdout) == _loosely(shown.code)


def test_the_llama_flags_in_the_readme_are_the_checks() -> None:
    from thinkbot.models.completer.llama_cpp_check import CMAKE_ARGS, REQUIREMENT

    install = next(b.code for b in BLOCKS if "CMAKE_ARGS=" in b.code)
    flags = re.search(r'CMAKE_ARGS="([^"]*)"', install)
    assert flags is not None and flags.group(1).split() == list(CMAKE_ARGS)
    assert REQUIREMENT in install
    setup = (ROOT / "scripts" / "setup.sh").read_text()
    # setup.sh builds with the module's flags; an image that builds llama.cpp states them
    # again (the image serves the `service` extra, without llama.cpp, since issue 15)
    assert 'CMAKE_ARGS="$("$PY" "$LLAMA_CHECK" --cmake-args)"' in setup
    dockerfile = (ROOT / "Dockerfile").read_text()
    docker = re.search(r'^ENV CMAKE_ARGS="([^"]*)"', dockerfile, re.M)
    if docker is not None or "llama" in dockerfile.lower():
        assert docker is not None and docker.group(1).split() == list(CMAKE_ARGS)


def test_the_alfred_skip_message_is_the_one_the_readme_quotes(
    alfred_skip_message: Callable[[Path], str],
) -> None:
    text = README.read_text()
    section = text[text.index("## ALFRED data") :]
    quoted = re.search(r"skips with the same message:\s*`([^`]*)`", section)
    assert quoted is not None, "README's 'ALFRED data' no longer quotes the skip message"
    assert " ".join(quoted.group(1).split()) == alfred_skip_message(Path("<path>"))
