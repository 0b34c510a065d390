#!/usr/bin/env bash
# Builds the ThinkBot image offline and smoke-tests it, with whichever engine this machine has.
#   bash scripts/container.sh wheelhouse  # pip wheel the `service` extra into wheelhouse/
#   bash scripts/container.sh build       # wheelhouse + base image + offline build
#   bash scripts/container.sh smoke       # run it with no network: /readyz, /complete,
#                                         # /localize, not root; prints the image size
#   bash scripts/container.sh all         # build then smoke (what CI runs)
#   bash scripts/container.sh run [ARGS]  # serve it on 127.0.0.1:${THINKBOT_PORT:-8000}; ARGS go
#                                         # to the engine's run (e.g. -e THINKBOT_API_KEY=...)
# Environment:
#   THINKBOT_IMAGE            image name (default thinkbot:local)
#   BASE_IMAGE                base image; default: the official Python 3.11 slim image when it
#                             can be pulled, else a Debian bookworm base made with debootstrap
#   THINKBOT_ENGINE           docker or podman (default: docker when its daemon answers, else
#                             podman with vfs storage and chroot isolation: no daemon needed)
#   THINKBOT_CONTAINER_CACHE  podman's storage and the bootstrapped base, kept between runs
#                             (default ~/.cache/thinkbot/container)
# Exit status 3 means no engine is usable here (the pytest wrapper skips on it).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
IMAGE="${THINKBOT_IMAGE:-thinkbot:local}"
CACHE="${THINKBOT_CONTAINER_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/thinkbot/container}"
PY="${PY:-${VIRTUAL_ENV:-$ROOT/.venv}/bin/python}"
[[ -x "$PY" ]] || PY="$(command -v python3)"
# Debian bookworm ships Python 3.11: the same interpreter the host's cp311 wheels are for.
DEBIAN_SUITE=bookworm
DEBIAN_PACKAGES=python3,python3-venv,passwd
# The image the Dockerfile defaults to, for `pull`; an engine resolves the short name.
OFFICIAL_BASE=python:3.11-slim

log() { echo "== container: $*" >&2; }
die() { echo "container.sh: $*" >&2; exit "${2:-1}"; }

# ---- the engine -------------------------------------------------------------------------
ENGINE=()
STORAGE_DRIVER=""
pick_engine() {
    local choice="${THINKBOT_ENGINE:-}"
    if [[ -z "$choice" || "$choice" == docker ]] && command -v docker >/dev/null \
        && docker info >/dev/null 2>&1; then
        ENGINE=(docker)
        return
    fi
    [[ "$choice" == docker ]] && die "THINKBOT_ENGINE=docker but no Docker daemon answers" 3
    command -v podman >/dev/null \
        || die "no container engine: no Docker daemon answers and podman is missing (Debian package podman; scripts/system_deps.sh installs it as root)" 3
    # A storage of our own keeps this project's layers apart from anyone else's. overlay
    # when this kernel and filesystem have it (root, native); vfs works anywhere but copies
    # the whole tree for every layer (measured here: 51 GB and >1 min a step for one build
    # with layers), so under vfs the build keeps no intermediate layers.
    STORAGE_DRIVER=vfs
    if podman --root "$CACHE/storage-overlay" --runroot "$CACHE/run-overlay" \
        --storage-driver overlay info >/dev/null 2>&1; then
        STORAGE_DRIVER=overlay
    fi
    ENGINE=(podman --root "$CACHE/storage-$STORAGE_DRIVER" --runroot "$CACHE/run-$STORAGE_DRIVER"
        --storage-driver "$STORAGE_DRIVER" --cgroup-manager cgroupfs --events-backend file)
    # crun cannot start containers under a cgroup v1/v2 hybrid (these VMs); runc can.
    if command -v runc >/dev/null; then ENGINE+=(--runtime "$(command -v runc)"); fi
}

engine_name() { basename "${ENGINE[0]}"; }

# Podman raises the container's open-file and process limits above the host's, which fails
# without CAP_SYS_RESOURCE (as in these VMs); the host's own soft limits always fit. Its
# HEALTHCHECK runner wants systemd timers, which a container host need not have.
run_flags() {
    if [[ "$(engine_name)" == podman ]]; then
        local nofile nproc
        nofile="$(ulimit -Sn)"
        nproc="$(ulimit -Su)"
        [[ "$nproc" == unlimited || "$nproc" -gt 4096 ]] && nproc=4096
        echo "--ulimit nofile=$nofile:$nofile --ulimit nproc=$nproc:$nproc --no-healthcheck"
    fi
}

image_id() {
    "${ENGINE[@]}" image inspect --format '{{.Id}}' "$1" 2>/dev/null || true
}

image_exists() {
    if [[ "$(engine_name)" == docker ]]; then
        docker image inspect "$1" >/dev/null 2>&1
    else
        "${ENGINE[@]}" image exists "$1"
    fi
}

# ---- the wheelhouse ---------------------------------------------------------------------
wheelhouse() {
    # The resolved wheels depend on the requirements (the base and `service` lists in
    # pyproject.toml), the interpreter and pip's configuration (indexes, constraints): a copy
    # keyed by all three is a correct wheelhouse for any checkout with the same requirements,
    # and saves the resolve (minutes on a busy host).
    local key kept
    mkdir -p "$CACHE"
    key="$({ "$PY" -c 'import tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; print(p["dependencies"], p["optional-dependencies"]["service"])'
        "$PY" -VV; "$PY" -m pip config list 2>/dev/null
        cat /etc/xdg/pip/constraints.txt 2>/dev/null || true; } | sha256sum | cut -c1-12)"
    kept="$CACHE/wheels-$key"
    find wheelhouse -maxdepth 1 -name '*.whl' -delete
    if [[ ! -d "$kept" ]]; then
        log "wheelhouse: pip wheel .[service] (torch==2.13.0 as pinned; no llama.cpp)"
        rm -rf "$kept.part"
        # setuptools and wheel: the build backend, so the image builds thinkbot offline.
        "$PY" -m pip wheel -q --wheel-dir "$kept.part" ".[service]" "setuptools>=69" wheel \
            >"$CACHE/wheelhouse.log" 2>&1 \
            || { tail -20 "$CACHE/wheelhouse.log" >&2; die "pip wheel failed"; }
        # thinkbot itself is built from the copied sources in the image, after the
        # dependency layer, so a source edit does not invalidate the dependency install.
        rm -f "$kept.part"/thinkbot-*.whl
        mv "$kept.part" "$kept"
    fi
    cp -l "$kept"/*.whl wheelhouse/ 2>/dev/null || cp "$kept"/*.whl wheelhouse/
    log "wheelhouse: $(find wheelhouse -name '*.whl' | wc -l) wheels, $(du -shL wheelhouse | cut -f1) ($kept)"
}

# ---- the base image ---------------------------------------------------------------------
# A Debian base as a tarball: mmdebstrap when it is installed (apt downloads in parallel and
# installs in one dpkg run: measured here, 306 s with debootstrap vs the figure in the README
# with mmdebstrap), else debootstrap. The mirror is the host's own default, or
# THINKBOT_DEBIAN_MIRROR.
bootstrap() {
    local tarball="$1" rootfs
    if command -v mmdebstrap >/dev/null; then
        log "base: mmdebstrap $DEBIAN_SUITE ($DEBIAN_PACKAGES), once per month"
        # --mode=auto: root here; unshare (no root) where user namespaces allow it.
        mmdebstrap --mode=auto --variant=minbase --include="$DEBIAN_PACKAGES" --format=tar \
            "$DEBIAN_SUITE" "$tarball.part" ${THINKBOT_DEBIAN_MIRROR:+"$THINKBOT_DEBIAN_MIRROR"} \
            >"$CACHE/bootstrap.log" 2>&1 \
            || { tail -20 "$CACHE/bootstrap.log" >&2; rm -f "$tarball.part"; die "mmdebstrap failed"; }
        mv "$tarball.part" "$tarball"
        return
    fi
    command -v debootstrap >/dev/null \
        || die "no base image: $OFFICIAL_BASE cannot be pulled and neither mmdebstrap nor debootstrap is installed (Debian packages mmdebstrap, debootstrap)" 3
    [[ "$(id -u)" == 0 ]] || die "debootstrap needs root; or install mmdebstrap, or pass BASE_IMAGE=python:3.11-slim (or any image with Python 3.11 and its venv module)" 3
    log "base: debootstrap $DEBIAN_SUITE ($DEBIAN_PACKAGES), once per month (~5 min)"
    rootfs="$(mktemp -d "$CACHE/rootfs.XXXXXX")"
    mkdir -p "$CACHE/debs"
    debootstrap --variant=minbase --include="$DEBIAN_PACKAGES" --cache-dir="$CACHE/debs" \
        "$DEBIAN_SUITE" "$rootfs" ${THINKBOT_DEBIAN_MIRROR:+"$THINKBOT_DEBIAN_MIRROR"} \
        >"$CACHE/bootstrap.log" 2>&1 \
        || { tail -20 "$CACHE/bootstrap.log" >&2; rm -rf "$rootfs"; die "debootstrap failed"; }
    rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
    tar -C "$rootfs" --numeric-owner -cf "$tarball.part" .
    mv "$tarball.part" "$tarball"
    rm -rf "$rootfs"
}

debian_base() {
    # Keyed by what goes into it and the month, so it is rebuilt when the package list
    # changes and picks up Debian's security updates at least monthly.
    local key tag tarball
    key="$(printf '%s\n' "$DEBIAN_SUITE" "$DEBIAN_PACKAGES" "$(date -u +%Y-%m)" | sha256sum | cut -c1-12)"
    tag="localhost/thinkbot-base:$DEBIAN_SUITE-$key"
    if image_exists "$tag"; then
        echo "$tag"
        return
    fi
    tarball="$CACHE/base-$DEBIAN_SUITE-$key.tar"
    if [[ ! -s "$tarball" ]]; then
        bootstrap "$tarball"
    fi
    log "base: importing $tarball as $tag"
    "${ENGINE[@]}" import -q --change 'CMD ["/bin/bash"]' "$tarball" "$tag" >/dev/null
    echo "$tag"
}

base_image() {
    if [[ -n "${BASE_IMAGE:-}" ]]; then
        image_exists "$BASE_IMAGE" || "${ENGINE[@]}" pull "$BASE_IMAGE" >&2
        echo "$BASE_IMAGE"
        return
    fi
    if image_exists "$OFFICIAL_BASE" \
        || timeout 120 "${ENGINE[@]}" pull -q "$OFFICIAL_BASE" >/dev/null 2>&1; then
        echo "$OFFICIAL_BASE"
        return
    fi
    log "base: $OFFICIAL_BASE cannot be pulled here; using a Debian $DEBIAN_SUITE base"
    debian_base
}

# ---- build and smoke --------------------------------------------------------------------
build() {
    local base started built old new
    started=$SECONDS
    old="$(image_id "$IMAGE")"
    # The wheelhouse and the base are independent and both mostly wait on downloads: made
    # side by side, a cold build waits for the longer of the two, not their sum.
    local wheels
    ( wheelhouse && log "wheelhouse: ready in $((SECONDS - started)) s" ) &
    wheels=$!
    base="$(base_image)"
    log "base: ready in $((SECONDS - started)) s"
    wait "$wheels" || die "the wheelhouse failed"
    log "build: $IMAGE from $base with $(engine_name)${STORAGE_DRIVER:+ ($STORAGE_DRIVER storage)}, offline"
    # OFFLINE=1: pip installs with --no-index from the wheelhouse and nothing runs apt, so
    # the build fetches nothing; docker also cuts the network to prove it (podman's chroot
    # isolation can only share the host's).
    local flags=(--build-arg "BASE_IMAGE=$base" --build-arg OFFLINE=1 -t "$IMAGE")
    if [[ "$(engine_name)" == docker ]]; then
        # RUN --mount (the Dockerfile bind-mounts wheels and sources) needs BuildKit.
        export DOCKER_BUILDKIT=1
        flags+=(--network none)
    else
        # chroot isolation runs RUN steps without an OCI runtime or a daemon; the docker
        # format keeps HEALTHCHECK (OCI images have no such field).
        flags+=(--isolation chroot --format docker)
        if [[ "$STORAGE_DRIVER" == overlay ]]; then flags+=(--layers); else flags+=(--layers=false); fi
        # shellcheck disable=SC2046
        flags+=($(run_flags | sed 's/ --no-healthcheck//'))
    fi
    built=$SECONDS
    "${ENGINE[@]}" build "${flags[@]}" . >"$CACHE/build.log" 2>&1 \
        || { tail -30 "$CACHE/build.log" >&2; die "image build failed (full log: $CACHE/build.log)"; }
    # The image this tag named before holds a full copy of the venv: drop it (the layer
    # cache of the dependency install is kept).
    new="$(image_id "$IMAGE")"
    if [[ -n "$old" && "$old" != "$new" ]]; then "${ENGINE[@]}" rmi "$old" >/dev/null 2>&1 || true; fi
    log "build: done in $((SECONDS - started)) s (the image build itself $((SECONDS - built)) s)"
}

SMOKE_NAME="thinkbot-smoke-$$"
smoke() {
    local name="$SMOKE_NAME" started uid size
    started=$SECONDS
    image_exists "$IMAGE" || die "no image $IMAGE: run scripts/container.sh build first"
    # shellcheck disable=SC2046
    "${ENGINE[@]}" run -d --name "$name" --network none $(run_flags) "$IMAGE" >/dev/null
    trap '"${ENGINE[@]}" rm -f "$SMOKE_NAME" >/dev/null 2>&1 || true' EXIT
    uid="$("${ENGINE[@]}" exec "$name" id -u)"
    [[ "$uid" != 0 ]] || die "the image runs as root"
    if ! "${ENGINE[@]}" exec -i "$name" python - <scripts/container_probe.py; then
        "${ENGINE[@]}" logs "$name" 2>&1 | tail -30 >&2
        die "smoke test failed"
    fi
    size="$("${ENGINE[@]}" image inspect --format '{{.Size}}' "$IMAGE")"
    log "smoke: passed in $((SECONDS - started)) s; user uid $uid; no network;" \
        "image $IMAGE is $((size / 1000000)) MB"
}

serve() {
    image_exists "$IMAGE" || die "no image $IMAGE: run scripts/container.sh build first"
    log "serving $IMAGE on http://127.0.0.1:${THINKBOT_PORT:-8000} (Ctrl-C stops it)"
    # shellcheck disable=SC2046
    exec "${ENGINE[@]}" run --rm -p "127.0.0.1:${THINKBOT_PORT:-8000}:8000" $(run_flags) "$@" \
        "$IMAGE"
}

case "${1:-}" in
    wheelhouse) wheelhouse ;;
    build) pick_engine && mkdir -p "$CACHE" && build ;;
    smoke) pick_engine && mkdir -p "$CACHE" && smoke ;;
    all) pick_engine && mkdir -p "$CACHE" && build && smoke ;;
    run) shift && pick_engine && serve "$@" ;;
    *) die "usage: scripts/container.sh wheelhouse|build|smoke|all|run" 2 ;;
esac
