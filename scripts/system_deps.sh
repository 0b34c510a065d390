#!/usr/bin/env bash
# Debian packages some tests and benchmarks drive for real (a browser, a load generator, a
# container engine). Sourced by scripts/test.sh; installs only what is missing, and only when
# it can (root with apt-get); otherwise the tests that need a package skip and say which.
#   bash scripts/system_deps.sh            # install what is missing
set -euo pipefail

# One row per package: the command it provides, then the Debian package, then who needs it.
SYSTEM_DEPS=(
    "hey hey bench/ load generator (resends a 503 at once)"
    "wrk wrk bench/ load generator (bench/wrk_retry.lua waits each 503's Retry-After-Ms)"
    "chromium chromium tests/test_viewer_browser.py (the episode viewer) and tests/test_service_docs_browser.py (/docs offline), via Playwright"
    "podman podman container engine for scripts/container.sh (no daemon; docker needs dockerd)"
    "runc runc OCI runtime podman can use under cgroup v1/v2 hybrid, where crun cannot"
    "mmdebstrap mmdebstrap Debian base image for scripts/container.sh when none can be pulled (faster than debootstrap, which it falls back to)"
)

missing=()
for row in "${SYSTEM_DEPS[@]}"; do
    read -r cmd pkg _ <<<"$row"
    command -v "$cmd" >/dev/null 2>&1 || missing+=("$pkg")
done
if ((${#missing[@]})); then
    if [[ "$(id -u)" == 0 ]] && command -v apt-get >/dev/null; then
        echo "== installing Debian packages: ${missing[*]}"
        apt-get update -qq >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    else
        echo "== not root or no apt-get: skipping Debian packages ${missing[*]} (their tests skip)"
    fi
fi
