#!/usr/bin/env bash
# Builds the Kubernetes control plane that scripts/k8s_kwok.sh runs on loopback:
# kube-apiserver, kube-controller-manager and kube-scheduler from the k8s.io/kubernetes
# Go module, and kwok (simulated nodes) from its Go module, with kwok's own node and pod
# stages. Nothing of it enters the repository: everything goes to $K8S_BIN_DIR (default
# ~/.cache/digital-eye/k8s-VERSION; the binaries in its bin/).
#
#   bash scripts/k8s_build.sh            # 20-40 min cold on 2 cores; a no-op when built
#
# k8s.io/kubernetes is not meant to be a dependency: its go.mod replaces its staging
# modules (k8s.io/api, k8s.io/client-go, ...) with ./staging/src/... folders, which do not
# exist outside its own tree. A throw-away main module maps each of them to the published
# v0.MINOR.PATCH module instead, then builds the three commands from the module cache.
set -euo pipefail
K8S_VERSION=${K8S_VERSION:-1.37.3}
KWOK_VERSION=${KWOK_VERSION:-0.8.0}
DIR=${K8S_BIN_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/digital-eye/k8s-$K8S_VERSION}
BIN=$DIR/bin
log() { printf '[k8s-build %(%H:%M:%S)T] %s\n' -1 "$*"; }
command -v go >/dev/null || { echo "k8s-build: needs the Go toolchain (go >= 1.26)" >&2; exit 2; }

cmds=(kube-apiserver kube-controller-manager kube-scheduler)
missing=0
for c in "${cmds[@]}" kwok; do [[ -x $BIN/$c ]] || missing=1; done
[[ -s $DIR/kwok-stages.yaml ]] || missing=1
if ((missing == 0)); then log "already built in $BIN"; exit 0; fi
mkdir -p "$BIN" "$DIR/src"
cd "$DIR/src"

if ! [[ -x $BIN/kube-apiserver && -x $BIN/kube-controller-manager && -x $BIN/kube-scheduler ]]; then
    rm -f go.mod go.sum
    go mod init local/digital-eye-k8s-build >/dev/null 2>&1
    modfile=$(go mod download -json "k8s.io/kubernetes@v$K8S_VERSION" \
        | python3 -c 'import json, sys; print(json.load(sys.stdin)["GoMod"])')
    go mod edit -require="k8s.io/kubernetes@v$K8S_VERSION"
    staging_version=v0.${K8S_VERSION#1.}
    n=0
    for m in $(sed -n 's#^[[:space:]]*\(k8s.io/[a-z0-9-]*\) => \./staging/.*#\1#p' "$modfile"); do
        go mod edit -replace="$m=$m@$staging_version"
        n=$((n + 1))
    done
    log "k8s.io/kubernetes v$K8S_VERSION: $n staging modules mapped to $staging_version"
    minor=${K8S_VERSION#1.}; minor=${minor%%.*}
    ldflags="-s -w -X k8s.io/component-base/version.gitVersion=v$K8S_VERSION"
    ldflags+=" -X k8s.io/component-base/version.gitMajor=1 -X k8s.io/component-base/version.gitMinor=$minor"
    for c in "${cmds[@]}"; do
        log "go build $c"
        go build -mod=mod -trimpath -ldflags "$ldflags" -o "$BIN/$c" "k8s.io/kubernetes/cmd/$c"
    done
fi
if ! [[ -x $BIN/kwok ]]; then
    log "go install sigs.k8s.io/kwok/cmd/kwok@v$KWOK_VERSION"
    GOBIN=$BIN go install -trimpath "sigs.k8s.io/kwok/cmd/kwok@v$KWOK_VERSION"
fi
if ! [[ -s $DIR/kwok-stages.yaml ]]; then
    # kwok simulates nothing without stages: its own "fast" node and pod stages (a node
    # turns Ready and keeps a heartbeat; a scheduled pod turns Running and Ready at once)
    kdir=$(go mod download -json "sigs.k8s.io/kwok@v$KWOK_VERSION" \
        | python3 -c 'import json, sys; print(json.load(sys.stdin)["Dir"])')
    for f in "$kdir"/kustomize/stage/node/fast/*.yaml "$kdir"/kustomize/stage/node/heartbeat/*.yaml \
        "$kdir"/kustomize/stage/pod/fast/*.yaml; do
        [[ $(basename "$f") == kustomization.yaml ]] && continue
        echo "---"
        cat "$f"
    done >"$DIR/kwok-stages.yaml"
    log "kwok stages (node fast + heartbeat, pod fast) in $DIR/kwok-stages.yaml"
fi
log "built: $(cd "$BIN" && ls | tr '\n' ' ')in $BIN"
