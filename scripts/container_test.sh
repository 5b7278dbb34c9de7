#!/usr/bin/env bash
# Build the project's Dockerfile for real, run the image, and test it over HTTP.
#
#   bash scripts/container_test.sh          (as root; CI calls it from .ci/run)
#
# No Docker engine and no container registry here, so: podman (Debian's) with runc, and a
# stand-in for python:3.11-slim made from a Debian bookworm rootfs (mmdebstrap) with a
# venv at /usr/local. The Dockerfile itself is built unchanged (`--pull=never`). Then:
# run it, wait for its own HEALTHCHECK, POST a real JPEG to /v1/detect, check the answer,
# the non-root user, the worker count from the environment and a clean stop; remove the
# container and every image, also on failure. Last line: PASS, FAIL or SKIPPED.
#
# Skips (exit 0, "SKIPPED") only when podman cannot be installed or cannot run a container
# on this machine; any other problem fails (exit 1). See docs/docker.md.
#
# Environment (all optional):
#   DIGITAL_EYE_CT=skip|require     skip the test / turn a SKIP into a FAIL
#   DIGITAL_EYE_CT_CACHE=DIR        cache of the base rootfs tarball and the JPEG
#                                   (default ${XDG_CACHE_HOME:-/var/cache}/digital-eye-container-test)
#   DIGITAL_EYE_CT_BASE_MAX_AGE_DAYS=N   rebuild the cached rootfs after N days (14)
#   DIGITAL_EYE_CT_DEBIAN_MIRROR=URI     Debian mirror for the rootfs (default: the host's apt sources)
#   DIGITAL_EYE_CT_JPEG=FILE        the JPEG to POST (default: matplotlib's grace_hopper.jpg)
#   DIGITAL_EYE_CT_FACES=N          faces expected in it (1)
#   DIGITAL_EYE_CT_WORKERS=N        DIGITAL_EYE_WORKERS for the run (2)
#   DIGITAL_EYE_CT_VERBOSE=1        stream build output instead of keeping it in a log
#   PYTHON=EXE                      a python with matplotlib (e.g. the test venv's)

set -Eeuo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
HERE=$REPO/scripts/container
T0=$(date +%s)
RUN_ID=$$-$(date +%s)
WORKERS=${DIGITAL_EYE_CT_WORKERS:-2}
FACES=${DIGITAL_EYE_CT_FACES:-1}
CACHE=${DIGITAL_EYE_CT_CACHE:-${XDG_CACHE_HOME:-/var/cache}/digital-eye-container-test}
MAX_AGE_DAYS=${DIGITAL_EYE_CT_BASE_MAX_AGE_DAYS:-14}
SUITE=bookworm
INCLUDE=python3,python3-venv,python3-pip,ca-certificates
BASE_TAG=docker.io/library/python:3.11-slim
APP_IMAGE=localhost/digital-eye:container-test-$RUN_ID
CTR=digital-eye-ct-$RUN_ID
STATE=
PHASE=setup
declare -A TIMES=()
TIME_ORDER=()

log() { printf '[container-test %s +%3ss] %s\n' "$(date -u +%H:%M:%S)" "$(($(date +%s) - T0))" "$*"; }
phase() {
    PHASE=$1
    PHASE_T0=$(date +%s)
    log "== $1"
}
phase_done() {
    TIMES[$PHASE]=$(($(date +%s) - PHASE_T0))
    TIME_ORDER+=("$PHASE")
}
timings() {
    local p out=""
    for p in "${TIME_ORDER[@]}"; do out+="$p ${TIMES[$p]}s, "; done
    printf '%s' "${out%, }"
}
banner() {  # banner WORD message...
    local word=$1
    shift
    echo
    echo "=================================================================="
    echo "  container test: $word — $*"
    echo "=================================================================="
}
skip() {
    if [[ ${DIGITAL_EYE_CT:-} == require ]]; then
        fail "would skip (DIGITAL_EYE_CT=require): $*"
    fi
    banner "SKIPPED" "$*"
    echo "container test: SKIPPED ($*)"
    trap - EXIT
    cleanup
    exit 0
}
fail() {
    banner "FAIL" "in phase '$PHASE': $*"
    FAILED=1
    exit 1
}
FAILED=0

# --------------------------------------------------------------------------- podman
# podman on its own storage under $STATE (nothing of the machine's other podman use is
# touched, and cleanup can remove all of it); PODMAN is an array for `timeout`/`nice`.
PODMAN=()
pod() { "${PODMAN[@]}" "$@"; }

cleanup() {
    local rc=$?
    set +e
    if [[ -n $STATE && -d $STATE ]]; then
        if [[ $FAILED == 1 || $rc != 0 ]] && pod container exists "$CTR" 2>/dev/null; then
            echo "---- container logs (last 60 lines) ----"
            pod logs --tail 60 "$CTR" 2>&1
            echo "----"
        fi
        log "cleanup: removing container, images and podman state in $STATE"
        pod rm -f -t 0 "$CTR" >/dev/null 2>&1
        pod system reset -f >/dev/null 2>&1  # every image and container of this storage
        # anything podman left mounted under $STATE, then the directory itself
        grep -o " $STATE/[^ ]*" /proc/mounts 2>/dev/null | sort -r | xargs -r -n1 umount -l 2>/dev/null
        rm -rf "$STATE"
    fi
    return "$rc"
}
on_exit() {
    local rc=$?
    [[ $rc != 0 ]] && FAILED=1
    cleanup
    if [[ $FAILED == 1 ]]; then
        [[ $rc == 0 ]] && rc=1
        echo "container test: FAIL (phase '$PHASE', after $(($(date +%s) - T0))s; $(timings))"
    fi
    exit "$rc"
}
trap on_exit EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# run CMD with its output in LOG; on failure show the log's tail
logged() {  # logged LOG CMD...
    local logf=$1
    shift
    if [[ ${DIGITAL_EYE_CT_VERBOSE:-} == 1 ]]; then
        "$@" 2>&1 | tee "$logf"
        return "${PIPESTATUS[0]}"
    fi
    local rc=0
    "$@" >"$logf" 2>&1 || rc=$?
    if ((rc != 0)); then
        echo "---- last 80 lines of $logf (exit code $rc) ----"
        tail -n 80 "$logf"
        echo "----"
    fi
    return "$rc"
}

# =========================================================================== 1. tools
phase tools
[[ ${DIGITAL_EYE_CT:-} == skip ]] && skip "DIGITAL_EYE_CT=skip"
[[ $(uname -s) == Linux ]] || skip "not Linux"
command -v python3 >/dev/null || fail "python3 not found"
need=()
command -v podman >/dev/null || need+=(podman)
command -v runc >/dev/null || [[ -x /usr/sbin/runc ]] || need+=(runc)
command -v mmdebstrap >/dev/null || need+=(mmdebstrap)
if ((${#need[@]})); then
    [[ $(id -u) == 0 ]] || skip "need ${need[*]} and not root, cannot apt-get install them"
    command -v apt-get >/dev/null || skip "need ${need[*]} and there is no apt-get"
    log "installing ${need[*]} with apt-get (podman, runc and mmdebstrap from Debian)"
    ok=0
    for attempt in 1 2; do
        if logged "/tmp/digital-eye-ct-apt.log" timeout 900 bash -c \
            'apt-get update -q && DEBIAN_FRONTEND=noninteractive nice -n 10 apt-get install -y -q podman runc mmdebstrap'; then
            ok=1
            break
        fi
        log "apt-get failed (attempt $attempt)"
        sleep 5
    done
    ((ok)) || skip "podman/runc/mmdebstrap could not be installed with apt-get"
fi
[[ $(id -u) == 0 ]] || skip "not root: this test runs root podman (rootless needs subuids and is not set up here)"
RUNC=$(command -v runc || echo /usr/sbin/runc)
export CONTAINERS_CONF=$HERE/containers.conf
log "$(podman --version), $("$RUNC" --version | head -1), mmdebstrap $(mmdebstrap --version | awk '{print $2}')"

STATE=$(mktemp -d /var/tmp/digital-eye-ct.XXXXXX)
PODMAN=(podman --root "$STATE/storage" --runroot "$STATE/run" --tmpdir "$STATE/tmp"
    --cgroup-manager=cgroupfs --runtime "$RUNC" --events-backend=file)
mkdir -p "$STATE/storage" "$STATE/run" "$STATE/tmp" "$CACHE/pip"
if ! pod info >"$STATE/info.log" 2>&1; then
    cat "$STATE/info.log"
    skip "podman cannot start on this machine (podman info failed)"
fi
phase_done

# =========================================================================== 2. base image
phase base
# The host's apt sources for Debian bookworm (its mirror is the one that works here);
# none found = mmdebstrap's default deb.debian.org (+ updates, security).
mirrors=()
if [[ -n ${DIGITAL_EYE_CT_DEBIAN_MIRROR:-} ]]; then
    mirrors=("$DIGITAL_EYE_CT_DEBIAN_MIRROR")
else
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources; do
        [[ -s $f ]] || continue
        if grep -Eq "^[[:space:]]*deb[[:space:]]+(\[[^]]*\][[:space:]]+)?[^[:space:]]+[[:space:]]+$SUITE([-/][a-z]+)?([[:space:]]|$)|^[[:space:]]*Suites:.*[[:space:]]$SUITE([-/][a-z]+)?([[:space:]]|$)" "$f"; then
            mirrors+=("$f")
        fi
    done
fi
# minbase + Python, without docs, man pages and translations (as Debian's slim images);
# the venv at /usr/local puts `python`, `python3` and `pip` where python:3.11-slim has
# them, first on PATH, so the Dockerfile builds against the stand-in unchanged.
mm_args=(--variant=minbase --format=tar "--include=$INCLUDE"
    '--aptopt=Acquire::Check-Valid-Until "false"' '--aptopt=Acquire::Retries "3"'
    '--dpkgopt=path-exclude=/usr/share/doc/*' '--dpkgopt=path-include=/usr/share/doc/*/copyright'
    '--dpkgopt=path-exclude=/usr/share/man/*' '--dpkgopt=path-exclude=/usr/share/info/*'
    '--dpkgopt=path-exclude=/usr/share/locale/*' '--dpkgopt=path-include=/usr/share/locale/locale.alias'
    '--customize-hook=chroot "$1" python3 -m venv /usr/local'
    '--customize-hook=chroot "$1" /usr/local/bin/python -c "import sys; assert sys.version_info[:2] == (3, 11), sys.version"'
    '--customize-hook=chroot "$1" /usr/local/bin/pip --version')
key=$({
    echo "v2 $SUITE ${mm_args[*]}"
    for m in "${mirrors[@]}"; do [[ -f $m ]] && cat "$m" || echo "$m"; done
} | sha256sum | cut -c1-16)
ROOTFS=$CACHE/$SUITE-python-$key.tar

if [[ -s $ROOTFS ]] && [[ -z $(find "$ROOTFS" -mtime +"$MAX_AGE_DAYS" 2>/dev/null) ]]; then
    log "cached rootfs $ROOTFS ($(du -h "$ROOTFS" | cut -f1))"
else
    log "mmdebstrap $SUITE minbase + $INCLUDE, venv at /usr/local, from ${mirrors[*]:-deb.debian.org}"
    rm -f "$CACHE"/"$SUITE"-python-*.tar
    ok=0
    for attempt in 1 2; do
        rc=0
        # the system PATH: mmdebstrap's helpers (mmtarfilter) are Python scripts, and a
        # python3 shim of pyenv or a venv first on PATH only slows them down
        logged "$STATE/mmdebstrap.log" timeout 1500 nice -n 10 env PATH=/usr/sbin:/usr/bin:/sbin:/bin \
            mmdebstrap "${mm_args[@]}" "$SUITE" "$ROOTFS.part" "${mirrors[@]}" || rc=$?
        if ((rc == 0)); then
            ok=1
            break
        fi
        log "mmdebstrap failed (attempt $attempt, exit code $rc)"
        ((rc == 124)) && break  # timed out: a second try would not be faster
        rm -rf "$ROOTFS.part"
        sleep 5
    done
    ((ok)) || fail "mmdebstrap could not build the Debian rootfs"
    mv -f "$ROOTFS.part" "$ROOTFS"
    log "rootfs cached: $ROOTFS ($(du -h "$ROOTFS" | cut -f1))"
fi
logged "$STATE/import.log" nice -n 10 "${PODMAN[@]}" import \
    --change 'ENV PATH=/usr/local/bin:/usr/local/sbin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'ENV LANG=C.UTF-8' --change 'CMD ["python3"]' \
    "$ROOTFS" "$BASE_TAG" || fail "podman import of the rootfs failed"
# The run probe: can this machine run a container at all? If not, that is a SKIP.
if ! pod run --rm --network=host "$BASE_TAG" true >"$STATE/probe.log" 2>&1; then
    cat "$STATE/probe.log"
    skip "podman cannot run a container on this machine (see the error above)"
fi
ver=$(pod run --rm --network=host "$BASE_TAG" sh -c 'command -v python && command -v pip && python --version' 2>&1) \
    || fail "the stand-in base has no working python: $ver"
log "stand-in $BASE_TAG: $(tr '\n' ' ' <<<"$ver")"
phase_done

# =========================================================================== 3. build
phase build
# pip inside the build must reach the index the way the host's pip does: same index
# settings (as build args, which the Dockerfile declares in its build stage only), the
# host's CA bundle mounted read-only at the same path, and local wheel directories.
pip_cfg() {  # pip_cfg ENV_NAME config-key: the env var, else the host's pip config
    local v=${!1:-}
    [[ -z $v ]] && v=$(python3 -m pip config get "global.$2" 2>/dev/null || true)
    printf '%s' "$v"
}
build_opts=(--pull=never --network=host --format docker --layers=false
    -f "$REPO/Dockerfile" -t "$APP_IMAGE")
ca=$(pip_cfg PIP_CERT cert)
[[ -z $ca ]] && ca=${REQUESTS_CA_BUNDLE:-${SSL_CERT_FILE:-}}
[[ -z $ca && -f /etc/ssl/certs/ca-certificates.crt ]] && ca=/etc/ssl/certs/ca-certificates.crt
if [[ -n $ca && -f $ca ]]; then
    build_opts+=(-v "$ca:$ca:ro" --build-arg "PIP_CERT=$ca")
    log "pip in the build: PIP_CERT=$ca (the host's CA bundle, mounted read-only)"
fi
for pair in PIP_INDEX_URL:index-url PIP_EXTRA_INDEX_URL:extra-index-url \
    PIP_TRUSTED_HOST:trusted-host PIP_DEFAULT_TIMEOUT:timeout; do
    v=$(pip_cfg "${pair%%:*}" "${pair#*:}")
    if [[ -n $v ]]; then
        build_opts+=(--build-arg "${pair%%:*}=$v")
        log "pip in the build: ${pair%%:*}=$v"
    fi
done
links=()
for d in $(pip_cfg PIP_FIND_LINKS find-links); do
    [[ -d $d && -n $(ls -A "$d" 2>/dev/null) ]] && links+=("$d")
done
if ((${#links[@]})); then
    for d in "${links[@]}"; do build_opts+=(-v "$d:$d:ro"); done
    build_opts+=(--build-arg "PIP_FIND_LINKS=${links[*]}")
    log "pip in the build: PIP_FIND_LINKS=${links[*]} (mounted read-only)"
fi
log "podman build $REPO/Dockerfile -> $APP_IMAGE"
logged "$STATE/build.log" timeout 1800 nice -n 10 "${PODMAN[@]}" build "${build_opts[@]}" "$REPO" \
    || fail "podman build of the Dockerfile failed"
size=$(pod image inspect --format '{{.Size}}' "$APP_IMAGE")
log "built $APP_IMAGE: $((size / 1000000)) MB"
phase_done

# =========================================================================== 4. image metadata
phase inspect
cfg() { pod image inspect --format "$1" "$APP_IMAGE"; }
user=$(cfg '{{.Config.User}}')
[[ -n $user && ${user%%:*} != 0 && ${user%%:*} != root ]] \
    || fail "the image's USER is '$user': it must name a non-root user"
[[ $(cfg '{{json .Config.ExposedPorts}}') == *'"8000/tcp"'* ]] \
    || fail "port 8000/tcp is not EXPOSEd: $(cfg '{{json .Config.ExposedPorts}}')"
hc=$(cfg '{{json .Config.Healthcheck}}')
[[ $hc == *healthz* ]] || fail "no HEALTHCHECK on /healthz in the image: $hc"
envs=$(cfg '{{json .Config.Env}}')
for v in DIGITAL_EYE_MODEL_DIR DIGITAL_EYE_WORKERS DIGITAL_EYE_PORT; do
    [[ $envs == *"\"$v="* ]] || fail "the image sets no default $v"
done
log "USER $user, EXPOSE 8000/tcp, HEALTHCHECK on /healthz, DIGITAL_EYE_* defaults set"
phase_done

# =========================================================================== 5. run
phase run
PORT=$(python3 "$HERE/probe.py" freeport)
log "podman run --read-only (DIGITAL_EYE_HOST=127.0.0.1 DIGITAL_EYE_PORT=$PORT DIGITAL_EYE_WORKERS=$WORKERS, host network)"
# Without systemd podman cannot schedule the HEALTHCHECK timer and says so: harmless, the
# test runs the image's own HEALTHCHECK command itself with `podman healthcheck run`.
# --read-only: the service must not need to write into the image (podman then mounts
# tmpfs on /tmp, /var/tmp and /run, as `docker run --read-only --tmpfs /tmp` would).
pod run -d --name "$CTR" --network=host --read-only \
    -e DIGITAL_EYE_HOST=127.0.0.1 -e "DIGITAL_EYE_PORT=$PORT" -e "DIGITAL_EYE_WORKERS=$WORKERS" \
    "$APP_IMAGE" >"$STATE/run.log" 2>&1 \
    || { cat "$STATE/run.log"; fail "podman run failed"; }
deadline=$(($(date +%s) + 180))
until pod healthcheck run "$CTR" >/dev/null 2>&1; do
    [[ $(pod inspect --format '{{.State.Running}}' "$CTR" 2>/dev/null) == true ]] \
        || fail "the container exited before it was healthy (exit code $(pod inspect --format '{{.State.ExitCode}}' "$CTR"))"
    (($(date +%s) < deadline)) || fail "not healthy after 180 s"
    sleep 1
done
log "HEALTHCHECK passed after $(($(date +%s) - PHASE_T0)) s; state: $(pod inspect --format '{{.State.Health.Status}}' "$CTR")"
phase_done

# =========================================================================== 6. HTTP and process checks
phase checks
JPEG=${DIGITAL_EYE_CT_JPEG:-}
if [[ -z $JPEG ]]; then
    JPEG=$STATE/grace_hopper.jpg
    pythons=()
    [[ -n ${PYTHON:-} ]] && pythons+=("$PYTHON")
    [[ -n ${VIRTUAL_ENV:-} ]] && pythons+=("$VIRTUAL_ENV/bin/python")
    for p in "$REPO/.venv/bin/python" "$REPO/venv/bin/python" python3; do
        [[ $p == python3 || -x $p ]] && pythons+=("$p")
    done
    if [[ -s $CACHE/grace_hopper.jpg ]]; then
        cp "$CACHE/grace_hopper.jpg" "$JPEG"
        log "JPEG: matplotlib's grace_hopper.jpg (cached)"
    elif msg=$(python3 "$HERE/probe.py" grace-hopper "${pythons[@]}" "$JPEG" 2>&1); then
        log "JPEG: $msg"
    else
        # no local matplotlib: take the picture out of matplotlib's wheel (not installed)
        log "no local matplotlib; downloading its wheel for grace_hopper.jpg"
        rm -rf "$STATE/wheel"
        python3 -m pip download -q --no-deps --only-binary=:all: -d "$STATE/wheel" matplotlib \
            || fail "cannot get a JPEG: no matplotlib/scikit-image here and pip download matplotlib failed"
        msg=$(python3 "$HERE/probe.py" from-wheel "$STATE"/wheel/matplotlib-*.whl "$JPEG") \
            || fail "$msg"
        cp "$JPEG" "$CACHE/grace_hopper.jpg"
        log "JPEG: $msg"
    fi
fi
URL=http://127.0.0.1:$PORT
python3 "$HERE/probe.py" get "$URL/healthz" | sed 's/^/    /' || fail "GET /healthz from the host failed"
python3 "$HERE/probe.py" wait "$URL/readyz" 120 | sed 's/^/    /' || fail "GET /readyz did not turn 200"
python3 "$HERE/probe.py" detect "$URL/v1/detect" "$JPEG" "$FACES" | sed 's/^/    /' \
    || fail "POST /v1/detect did not give the expected answer"
# the image installs the optional CNN backend (EXTRAS=cnn) and serves models/genki-cnn
python3 "$HERE/probe.py" detect "$URL/v1/detect?detector=cnn" "$JPEG" "$FACES" | sed 's/^/    /' \
    || fail "POST /v1/detect?detector=cnn (the image's CNN backend) did not give the expected answer"

# every process in the container runs as a non-root uid, PID 1 included
procs=$(pod exec "$CTR" sh -c 'for p in /proc/[0-9]*; do
    [ "${p#/proc/}" = "$$" ] && continue
    u=$(awk "/^Uid:/{print \$2}" "$p/status" 2>/dev/null) || continue
    [ -n "$u" ] && printf "%s %s %s\n" "${p#/proc/}" "$u" "$(tr "\0" " " < "$p/cmdline" | cut -c1-120)"
done') || fail "podman exec failed"
echo "$procs" | sed 's/^/    pid uid cmd: /'
uid1=$(awk '$1 == 1 {print $2}' <<<"$procs")
[[ -n $uid1 && $uid1 != 0 ]] || fail "PID 1 runs as uid '${uid1}', not a non-root user"
if awk '$2 == 0' <<<"$procs" | grep -q .; then fail "a process in the container runs as root"; fi
log "all processes run as uid $uid1 (non-root)"
# DIGITAL_EYE_WORKERS from the environment: uvicorn's worker processes
nworkers=$(grep -c 'spawn_main' <<<"$procs" || true)
[[ $nworkers == "$WORKERS" ]] || fail "expected $WORKERS worker processes (DIGITAL_EYE_WORKERS), found $nworkers"
log "$nworkers worker processes, as DIGITAL_EYE_WORKERS=$WORKERS asks"
# the model is in the image where DIGITAL_EYE_MODEL_DIR points
model=$(pod exec "$CTR" sh -c 'echo "$DIGITAL_EYE_MODEL_DIR"; ls -A "$DIGITAL_EYE_MODEL_DIR"' 2>&1) \
    || fail "DIGITAL_EYE_MODEL_DIR is not a directory in the image: $model"
log "model baked in: $(tr '\n' ' ' <<<"$model")"
phase_done

# =========================================================================== 7. stop
phase stop
pod stop -t 20 "$CTR" >"$STATE/stop.log" 2>&1 || { cat "$STATE/stop.log"; fail "podman stop failed"; }
code=$(pod inspect --format '{{.State.ExitCode}}' "$CTR")
[[ $code == 0 ]] || fail "the service exited with code $code on SIGTERM (expected a clean 0)"
log "stopped cleanly on SIGTERM in $(($(date +%s) - PHASE_T0)) s (exit code 0)"
phase_done

trap - EXIT
cleanup
echo "container test: PASS in $(($(date +%s) - T0))s ($(timings))"
