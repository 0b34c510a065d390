"""The llama.cpp check names the fix: on the real build here, and on faults injected with
stand-in interpreters (a crashing native library cannot be built on purpose in a test)."""

from __future__ import annotations

import importlib.util
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from thinkbot.models.completer.llama_cpp_check import (
    CMAKE_ARGS,
    LlamaCppUnavailable,
    check_llama_cpp,
    explain_exit,
)

ROOT = Path(__file__).resolve().parent.parent
CHECK = ROOT / "models" / "completer" / "llama_cpp_check.py"


def _fake_python(tmp_path: Path, body: str) -> str:
    """A stand-in interpreter for fault injection: a shell script that ignores its
    arguments and does ``body`` (dies of a signal, or prints what a missing module prints)."""
    exe = tmp_path / "python"
    exe.write_text(f"#!/bin/sh\n{body}\n")
    exe.chmod(0o755)
    return str(exe)


def test_a_crashing_native_library_is_named_with_the_rebuild(tmp_path: Path) -> None:
    fake = _fake_python(tmp_path, "kill -ILL $$")
    with pytest.raises(LlamaCppUnavailable) as caught:
        check_llama_cpp(python=fake)
    message = str(caught.value)
    assert "crashed (SIGILL)" in message
    assert f'CMAKE_ARGS="{" ".join(CMAKE_ARGS)}"' in message
    assert "--no-cache-dir --force-reinstall --no-deps" in message  # over the broken build
    assert fake in message  # the interpreter to reinstall into


def test_a_missing_package_is_named_with_the_install(tmp_path: Path) -> None:
    fake = _fake_python(
        tmp_path, "echo \"ModuleNotFoundError: No module named 'llama_cpp'\" >&2; exit 1"
    )
    with pytest.raises(LlamaCppUnavailable, match="not installed") as caught:
        check_llama_cpp(python=fake)
    assert "--force-reinstall" not in str(caught.value)  # nothing to replace
    assert "-DGGML_AMX_TILE=OFF" in str(caught.value)


def test_a_server_that_died_is_explained_the_same_way() -> None:
    why = explain_exit(-signal.SIGILL, "llama_model_load: ...\n")
    assert "SIGILL" in why and "-DGGML_NATIVE=OFF" in why
    other = explain_exit(1, "Traceback ...\nValueError: bad model path\n")
    assert "bad model path" in other and "exited with 1" in other


def test_the_cmake_args_come_from_the_file_without_the_project() -> None:
    # setup.sh runs the file before ThinkBot is installed: plain python, no imports of ours.
    done = subprocess.run(
        [sys.executable, "-I", str(CHECK), "--cmake-args"],
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    )
    assert done.stdout.split() == list(CMAKE_ARGS)


@pytest.mark.skipif(
    importlib.util.find_spec("llama_cpp") is None, reason="llama-cpp-python is not installed"
)
def test_the_installed_build_loads_and_runs_a_token() -> None:
    from thinkbot.models.completer.llm import bundled_gguf

    version = check_llama_cpp(model=bundled_gguf())
    assert version[0].isdigit()
