#!/usr/bin/env bash
# The project's one test command (README "Quick start", and .ci/run):
# sets up the venv, installs everything, then lint, format check, types, tests.
#   bash scripts/test.sh            # everything
#   bash scripts/test.sh -k client  # extra arguments go to pytest
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

VENV="${VIRTUAL_ENV:-$ROOT/.venv}"
if [[ ! -x "$VENV/bin/python" ]]; then
    echo "== creating $VENV"
    python3.11 -m venv "$VENV" 2>/dev/null || python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
    || { echo "ThinkBot needs Python >= 3.11 (found $("$PY" -V))" >&2; exit 1; }

echo "== installing (torch, llama-cpp-python, thinkbot[all])"
"$PY" -m pip install -q --upgrade pip
# A local CPU wheel on these machines; an open range would pull a multi-GB CUDA build.
"$PY" -m pip install -q torch==2.13.0
if ! "$PY" -c 'import llama_cpp' 2>/dev/null; then
    # The default build crashes here (the CPU advertises AMX it cannot run), and pip's wheel
    # cache ignores CMAKE_ARGS, hence the flags and --no-cache-dir. Compiling takes ~6 min.
    CMAKE_ARGS="-DGGML_NATIVE=OFF -DGGML_AVX2=ON -DGGML_FMA=ON -DGGML_F16C=ON -DGGML_AVX512=OFF -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF -DGGML_AMX_BF16=OFF" \
        "$PY" -m pip install -q --no-cache-dir 'llama-cpp-python[server]>=0.3.7'
fi
"$PY" -m pip install -q -e '.[all]'

echo "== ruff check"
"$PY" -m ruff check .
echo "== ruff format --check"
"$PY" -m ruff format --check .

echo "== mypy"
# The package-dir mapping (thinkbot.client -> client/) hides the packages from mypy, so
# give it a throwaway tree with the real layout, made of symlinks to the real folders.
TREE="$ROOT/build/mypy"
rm -rf "$TREE"
mkdir -p "$TREE/thinkbot"
cp thinkbot/__init__.py "$TREE/thinkbot/__init__.py"
for pkg in client service models sim agent; do
    ln -s "$ROOT/$pkg" "$TREE/thinkbot/$pkg"
done
(cd "$TREE" && "$PY" -m mypy --config-file "$ROOT/pyproject.toml" -p thinkbot)

echo "== pytest"
"$PY" -m pytest "$@"
