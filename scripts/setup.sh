#!/usr/bin/env bash
# Creates or reuses the venv and installs ThinkBot with the given extras (default: all).
# Sourced by scripts/test.sh, scripts/demo.sh and scripts/sample_request.sh; sets VENV and PY.
#   source scripts/setup.sh all        # everything (tests, CI)
#   source scripts/setup.sh service,sim
# Each step is skipped when what it installs is already there at the right version, so a
# second run takes about a second. THINKBOT_REINSTALL=1 forces every step again;
# TORCH_INDEX_URL picks the index torch comes from (README "Torch: CPU or CUDA build").
set -euo pipefail

THINKBOT_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
EXTRAS="${1:-all}"
VENV="${VIRTUAL_ENV:-$THINKBOT_ROOT/.venv}"
TORCH_VERSION="2.13.0"
LLAMA_REQUIREMENT="llama-cpp-python[server]>=0.3.7"
if [[ ! -x "$VENV/bin/python" ]]; then
    echo "== creating $VENV"
    if command -v python3.11 >/dev/null; then python3.11 -m venv "$VENV"; else python3 -m venv "$VENV"; fi
fi
PY="$VENV/bin/python"
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
    || { echo "ThinkBot needs Python >= 3.11 (found $("$PY" -V))" >&2; exit 1; }
REINSTALL="${THINKBOT_REINSTALL:-0}"

installed_version() {  # prints the installed version of a distribution, or nothing
    "$PY" -c 'import importlib.metadata as m, sys
try: print(m.version(sys.argv[1]))
except m.PackageNotFoundError: pass' "$1"
}

# torch first, pinned: an open range would resolve to the multi-GB CUDA build.
TORCH_HAVE="$(installed_version torch)"
if [[ "$REINSTALL" == 1 || "${TORCH_HAVE%%+*}" != "$TORCH_VERSION" ]]; then  # 2.13.0+cpu is 2.13.0
    echo "== installing torch==$TORCH_VERSION (a few hundred MB for the CPU build, a few GB for CUDA)"
    "$PY" -m pip install ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"} "torch==$TORCH_VERSION"
fi

# llama-cpp-python compiles llama.cpp from source. Its default build targets whatever the CPU
# advertises and crashes on CPUs that advertise AMX they cannot run, so it is built with the
# portable flags of models/completer/llama_cpp_check.py, and without pip's wheel cache, which
# ignores CMAKE_ARGS. An installed build is kept when it passes the same check.
LLAMA_CHECK="$THINKBOT_ROOT/models/completer/llama_cpp_check.py"
if [[ "$EXTRAS" == *all* || "$EXTRAS" == *llm* ]]; then
    if [[ "$REINSTALL" == 1 ]] || ! "$PY" "$LLAMA_CHECK" --quiet; then
        if [[ -n "$(installed_version llama-cpp-python)" ]]; then
            echo "== llama-cpp-python is installed but fails the check; rebuilding it:"
            "$PY" "$LLAMA_CHECK" || true
            "$PY" -m pip uninstall -y -q llama-cpp-python
        fi
        echo "== compiling llama.cpp for llama-cpp-python: about 6 minutes on 2 idle cores, longer on"
        echo "   a busy machine; meanwhile pip prints 'still running...'."
        echo "   CMAKE_ARGS=$("$PY" "$LLAMA_CHECK" --cmake-args)"
        CMAKE_ARGS="$("$PY" "$LLAMA_CHECK" --cmake-args)" \
            "$PY" -m pip install --no-cache-dir --progress-bar off "$LLAMA_REQUIREMENT" \
            | { grep --line-buffered -v '^Requirement already satisfied' || true; }
        "$PY" "$LLAMA_CHECK"
    fi
fi

# The project itself, editable. A stamp in the venv records what pyproject.toml looked like
# at the last install of these extras: unchanged, there is nothing for pip to do.
STAMP_DIR="$VENV/.thinkbot-installed"
STAMP_WANT="$(cd "$THINKBOT_ROOT" && "$PY" -c 'import hashlib, sys
print(hashlib.sha256(open("pyproject.toml", "rb").read()).hexdigest(), sys.argv[1])' "$THINKBOT_ROOT")"
stamp_matches() {  # the install of extras $1 is current
    [[ -f "$STAMP_DIR/$1" && "$(cat "$STAMP_DIR/$1")" == "$STAMP_WANT" ]]
}
if [[ "$REINSTALL" == 1 ]] || ! { stamp_matches "$EXTRAS" || stamp_matches all; }; then
    echo "== installing thinkbot[$EXTRAS] into $VENV (editable; about a minute the first time)"
    "$PY" -m pip install --progress-bar off -e "$THINKBOT_ROOT[$EXTRAS]" \
        | { grep --line-buffered -v '^Requirement already satisfied' || true; }
    mkdir -p "$STAMP_DIR"
    echo "$STAMP_WANT" >"$STAMP_DIR/$EXTRAS"
else
    echo "== thinkbot[$EXTRAS] is installed in $VENV and pyproject.toml is unchanged: nothing to install"
fi
