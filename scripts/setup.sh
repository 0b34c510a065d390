#!/usr/bin/env bash
# Creates or reuses the venv and installs ThinkBot with the given extras (default: all).
# Sourced by scripts/test.sh, scripts/demo.sh and scripts/sample_request.sh; sets PY to the
# venv's python.
#   source scripts/setup.sh all        # everything (tests, CI)
#   source scripts/setup.sh service,sim
set -euo pipefail

THINKBOT_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
EXTRAS="${1:-all}"
VENV="${VIRTUAL_ENV:-$THINKBOT_ROOT/.venv}"
if [[ ! -x "$VENV/bin/python" ]]; then
    echo "== creating $VENV"
    if command -v python3.11 >/dev/null; then python3.11 -m venv "$VENV"; else python3 -m venv "$VENV"; fi
fi
PY="$VENV/bin/python"
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
    || { echo "ThinkBot needs Python >= 3.11 (found $("$PY" -V))" >&2; exit 1; }

echo "== installing thinkbot[$EXTRAS] into $VENV"
# A local CPU wheel on these machines; an open range would pull a multi-GB CUDA build.
"$PY" -m pip install -q torch==2.13.0
if [[ "$EXTRAS" == *all* || "$EXTRAS" == *llm* ]] && ! "$PY" -c 'import llama_cpp' 2>/dev/null; then
    # The default build crashes here (the CPU advertises AMX it cannot run), and pip's
    # wheel cache ignores CMAKE_ARGS, hence the flags and --no-cache-dir (~6 min to compile).
    CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON -DGGML_AVX512=OFF -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF -DGGML_AMX_BF16=OFF" \
        "$PY" -m pip install -q --no-cache-dir 'llama-cpp-python[server]>=0.3.7'
fi
"$PY" -m pip install -q -e "$THINKBOT_ROOT[$EXTRAS]"
