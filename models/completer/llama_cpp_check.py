"""Is llama-cpp-python's native library usable here, and if not, what fixes it.

``pip install "thinkbot[llm]"`` compiles llama.cpp from source. Its default build targets
every instruction the build machine's CPU advertises, and some CPUs (virtual machines above
all) advertise AMX or AVX-512 they cannot run: the library then dies with SIGILL, killing
the Python process that loaded it with no Python error. So the check runs in a child
process, and every failure is reported with the command that fixes it: a rebuild with the
portable ``CMAKE_ARGS`` below, without pip's wheel cache (which ignores ``CMAKE_ARGS``).

Callers: ``scripts/setup.sh`` (``--cmake-args`` for its build, then the check), whoever starts
a llama.cpp server (``check_llama_cpp`` before, ``explain_exit`` when it died), and a person:
``python -m thinkbot.models.completer.llama_cpp_check``. This module imports nothing of
ThinkBot, so setup.sh can run it as a file before the project is installed.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "CMAKE_ARGS",
    "LlamaCppUnavailable",
    "check_llama_cpp",
    "explain_exit",
    "fix_command",
]

# Portable x86-64 build: AVX2/FMA/F16C (every x86 CPU of the last decade), no AVX-512 and no
# AMX (advertised by CPUs and hypervisors that then fault on them).
CMAKE_ARGS = (
    "-DGGML_NATIVE=OFF",
    "-DGGML_AVX2=ON",
    "-DGGML_FMA=ON",
    "-DGGML_F16C=ON",
    "-DGGML_AVX512=OFF",
    "-DGGML_AMX_TILE=OFF",
    "-DGGML_AMX_INT8=OFF",
    "-DGGML_AMX_BF16=OFF",
)
REQUIREMENT = "llama-cpp-python[server]>=0.3.7"
MIN_VERSION = (0, 3, 7)

# The child: load the library, initialise the backend (CPU feature dispatch runs here), and
# when a GGUF is given, evaluate one token with it, so the compute kernels run too.
_PROBE = """
import sys
import llama_cpp
llama_cpp.llama_backend_init()
print(llama_cpp.__version__)
if len(sys.argv) > 1:
    llm = llama_cpp.Llama(model_path=sys.argv[1], n_ctx=64, n_threads=1, verbose=False)
    llm.create_completion("Hi", max_tokens=1)
"""


class LlamaCppUnavailable(RuntimeError):
    """llama-cpp-python is missing, too old, or its native library crashes; the message
    says which and gives the command that fixes it."""


def fix_command(python: str = "python", *, installed: bool = True) -> str:
    """The install that gives a working build: portable flags, no wheel cache. Over an
    installed (crashing) build only the package itself is replaced, not its dependencies."""
    replace = "--force-reinstall --no-deps " if installed else ""
    return (
        f'CMAKE_ARGS="{" ".join(CMAKE_ARGS)}" {python} -m pip install --no-cache-dir '
        f"{replace}'{REQUIREMENT}'"
    )


def explain_exit(returncode: int, output: str, python: str = "python") -> str:
    """Why a process that loaded llama.cpp (the probe, or a llama.cpp server) ended, and
    the fix. ``output`` is its stdout and stderr, of which the tail is quoted."""
    tail = output.strip()[-800:]
    fix = fix_command(python)
    if returncode < 0 and -returncode in (signal.SIGILL, signal.SIGSEGV, signal.SIGBUS):
        name = signal.Signals(-returncode).name
        return (
            f"llama.cpp's native library crashed ({name}): it was built for instructions this "
            "CPU cannot run (pip's default build targets everything the CPU advertises, AMX "
            f"included). Rebuild it with portable flags:\n  {fix}"
        )
    if "No module named 'llama_cpp'" in output:
        install = fix_command(python, installed=False)
        return (
            "llama-cpp-python is not installed (it comes with the llm extra). Install it "
            f"with portable flags, or run scripts/setup.sh:\n  {install}"
        )
    if "OSError" in output or "shared library" in output or ".so" in output:
        return (
            f"llama.cpp's native library does not load ({tail.splitlines()[-1] if tail else ''})."
            f" Rebuild it:\n  {fix}"
        )
    return f"llama.cpp exited with {returncode}:\n{tail}\nIf the build is at fault:\n  {fix}"


def _version_tuple(text: str) -> tuple[int, ...]:
    parts = []
    for piece in text.split(".")[:3]:
        digits = "".join(ch for ch in piece if ch.isdigit())
        parts.append(int(digits or 0))
    return tuple(parts)


def _bundled_model() -> Path | None:
    """The bundled SmolLM2 GGUF when ThinkBot's llm extra is installed (not yet, when
    setup.sh runs this file before installing the project)."""
    try:
        from thinkbot.models.completer.llm import bundled_gguf

        return bundled_gguf()
    except (ImportError, FileNotFoundError):
        return None


def check_llama_cpp(
    python: str | None = None, model: Path | None = None, timeout_s: float = 120.0
) -> str:
    """Loads llama.cpp in a child process of ``python`` (this interpreter by default) and,
    with ``model``, evaluates one token. Returns the installed version; raises
    ``LlamaCppUnavailable`` naming the fix when it is missing, too old or crashes."""
    exe = python or sys.executable
    # -I: neither the working directory nor PYTHONPATH can shadow a module the probe loads
    cmd = [exe, "-I", "-c", _PROBE, *([str(model)] if model is not None else [])]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as exc:
        raise LlamaCppUnavailable(
            f"the llama.cpp check did not finish in {timeout_s:.0f} s"
        ) from exc
    output = done.stdout + done.stderr
    if done.returncode != 0:
        raise LlamaCppUnavailable(explain_exit(done.returncode, output, exe))
    version = done.stdout.strip().splitlines()[0] if done.stdout.strip() else "0"
    if _version_tuple(version) < MIN_VERSION:
        raise LlamaCppUnavailable(
            f"llama-cpp-python {version} is older than {'.'.join(map(str, MIN_VERSION))}. "
            f"Upgrade it:\n  {fix_command(exe)}"
        )
    return version


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument(
        "--cmake-args", action="store_true", help="print the portable CMAKE_ARGS and exit"
    )
    parser.add_argument("--quiet", action="store_true", help="no output; only the exit status")
    args = parser.parse_args(argv)
    if args.cmake_args:
        print(" ".join(CMAKE_ARGS))
        return 0
    try:
        version = check_llama_cpp(model=_bundled_model())
    except LlamaCppUnavailable as exc:
        if not args.quiet:
            print(f"llama.cpp check failed: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"llama-cpp-python {version}: the native library loads and runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
