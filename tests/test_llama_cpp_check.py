"""The llama.cpp check names the fix: on the real build here, and on faults injected with
stand-in interpreters (a crashing native library cannot be built on purpose in a test)."""

from __future__ import annotations

import importlib.util
import signal
import socket
import subprocess
import sys
import time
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


needs_llama = pytest.mark.skipif(
    importlib.util.find_spec("llama_cpp") is None, reason="llama-cpp-python is not installed"
)


@needs_llama
def test_the_installed_build_loads_and_runs_a_token() -> None:
    from thinkbot.models.completer.llm import bundled_gguf

    version = check_llama_cpp(model=bundled_gguf())
    assert version[0].isdigit()


@pytest.mark.slow
@needs_llama
def test_llm_server_serves_the_bundled_model_and_stops_with_its_parent() -> None:
    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [str(Path(sys.executable).parent / "thinkbot"), "llm-server", "--port", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = f"http://127.0.0.1:{port}/v1/models"
    try:
        deadline = time.monotonic() + 120
        while True:
            assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
            try:
                if httpx.get(url, timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "llama.cpp server not ready in 120 s"
            time.sleep(0.5)
        assert proc.stdout is not None
        assert f"THINKBOT_LLM__BASE_URL=http://127.0.0.1:{port}/v1" in proc.stdout.readline()
    finally:
        proc.terminate()  # a supervisor's SIGTERM: the server child goes too
        proc.wait(timeout=30)
    with pytest.raises(httpx.HTTPError):
        httpx.get(url, timeout=2)


def test_llm_server_refuses_a_missing_model_with_a_message(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from thinkbot.cli.app import app

    result = CliRunner().invoke(app, ["llm-server", "--model", str(tmp_path / "none.gguf")])
    assert result.exit_code == 2
    assert "no GGUF file at" in result.output
