#!/usr/bin/env bash
# The project's one test command (README "Quick start", and .ci/run): sets up the venv
# (.venv, or $VIRTUAL_ENV), installs thinkbot[all], then lint, format check, types, tests.
#   bash scripts/test.sh            # everything
#   bash scripts/test.sh -k client  # extra arguments go to pytest
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck source=scripts/setup.sh
source "$ROOT/scripts/setup.sh" all
bash "$ROOT/scripts/system_deps.sh"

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
ln -s "$ROOT/thinkbot/vocabulary.py" "$TREE/thinkbot/vocabulary.py"
for pkg in client service models sim agent; do
    ln -s "$ROOT/$pkg" "$TREE/thinkbot/$pkg"
done
# The packages that live inside thinkbot/ itself (cli, lab, ...).
for init in thinkbot/*/__init__.py; do
    pkg="$(dirname "$init")"
    ln -s "$ROOT/$pkg" "$TREE/$pkg"
done
(cd "$TREE" && "$PY" -m mypy --config-file "$ROOT/pyproject.toml" -p thinkbot)

echo "== pytest"
"$PY" -m pytest "$@"
