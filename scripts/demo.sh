#!/usr/bin/env bash
# The README's main job: installs ThinkBot (service + simulator), then `thinkbot demo`:
# starts the service on 127.0.0.1, runs a handful of GridHome episodes through it over HTTP,
# prints SR/GC/PLWSR/PLWGC and writes a GIF of one episode with the localizer's heatmaps.
#   bash scripts/demo.sh                 # defaults (5 episodes, thinkbot-demo/)
#   bash scripts/demo.sh --episodes 10   # extra arguments go to `thinkbot demo`
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck source=scripts/setup.sh
source "$ROOT/scripts/setup.sh" service,sim

exec "$VENV/bin/thinkbot" demo "$@"
